"""The ego vehicle: longitudinal command in, quintic lane-change reference + Pure Pursuit steering.

Execution layer of Shi et al. (2019), section III.C. See ``docs/paper-mapping.md`` (eq. 14-18) for
every interpretation made here; the short version:

- The longitudinal acceleration comes from outside (``act({"acceleration": a})``) and persists
  until the next command. Steering is recomputed by Pure Pursuit on *every* ``act`` call,
  ``act(None)`` included, which highway-env makes on every simulation frame.
- Without a lane change the ego tracks the centre line of ``target_lane_index`` (the lane it is
  assigned to, not the closest lane).
- ``start_lane_change(lane)`` plans a quintic ``(x(t), y(t))`` (eq. 14-16) from the current state to
  the target lane centre; ``abort_lane_change()`` replans from the current state back to the lane
  of origin. The reference is tracked as a *path* ``y(x)``: the Pure Pursuit target point is the
  point of the path at distance ``l_d`` from the rear axle, so that longitudinal speed changes made
  by the adjustment module during the manoeuvre change the pace, not the lateral tracking.
- highway-env's bicycle model is integrated about the centre with ``l_f = l_r = LENGTH / 2``; its
  rear-axle point moves exactly as the classical kinematic bicycle of wheelbase ``LENGTH`` (no
  lateral slip, path curvature ``tan(delta) / LENGTH``), so eq. (18) is applied at the rear axle with
  ``L = LENGTH``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from highway_env.road.road import LaneIndex, Road
from highway_env.utils import Vector
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.control.lane_change_timing import LaneChangeTiming, positive
from highway_lc_hrl.control.pure_pursuit import (
    lookahead_distance,
    lookahead_point,
    pure_pursuit_steering_sin,
    wrap_angle,
)
from highway_lc_hrl.control.quintic import QuinticTrajectory
from highway_lc_hrl.road.lane_frame import LaneFrames
from highway_lc_hrl.vehicle.idm_twins import update_lane
from highway_lc_hrl.vehicle.laws import bicycle_rates, bicycle_step, stopping_acceleration
from highway_lc_hrl.vehicle.manoeuvre import LANE_CHANGE_STATES, LaneChangeState, ManoeuvreState
from highway_lc_hrl.vehicle.telemetry import EgoTelemetry

__all__ = ["LANE_CHANGE_STATES", "LaneChangeState", "PurePursuitEgo"]

_ACTION_KEYS = frozenset({"acceleration"})


class PurePursuitEgo(ManoeuvreState, Vehicle):
    """highway-env vehicle steered by Pure Pursuit on a quintic lane-change reference.

    :param road: the road the vehicle drives on.
    :param position: centre position (x, y) [m].
    :param heading: heading [rad].
    :param speed: speed [m/s].
    :param target_lane_index: lane to keep; default the closest lane at construction.
    :param lane_change_duration: fixed manoeuvre duration [s] for lane changes and aborts, or
        ``None`` (default) for the comfort policy (``fixed_duration`` of :attr:`timing`).
    :param design_lateral_acceleration: ... ``design_speed``: the comfort policy's bounds
        (``design_lateral_acceleration`` [m/s^2], ``design_lateral_jerk`` [m/s^3],
        ``min_lane_change_duration`` / ``max_lane_change_duration`` [s], the abort and emergency
        bounds and shortest durations, ``design_speed`` [m/s]); see
        :class:`~highway_lc_hrl.control.lane_change_timing.LaneChangeTiming`, held as :attr:`timing`.
    :param retime_tolerance: relative departure of the longitudinal speed from the one the running
        manoeuvre's path was planned with (``|v - v_p| > retime_tolerance * v_p``) at which the rest
        of the manoeuvre is re-timed: the same lateral profile in time from the ego's point on the
        path, stretched in ``x`` to the current speed, so the lateral acceleration stays the planned
        one in time instead of growing with ``(v / v_p)^2`` on a path the ego drives faster than
        planned (:meth:`retime_reference`). Never in the last ``min_retime_time``.
        ``None``: the path planned at the start is kept (the tracked ``y(x)`` of eq. (14)-(16)).
    :param min_retime_time: no re-timing with less than this of the manoeuvre left [s].
    :param lookahead_gain: look-ahead time ``k`` of ``l_d = clip(k v, lookahead_min, lookahead_max)`` [s].
    :param lookahead_min: smallest look-ahead [m], > ``LENGTH / 2``.
    :param lookahead_max: largest look-ahead [m].
    :param settle_lateral_error: a manoeuvre is complete when the centre is within this lateral
        distance of the target lane centre [m] ...
    :param settle_heading_error: ... its heading within this angle of the lane heading [rad] ...
        (and the centre has passed the end of the reference longitudinally).
    :param max_steering_angle: physical steering limit [rad]; the Pure Pursuit command is clipped to
        it (highway-env's ``ControlledVehicle.MAX_STEERING_ANGLE`` = pi/3 by default).
    :param acceleration_range: (min, max) longitudinal acceleration [m/s^2] the command is clipped
        to, or ``None`` (default) for no clipping (the caller's action space bounds it).
    :param min_lane_change_speed: smallest longitudinal speed [m/s] at which a lane change or abort
        can be planned (the path ``y(x)`` needs ``dx/dt > 0``).
    :param telemetry: ``True`` to record an :class:`EgoTelemetry` every frame, or a recorder to use.
    """

    LENGTH: float = 5.0
    WIDTH: float = 2.0
    MAX_STEERING_ANGLE: float = math.pi / 3
    #: No reversing on a highway: highway-env's ``clip_actions`` stops braking below this speed
    #: [m/s] (its default, -40 m/s, would let a braking ego drive backwards); at 0, a braking step
    #: also stops at 0 within the frame (:func:`~highway_lc_hrl.vehicle.laws.stopping_acceleration`).
    MIN_SPEED: float = 0.0

    # State set by highway-env's RoadObject / Vehicle constructors (declared for the type checker).
    position: np.ndarray
    heading: float
    speed: float
    impact: np.ndarray | None
    crashed: bool
    action: dict[str, float]
    lane_index: LaneIndex | None

    def __init__(
        self,
        road: Road,
        position: Vector,
        heading: float = 0.0,
        speed: float = 0.0,
        *,
        target_lane_index: LaneIndex | None = None,
        lane_change_duration: float | None = None,
        design_lateral_acceleration: float = 1.5,
        design_lateral_jerk: float = 2.5,
        min_lane_change_duration: float = 4.0,
        max_lane_change_duration: float = 10.0,
        abort_lateral_acceleration: float = 2.5,
        abort_lateral_jerk: float = 5.0,
        min_abort_duration: float = 2.0,
        emergency_lateral_acceleration: float = 4.0,
        emergency_lateral_jerk: float = 10.0,
        min_emergency_duration: float = 1.0,
        design_speed: float | None = 15.0,
        lookahead_gain: float = 0.5,
        lookahead_min: float = 6.0,
        lookahead_max: float = 40.0,
        settle_lateral_error: float = 0.05,
        settle_heading_error: float = 0.01,
        max_steering_angle: float = MAX_STEERING_ANGLE,
        acceleration_range: tuple[float, float] | None = None,
        min_lane_change_speed: float = 1.0,
        retime_tolerance: float | None = 0.02,
        min_retime_time: float = 1.0,
        telemetry: bool | EgoTelemetry = False,
    ) -> None:
        super().__init__(road, position, heading, speed)
        self._lanes: LaneFrames | None = None
        #: The duration policy of every manoeuvre (t of eq. (5) and of the quintic).
        self.timing = LaneChangeTiming(
            fixed_duration=lane_change_duration,
            design_lateral_acceleration=design_lateral_acceleration,
            design_lateral_jerk=design_lateral_jerk,
            min_lane_change_duration=min_lane_change_duration,
            max_lane_change_duration=max_lane_change_duration,
            abort_lateral_acceleration=abort_lateral_acceleration,
            abort_lateral_jerk=abort_lateral_jerk,
            min_abort_duration=min_abort_duration,
            emergency_lateral_acceleration=emergency_lateral_acceleration,
            emergency_lateral_jerk=emergency_lateral_jerk,
            min_emergency_duration=min_emergency_duration,
            design_speed=design_speed,
        )
        self.lookahead_gain = float(lookahead_gain)
        if not (math.isfinite(self.lookahead_gain) and self.lookahead_gain >= 0.0):
            raise ValueError(f"lookahead_gain must be finite and >= 0, got {lookahead_gain!r}")
        self.lookahead_min = positive("lookahead_min", lookahead_min)
        self.lookahead_max = positive("lookahead_max", lookahead_max)
        if self.lookahead_min <= 0.5 * self.LENGTH:
            raise ValueError(
                f"lookahead_min must exceed LENGTH / 2 = {0.5 * self.LENGTH} m, got {lookahead_min!r}"
            )
        if self.lookahead_max < self.lookahead_min:
            raise ValueError("lookahead_max must be >= lookahead_min")
        self.settle_lateral_error = positive("settle_lateral_error", settle_lateral_error)
        self.settle_heading_error = positive("settle_heading_error", settle_heading_error)
        self.max_steering_angle = positive("max_steering_angle", max_steering_angle)
        if self.max_steering_angle >= 0.5 * math.pi:
            raise ValueError(f"max_steering_angle must be < pi/2, got {max_steering_angle!r}")
        if acceleration_range is not None:
            lo, hi = (float(v) for v in acceleration_range)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"acceleration_range must be finite (min, max), got {acceleration_range!r}")
            self.acceleration_range: tuple[float, float] | None = (lo, hi)
        else:
            self.acceleration_range = None
        self.min_lane_change_speed = positive("min_lane_change_speed", min_lane_change_speed)
        self.retime_tolerance: float | None = (
            None if retime_tolerance is None else positive("retime_tolerance", retime_tolerance)
        )
        self.min_retime_time = positive("min_retime_time", min_retime_time)

        self.target_lane_index: LaneIndex | None = target_lane_index or self.lane_index
        if self.target_lane_index is not None and self.road is not None:
            self.lanes.lane(self.target_lane_index)  # validates the index
        self.init_manoeuvre_state()  # the state API of ManoeuvreState; the time [s] advanced by step
        self._reference: QuinticTrajectory | None = None
        #: Duration [s] of the running manoeuvre as planned when it started (kept by re-timing).
        self.manoeuvre_duration: float | None = None
        #: Whether the running lane change follows a path fixed in x (``start_lane_change``'s
        #: ``path_length``): never stretched by a re-timing (see :meth:`retime_reference`).
        self.path_fixed = False
        #: Number of re-timings of manoeuvres since construction (``retime_tolerance``).
        self.retimes = 0
        self.acceleration_command = 0.0
        self.target_point: tuple[float, float] = (float(self.position[0]), float(self.position[1]))
        self.action = {"steering": 0.0, "acceleration": 0.0}
        if isinstance(telemetry, EgoTelemetry):
            self.telemetry: EgoTelemetry | None = telemetry
        else:
            self.telemetry = EgoTelemetry() if telemetry else None

    # ------------------------------------------------------------------------------------- state API
    @property
    def reference(self) -> QuinticTrajectory | None:
        """The quintic being tracked, or ``None`` when lane keeping."""
        return self._reference

    @property
    def lanes(self) -> LaneFrames:
        """The lane frames of the road's network the ego steers by (rebuilt if the road changes)."""
        network = self.road.network
        if self._lanes is None or self._lanes.network is not network:
            self._lanes = LaneFrames(network)
        return self._lanes

    # ---------------------------------------------------------------------------------------- control
    def act(self, action: Mapping[str, Any] | None = None) -> None:
        """Set the longitudinal command (if given) and recompute the Pure Pursuit steering.

        :param action: ``None`` (keep the last command), or a mapping with the single optional key
            ``"acceleration"``: longitudinal acceleration [m/s^2], finite. The command persists
            until the next one; it is clipped to ``acceleration_range`` if set.
        :raises ValueError: for an unknown key or a non-finite acceleration.
        """
        if action is not None:
            if not isinstance(action, Mapping):
                raise ValueError(f"action must be None or a mapping with key 'acceleration', got {action!r}")
            unknown = set(action) - _ACTION_KEYS
            if unknown:
                raise ValueError(
                    f"unknown action key(s) {sorted(map(str, unknown))}: the ego takes only 'acceleration' "
                    "(steering is computed by Pure Pursuit)"
                )
            if "acceleration" in action:
                value = action["acceleration"]
                if isinstance(value, (str, bytes)):
                    raise ValueError(f"acceleration must be a finite number, got {value!r}")
                try:
                    acc = float(value)
                except (TypeError, ValueError) as exc:
                    raise ValueError(f"acceleration must be a finite number, got {value!r}") from exc
                if not math.isfinite(acc):
                    raise ValueError(f"acceleration must be finite, got {acc!r}")
                if self.acceleration_range is not None:
                    lo, hi = self.acceleration_range
                    acc = lo if acc < lo else hi if acc > hi else acc
                self.acceleration_command = acc
        self.retime_reference()
        self.action = {"steering": self.steering_control(), "acceleration": self.acceleration_command}

    def lookahead(self) -> float:
        """:return: the current look-ahead distance ``l_d`` [m]."""
        return lookahead_distance(
            float(self.speed),
            gain=self.lookahead_gain,
            minimum=self.lookahead_min,
            maximum=self.lookahead_max,
        )

    def steering_control(self) -> float:
        """Pure Pursuit steering for the current state (eq. 18 at the rear axle, ``L = LENGTH``).

        The target point is on the reference path during a manoeuvre and on the centre line of
        ``target_lane_index`` otherwise, at Euclidean distance ``l_d`` ahead of the rear axle. The
        result is clipped to ``max_steering_angle``. Also stores the target in :attr:`target_point`.

        :return: front steering angle [rad].
        """
        x = float(self.position[0])
        y = float(self.position[1])
        h = float(self.heading)
        half = 0.5 * self.LENGTH
        ch, sh = math.cos(h), math.sin(h)
        rx, ry = x - half * ch, y - half * sh
        ld = self.lookahead()
        ref = self._reference
        if ref is not None:
            tx, ty = lookahead_point(ref.y_at_x, rx, ry, ld)
        elif self.target_lane_index is not None and self.road is not None:
            s, r, _ = self.lanes.frame(self.target_lane_index, rx, ry)
            rem = ld * ld - r * r
            tx, ty = self.lanes.point(self.target_lane_index, s + (math.sqrt(rem) if rem > 0.0 else ld))
        else:
            self.target_point = (x + ld * ch, y + ld * sh)
            return 0.0
        self.target_point = (tx, ty)
        dx, dy = tx - rx, ty - ry
        chord = math.hypot(dx, dy)
        # sin(alpha) with alpha the angle from the heading to the chord: cross(heading, chord) / |chord|.
        sin_alpha = (ch * dy - sh * dx) / chord
        delta = pure_pursuit_steering_sin(sin_alpha, chord, self.LENGTH)
        limit = self.max_steering_angle
        return limit if delta > limit else -limit if delta < -limit else delta

    # ------------------------------------------------------------------------------------ manoeuvres
    def _current_lateral_state(self) -> tuple[float, float, float, float, float]:
        """(x, y, dx/dt, dy/dt, d2y/dt2) of the centre from the model and the last action."""
        h = float(self.heading)
        delta = float(self.action.get("steering", 0.0))
        acc = float(self.action.get("acceleration", 0.0))
        beta, vx, vy, yaw_rate = bicycle_rates(float(self.speed), h, delta, self.LENGTH)
        # d/dt of v sin(h + beta) with beta held: a sin(h + beta) + v cos(h + beta) * yaw_rate.
        ay = acc * math.sin(h + beta) + vx * yaw_rate
        return float(self.position[0]), float(self.position[1]), vx, vy, ay

    @property
    def longitudinal_speed(self) -> float:
        """dx/dt [m/s] of the centre by the kinematic bicycle, ``v cos(h + beta)``: the speed a
        manoeuvre is planned (and re-timed) at, and the one ``min_lane_change_speed`` bounds."""
        return self._current_lateral_state()[2]

    def _lane_change_path(
        self, duration: float, x: float, vx: float, lateral: tuple[float, float, float], target_y: float
    ) -> QuinticTrajectory:
        """Eqs. (14)-(16): the quintic from ``(x, vx)`` and ``lateral`` = (y, dy/dt, d2y/dt2) now to
        the lane centre ``target_y`` at rest laterally after ``duration`` [s], ``x`` at constant ``vx``."""
        t0 = self.time
        return QuinticTrajectory(
            t0, t0 + duration, (x, vx, 0.0), (x + vx * duration, vx, 0.0), lateral, (target_y, 0.0, 0.0)
        )

    def _planning_state(self) -> tuple[float, float, float, float, float]:
        """:meth:`_current_lateral_state`, checked fast enough to plan a manoeuvre from.

        :raises ValueError: for a longitudinal speed below ``min_lane_change_speed``.
        """
        state = self._current_lateral_state()
        vx = state[2]
        if not vx >= self.min_lane_change_speed:
            raise ValueError(
                f"cannot plan a lane change at longitudinal speed {vx:.3f} m/s "
                f"(min_lane_change_speed = {self.min_lane_change_speed} m/s)"
            )
        return state

    def _plan(self, target_y: float, *, abort: bool, emergency: bool = False) -> QuinticTrajectory:
        x, y, vx, vy, ay = self._planning_state()
        duration = self.timing.duration(
            (y, vy, ay), target_y, abort=abort, emergency=emergency, longitudinal_speed=vx
        )
        return self._lane_change_path(duration, x, vx, (y, vy, ay), target_y)

    def _fixed_path(self, target_y: float, path_length: float) -> QuinticTrajectory:
        """The quintic to ``target_y`` over ``path_length`` [m] in x (see :meth:`start_lane_change`),
        its time parameterised at the planned speed ``path_length / duration``."""
        length = positive("path_length", path_length)
        x, y, vx, vy, ay = self._planning_state()
        comfort = self.timing.duration((y, vy, ay), target_y, abort=False)
        duration = min(max(length / vx, comfort), self.timing.max_lane_change_duration)
        planned = length / duration
        scale = planned / vx  # the lateral state in time at the planned speed: the same y'(x), y''(x)
        return self._lane_change_path(duration, x, planned, (y, vy * scale, ay * scale * scale), target_y)

    def planned_lane_change_duration(self, target_lane_index: LaneIndex) -> float:
        """Duration [s] a lane change to ``target_lane_index`` started now would be planned with.

        :param target_lane_index: a lane of the road network, straight along +x.
        :return: the manoeuvre duration [s] (``t`` of the paper's eq. 5).
        """
        _, y, vx, vy, ay = self._current_lateral_state()
        return self.timing.duration(
            (y, vy, ay), self.lanes.centre_y(target_lane_index), abort=False, longitudinal_speed=vx
        )

    def fixed_path_speed(self, target_lane_index: LaneIndex, path_length: float) -> float:
        """The highest longitudinal speed [m/s] at which a lane change to ``target_lane_index``
        over a path fixed at ``path_length`` [m] in x keeps the comfort policy's bounds now: the
        length over the comfort policy's duration without ``design_speed``'s floor.

        :raises ValueError: for a path length that is not a finite number > 0.
        """
        length = positive("path_length", path_length)
        _, y, _, vy, ay = self._current_lateral_state()
        target_y = self.lanes.centre_y(target_lane_index)
        return length / self.timing.duration((y, vy, ay), target_y, abort=False)

    def start_lane_change(
        self, target_lane_index: LaneIndex, path_length: float | None = None
    ) -> QuinticTrajectory:
        """Plan a quintic from the current state to the centre of ``target_lane_index`` and track it.

        With ``path_length`` the path ends ``path_length`` [m] further in x and keeps that shape
        (:attr:`path_fixed`: a re-timing may compress it, never stretch it), so that it reaches its
        lateral offsets no later than at known points: the executor pulls out past a stopped car
        that way (config ``pull_out_gap``). Its duration is the time at the current speed (at least
        the comfort policy's duration without ``design_speed``'s floor, at most
        ``max_lane_change_duration``), and the lateral envelope bounds the speed on it.

        :param target_lane_index: the lane to change to (any lane of the network, straight along +x,
            other than the current ``target_lane_index``).
        :param path_length: the path's length in x [m], or ``None`` (the default) for the comfort
            policy's plan, re-timed as the speed changes.
        :return: the planned reference (also :attr:`reference`).
        :raises RuntimeError: if a lane change or abort is already running.
        :raises ValueError: for an unknown lane, the current lane, a speed below
            ``min_lane_change_speed``, or a path length that is not a finite number > 0.
        """
        if self.lane_change_active:
            raise RuntimeError(f"a manoeuvre is already running (state {self._state!r})")
        target_lane_index = tuple(target_lane_index)
        if target_lane_index == self.target_lane_index:
            raise ValueError(f"the ego already keeps lane {target_lane_index!r}")
        target_y = self.lanes.centre_y(target_lane_index)
        if path_length is None:
            reference = self._plan(target_y, abort=False)
        else:
            reference = self._fixed_path(target_y, path_length)
        self.path_fixed = path_length is not None
        self.begin_manoeuvre(self.target_lane_index, target_lane_index)
        self.target_lane_index = target_lane_index
        self._reference = reference
        self.manoeuvre_duration = reference.duration
        return reference

    def abort_lane_change(self, emergency: bool = False) -> QuinticTrajectory:
        """Replan from the current state (lateral velocity and acceleration included) back to the
        centre of the lane of origin, with the abort bounds; once settled the state is ``"aborted"``.

        :param emergency: plan with the emergency bounds (``emergency_lateral_acceleration``, ...)
            instead of the abort bounds.
        :return: the new reference.
        :raises RuntimeError: if no lane change is active.
        """
        if self._state != LaneChangeState.ACTIVE or self.origin_lane_index is None:
            raise RuntimeError(f"no active lane change to abort (state {self._state!r})")
        reference = self._plan(self.lanes.centre_y(self.origin_lane_index), abort=True, emergency=emergency)
        self.path_fixed = False
        self.target_lane_index = self.origin_lane_index
        self._reference = reference
        self.manoeuvre_duration = reference.duration
        self.begin_abort()
        return reference

    def retime_reference(self) -> bool:
        """Re-time the running manoeuvre to the current speed if it departed from the planned one
        by more than ``retime_tolerance`` (see the class docstring); called by :meth:`act`.

        The rest of the manoeuvre keeps its lateral profile in time from where the ego is on the
        path: with ``tau`` the reference's time at the ego's ``x``, the new reference runs the old
        one's ``y(tau + s)`` (the same quintic, from its state at ``tau`` to the lane centre) over
        ``s`` in ``[0, t_t - tau]``, at the current speed in ``x``. A faster ego therefore ends
        sooner, with the planned lateral acceleration. A lane change (not an abort) may also be
        shortened to the duration the comfort policy gives from that state at the current speed,
        never lengthened: one planned long for a slow start (``design_speed``) ends sooner once the
        ego is faster. A path fixed in x (:attr:`path_fixed`) is re-timed only to a lower speed:
        that compresses it in x, so it still reaches every lateral offset no later in x, and keeps the
        lateral profile in time while the ego slows (a path kept in x would move sideways only as
        fast as the ego moves on). It stays fixed, never stretched again.

        :return: whether the reference was replaced.
        """
        ref = self._reference
        tolerance = self.retime_tolerance
        if ref is None or tolerance is None:
            return False
        planned = ref.planned_speed
        vx = self.longitudinal_speed
        if abs(vx - planned) <= tolerance * planned or vx < self.min_lane_change_speed:
            return False
        if self.path_fixed and vx > planned:
            return False  # a fixed path is never stretched in x: it must reach its offsets where planned
        x = float(self.position[0])
        tau = min(max(ref.time_at_x(x), ref.t_i), ref.t_t)
        remaining = ref.t_t - tau
        if remaining < self.min_retime_time:
            return False
        _, y = ref.position(tau)
        _, vy = ref.velocity(tau)
        _, ay = ref.acceleration(tau)
        if self._state == LaneChangeState.ACTIVE:
            # a lane change planned long for a slow start (design_speed) may end sooner once faster
            policy = self.timing.duration((y, vy, ay), ref.end_y, abort=False, longitudinal_speed=vx)
            remaining = max(min(remaining, policy), self.min_retime_time)
        self._reference = self._lane_change_path(remaining, x, vx, (y, vy, ay), ref.end_y)
        self.retimes += 1
        return True

    def _update_lane_change_state(self) -> None:
        ref = self._reference
        if ref is None or self.target_lane_index is None:
            return
        x = float(self.position[0])
        if x < ref.end_x:
            return
        _, r, lane_heading = self.lanes.frame(self.target_lane_index, x, float(self.position[1]))
        if abs(r) <= self.settle_lateral_error and (
            abs(wrap_angle(float(self.heading) - lane_heading)) <= self.settle_heading_error
        ):
            self.settle_manoeuvre()
            self._reference = None
            self.manoeuvre_duration = None
            self.path_fixed = False

    def reference_point(self) -> tuple[float, float]:
        """The point of the tracked path at the centre's longitudinal position.

        :return: (x [m], y [m]) on the reference during a manoeuvre, on the kept lane's centre
            line otherwise.
        """
        x = float(self.position[0])
        y = float(self.position[1])
        if self._reference is not None:
            return x, self._reference.y_at_x(x)
        if self.target_lane_index is None or self.road is None:
            return x, y
        s, _, _ = self.lanes.frame(self.target_lane_index, x, y)
        return self.lanes.point(self.target_lane_index, s)

    # ------------------------------------------------------------------------------------- dynamics
    def on_state_update(self) -> None:
        """``Vehicle.on_state_update`` (the closest lane, with the heading term), through the road's
        float ``closest_lane_index`` when it has one (:class:`~highway_lc_hrl.road.FastRoad`; the
        same lane as highway-env's numpy search), highway-env's own code on any other road."""
        update_lane(self)

    def step(self, dt: float) -> None:
        """highway-env's ``Vehicle.step`` (same kinematic bicycle, same update order, floats instead
        of numpy scalars), then the lane-change state update and the telemetry record.

        :param dt: integration step [s].
        """
        self.clip_actions()
        if self.MIN_SPEED >= 0.0 and not self.crashed:
            # no reversing: a braking step stops at 0 within the frame
            self.action["acceleration"] = stopping_acceleration(
                self.action["acceleration"], float(self.speed), dt
            )
        delta_f = self.action["steering"]
        acc = self.action["acceleration"]
        heading0 = float(self.heading)
        position = self.position
        x, y, heading, speed, vx, vy, yaw_rate = bicycle_step(
            float(position[0]), float(position[1]), heading0, float(self.speed), delta_f, acc, self.LENGTH, dt
        )
        position[0] = x
        position[1] = y
        if self.impact is not None:
            self.position += self.impact
            self.crashed = True
            self.impact = None
        self.heading = heading
        self.speed = speed
        self.on_state_update()
        self.time += dt
        self._update_lane_change_state()
        if self.telemetry is not None:
            ref_x, ref_y = self.reference_point()
            self.telemetry.record(
                t=self.time,
                x=float(position[0]),
                y=float(position[1]),
                heading=self.heading,
                speed=self.speed,
                frame_heading=heading0,
                vx=vx,
                vy=vy,
                steering=delta_f,
                acceleration=acc,
                yaw_rate=yaw_rate,
                dt=dt,
                ref_x=ref_x,
                ref_y=ref_y,
                target_x=self.target_point[0],
                target_y=self.target_point[1],
                state=self._state,
            )
