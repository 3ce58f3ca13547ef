"""Per-frame kinematic log of the ego, for the paper's Fig. 8 and the ISO 11270 comfort figures.

One record is appended per simulation frame, at the end of :meth:`PurePursuitEgo.step`. Definitions
(``k`` is the frame whose integration step just ran, from ``t_k`` to ``t_{k+1} = t_k + dt``):

- ``t``, ``x``, ``y``, ``heading``, ``speed``: time [s], centre position [m], heading [rad] and
  speed [m/s] *after* the step (at ``t_{k+1}``).
- ``longitudinal_speed``, ``lateral_speed``: road-frame (world x / y) components [m/s] of the centre
  velocity ``v (cos(h + beta), sin(h + beta))`` used by highway-env's bicycle model during frame ``k``.
- ``steering``: front steering angle applied during frame ``k`` [rad].
- ``acceleration``: longitudinal acceleration applied during frame ``k`` [m/s^2] (after the
  vehicle's own speed clipping).
- ``yaw_rate``: ``v sin(beta) / (L/2)``, the heading rate applied during frame ``k`` [rad/s] (exact
  for the model, not a finite difference).
- ``yaw_acceleration``: backward difference of ``yaw_rate`` over consecutive frames [rad/s^2].
- ``lateral_acceleration``: acceleration of the centre in the *vehicle frame*, i.e. the backward
  difference of the centre velocity vector over consecutive frames, projected on the axis normal to
  the heading at ``t_k`` [m/s^2]. This is what an accelerometer in the car measures and what
  ISO 11270's "induced lateral acceleration" refers to; on a straight road at constant speed and
  small heading it equals the road-frame ``d2y/dt2`` of the quintic to ``O(heading^2)``.
- ``lateral_jerk``: backward difference of ``lateral_acceleration`` [m/s^3]. The ISO figure uses its
  0.5 s moving average, which is ``(a_lat(t) - a_lat(t - w)) / w`` (see :func:`moving_average_jerk`).
- ``ref_x``, ``ref_y``: the reference point, i.e. the point of the reference path (the quintic, or
  the lane centre line when no lane change runs) at the centre's longitudinal position [m].
- ``target_x``, ``target_y``: the Pure Pursuit target point used for the steering of frame ``k`` [m].
- ``tracking_error``: ``y - ref_y`` [m], the lateral deviation of the centre from the reference path.
- ``state``: the lane-change state after the step.

Derived quantities need previous frames: they are NaN on the first one (two for the jerk) and
after :meth:`EgoTelemetry.clear`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Numeric fields, in record order.
TELEMETRY_FIELDS: tuple[str, ...] = (
    "t",
    "x",
    "y",
    "heading",
    "speed",
    "longitudinal_speed",
    "lateral_speed",
    "steering",
    "acceleration",
    "yaw_rate",
    "yaw_acceleration",
    "lateral_acceleration",
    "lateral_jerk",
    "ref_x",
    "ref_y",
    "target_x",
    "target_y",
    "tracking_error",
)

_NAN = float("nan")


class EgoTelemetry:
    """Column store of per-frame ego records (lists of floats; cheap to append every frame).

    :param max_frames: keep at most this many frames (oldest dropped); ``None`` for no limit.
    """

    def __init__(self, max_frames: int | None = None) -> None:
        if max_frames is not None and max_frames < 1:
            raise ValueError(f"max_frames must be >= 1 or None, got {max_frames!r}")
        self.max_frames = max_frames
        self.columns: dict[str, list[float]] = {name: [] for name in TELEMETRY_FIELDS}
        self.states: list[str] = []
        self._prev_vx = _NAN
        self._prev_vy = _NAN
        self._prev_yaw_rate = _NAN
        self._prev_lat_acc = _NAN

    def __len__(self) -> int:
        return len(self.states)

    def clear(self) -> None:
        """Drop every record and the finite-difference memory."""
        for column in self.columns.values():
            column.clear()
        self.states.clear()
        self._prev_vx = self._prev_vy = self._prev_yaw_rate = self._prev_lat_acc = _NAN

    def record(
        self,
        *,
        t: float,
        x: float,
        y: float,
        heading: float,
        speed: float,
        frame_heading: float,
        vx: float,
        vy: float,
        steering: float,
        acceleration: float,
        yaw_rate: float,
        dt: float,
        ref_x: float,
        ref_y: float,
        target_x: float,
        target_y: float,
        state: str,
    ) -> None:
        """Append one frame (see the module docstring for the definitions).

        :param t: time after the step [s].
        :param x: centre x after the step [m].
        :param y: centre y after the step [m].
        :param heading: heading after the step [rad].
        :param speed: speed after the step [m/s].
        :param frame_heading: heading at the start of the step [rad], for the vehicle-frame projection.
        :param vx: world x velocity of the centre during the step [m/s].
        :param vy: world y velocity of the centre during the step [m/s].
        :param steering: steering angle during the step [rad].
        :param acceleration: longitudinal acceleration during the step [m/s^2].
        :param yaw_rate: heading rate during the step [rad/s].
        :param dt: step duration [s], > 0.
        :param ref_x: reference point x [m].
        :param ref_y: reference point y [m].
        :param target_x: Pure Pursuit target x [m].
        :param target_y: Pure Pursuit target y [m].
        :param state: lane-change state after the step.
        """
        inv_dt = 1.0 / dt
        yaw_acc = (yaw_rate - self._prev_yaw_rate) * inv_dt
        ax = (vx - self._prev_vx) * inv_dt
        ay = (vy - self._prev_vy) * inv_dt
        lat_acc = -ax * math.sin(frame_heading) + ay * math.cos(frame_heading)
        lat_jerk = (lat_acc - self._prev_lat_acc) * inv_dt
        self._prev_vx, self._prev_vy = vx, vy
        self._prev_yaw_rate = yaw_rate
        self._prev_lat_acc = lat_acc
        values = (
            t,
            x,
            y,
            heading,
            speed,
            vx,
            vy,
            steering,
            acceleration,
            yaw_rate,
            yaw_acc,
            lat_acc,
            lat_jerk,
            ref_x,
            ref_y,
            target_x,
            target_y,
            y - ref_y,
        )
        columns = self.columns
        for name, value in zip(TELEMETRY_FIELDS, values, strict=True):
            columns[name].append(value)
        self.states.append(state)
        if self.max_frames is not None and len(self.states) > self.max_frames:
            for column in columns.values():
                del column[0]
            del self.states[0]

    def as_arrays(self) -> dict[str, np.ndarray]:
        """:return: every numeric field as a float array of shape ``(frames,)``, plus ``state`` (str)."""
        out: dict[str, np.ndarray] = {k: np.asarray(v, dtype=np.float64) for k, v in self.columns.items()}
        out["state"] = np.asarray(self.states, dtype=str)
        return out

    def last(self) -> dict[str, float | str]:
        """:return: the most recent record as a dict (empty if nothing was recorded)."""
        if not self.states:
            return {}
        rec: dict[str, float | str] = {k: v[-1] for k, v in self.columns.items()}
        rec["state"] = self.states[-1]
        return rec

    def summary(self, window: float = 0.5) -> dict[str, float]:
        """Comfort and tracking figures over the recorded frames.

        :param window: moving-average window for the jerk [s].
        :return: ``peak_lateral_acceleration`` [m/s^2], ``peak_lateral_jerk`` (raw) and
            ``peak_lateral_jerk_ma`` (moving average over ``window``) [m/s^3],
            ``peak_yaw_acceleration`` [rad/s^2], ``rms_tracking_error`` and ``max_tracking_error`` [m].
        """
        a = self.as_arrays()
        if len(self) == 0:
            return {}
        jerk_ma = moving_average_jerk(a["t"], a["lateral_acceleration"], window)
        err = a["tracking_error"]
        return {
            "peak_lateral_acceleration": _nanmax_abs(a["lateral_acceleration"]),
            "peak_lateral_jerk": _nanmax_abs(a["lateral_jerk"]),
            "peak_lateral_jerk_ma": _nanmax_abs(jerk_ma),
            "peak_yaw_acceleration": _nanmax_abs(a["yaw_acceleration"]),
            "rms_tracking_error": float(np.sqrt(np.mean(err * err))),
            "max_tracking_error": _nanmax_abs(err),
        }


def _nanmax_abs(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.max(np.abs(finite))) if finite.size else _NAN


def moving_average_jerk(
    times: Sequence[float] | np.ndarray,
    lateral_acceleration: Sequence[float] | np.ndarray,
    window: float = 0.5,
) -> np.ndarray:
    """Moving average of the lateral jerk over ``window``, as ISO 11270 specifies it.

    The average of ``d a_lat / dt`` over ``[t - w, t]`` is ``(a_lat(t) - a_lat(t - w)) / w``. With
    frames of constant duration ``dt`` the window is ``n = max(1, round(window / dt))`` frames and
    ``w = n dt`` (0.5 s at 10 Hz; 8 frames = 0.533 s at 15 Hz).

    :param times: frame times [s], equally spaced.
    :param lateral_acceleration: lateral acceleration per frame [m/s^2] (NaN where undefined).
    :param window: averaging window [s], > 0.
    :return: array of the same length [m/s^3]; NaN where the window reaches before the record.
    """
    t = np.asarray(times, dtype=np.float64)
    a = np.asarray(lateral_acceleration, dtype=np.float64)
    out = np.full(a.shape, np.nan)
    if a.size < 2:
        return out
    dt = float(np.median(np.diff(t)))
    n = max(1, round(window / dt))
    if a.size > n:
        out[n:] = (a[n:] - a[:-n]) / (n * dt)
    return out
