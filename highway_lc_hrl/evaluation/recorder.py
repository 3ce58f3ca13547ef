"""Recording one episode: :class:`EpisodeRecorder` reads a lane-change env's state while the episode
runs and produces an :class:`~highway_lc_hrl.evaluation.episode.EpisodeMetrics`; :func:`run_episode`
drives a whole episode with a policy.

- Safety is sampled after every env step (control steps; macro-step boundaries in the decision env)
  or, with ``per_frame=True``, after every simulation frame (the env's frame callback,
  :meth:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv.add_frame_callback`).
- Comfort peaks come from the ego telemetry (per simulation frame, any env) when the env config has
  ``record_trajectory=True``, else from the recorder's own samples of the ego's centre (identical at
  frame resolution, smoothed at macro-step spacing).
- Whether the safety layer acted is read after every env step (the guard lowered the command, or
  the RSS proper response or the emergency brake engaged), to tell hard braking the safety layer
  demanded from hard braking of the policy's own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, SupportsFloat

import numpy as np

from highway_lc_hrl.evaluation.episode import EpisodeMetrics
from highway_lc_hrl.evaluation.kinematics import (
    HARD_BRAKING_WINDOW,
    ISO_HARD_BRAKING_DECELERATION,
    JERK_WINDOW,
    FloatArray,
    hard_braking_demanded,
    lateral_acceleration_from_positions,
    moving_average_jerk,
    peak_abs,
    peak_deceleration,
    peak_windowed_deceleration,
    time_average,
)
from highway_lc_hrl.evaluation.safety_measures import VehicleState, instant_safety

if TYPE_CHECKING:
    import gymnasium as gym

_NAN = float("nan")


class _Comfort(NamedTuple):
    """The comfort figures of an episode (see :class:`EpisodeMetrics` for the definitions)."""

    peak_lateral_acceleration: float
    peak_lateral_jerk: float
    peak_longitudinal_deceleration: float
    peak_longitudinal_jerk: float
    peak_deceleration_2s: float
    hard_braking_2s_demanded: bool
    mean_speed: float
    source: str


class EpisodeRecorder:
    """Collects what :class:`EpisodeMetrics` needs while an episode of a lane-change env runs.

    Usage::

        recorder = EpisodeRecorder(env)
        obs, info = env.reset(seed=seed)
        recorder.reset(obs, info)
        while not recorder.done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            recorder.step(obs, reward, terminated, truncated, info)
        metrics = recorder.metrics()

    It reads ``env.unwrapped`` (any registered id, through any wrappers, the decision env's macro
    step included). A *sample* (time, ego centre and speed, TTC / gap / centre distance) is taken
    after ``reset`` and after every ``step``: at control rate in the control-rate envs, at
    macro-step boundaries (every ``decision_period`` control steps) in ``lane-change-decision-v0``.
    With ``per_frame=True`` a sample is taken after every simulation frame instead, through the env's
    frame callback (:meth:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv.add_frame_callback`, added at
    :meth:`reset`, removed when the episode ends or by :meth:`detach`).

    Lane-change times are read from the ego (``lane_change_start_time`` / ``lane_change_end_time``,
    frame resolution) and the env (``lane_change_start_step``), so they are exact at any sampling.

    After every ``step`` the recorder also reads whether the safety layer acted during it (the
    values ``info`` carries: ``guard_active``, or an increase of ``guard_interventions``,
    ``proper_responses`` or ``emergency_brakes``) and keeps the step's time interval in
    :attr:`interventions` if so: control-step resolution, a macro step in the decision env.

    :param env: a lane-change env, possibly wrapped.
    :param per_frame: sample after every simulation frame.
    :param jerk_window: moving-average window of the lateral jerk [s].
    :param seed: stored in the metrics.
    :raises TypeError: if ``env.unwrapped`` is not a lane-change env of this package.
    """

    def __init__(
        self,
        env: gym.Env,
        *,
        per_frame: bool = False,
        jerk_window: float = JERK_WINDOW,
        seed: int | None = None,
    ) -> None:
        from highway_lc_hrl.envs.base import LaneChangeBaseEnv

        base = env.unwrapped
        if not isinstance(base, LaneChangeBaseEnv):
            raise TypeError(
                f"EpisodeRecorder needs a highway_lc_hrl lane-change env, got {type(base).__name__}"
            )
        if not jerk_window > 0.0:
            raise ValueError(f"jerk_window must be > 0, got {jerk_window!r}")
        self.env = env
        self.base: Any = base
        self.per_frame = bool(per_frame)
        self.jerk_window = float(jerk_window)
        self.seed = seed
        spec = getattr(env, "spec", None) or getattr(base, "spec", None)
        self.env_id: str | None = spec.id if spec is not None else None
        self._frame_callback: int | None = None
        self._started = False
        self._clear()

    # ----------------------------------------------------------------------------------- recording
    def _clear(self) -> None:
        self.times: list[float] = []
        self.xs: list[float] = []
        self.ys: list[float] = []
        self.headings: list[float] = []
        self.speeds: list[float] = []
        self.ttcs: list[float] = []
        self.gaps: list[float] = []
        self.centre_distances: list[float] = []
        self._crash_sample: int | None = None
        self._ego: Any = None
        self._road: Any = None
        self.steps = 0
        self.episode_return = 0.0
        self.terminated = False
        self.truncated = False
        self._completion: tuple[float, float] | None = None  # (attempt start, end) [s]
        #: (start, end) [s] of the env steps during which the safety layer acted.
        self.interventions: list[tuple[float, float]] = []
        self._step_start = _NAN
        self._safety_counts: tuple[int, int, int] = (0, 0, 0)

    @property
    def done(self) -> bool:
        """Whether the episode ended (terminated or truncated)."""
        return self.terminated or self.truncated

    def reset(self, obs: Any = None, info: Mapping[str, Any] | None = None) -> None:
        """Start a new episode; call it right after ``env.reset``.

        :param obs: the reset observation (unused; for symmetry with ``env.reset``).
        :param info: the reset info (unused).
        """
        self.detach()
        self._clear()
        self._started = True
        self._ego = self.base.vehicle
        self._road = self.base.road
        self._sample()
        self._step_start = self.times[0]
        _, self._safety_counts = self._safety_state()
        if self.per_frame:
            self._frame_callback = self.base.add_frame_callback(self._on_frame)

    def step(
        self,
        obs: Any = None,
        reward: SupportsFloat = 0.0,
        terminated: bool = False,
        truncated: bool = False,
        info: Mapping[str, Any] | None = None,
    ) -> None:
        """Record one env step; call it right after ``env.step`` with what it returned.

        :param obs: the observation (unused).
        :param reward: the reward (summed into ``episode_return``).
        :param terminated: the step's ``terminated``.
        :param truncated: the step's ``truncated``.
        :param info: the step's info (unused: the recorder reads the env).
        :raises RuntimeError: before :meth:`reset`, after the episode ended, or if the env was reset
            without calling :meth:`reset`.
        """
        if not self._started:
            raise RuntimeError("call EpisodeRecorder.reset() after env.reset() first")
        if self.done:
            raise RuntimeError("the episode already ended; call EpisodeRecorder.reset() for a new one")
        if self.base.vehicle is not self._ego or self.base.road is not self._road:
            raise RuntimeError("the env was reset without EpisodeRecorder.reset()")
        self.steps += 1
        self.episode_return += float(reward)
        self.terminated, self.truncated = bool(terminated), bool(truncated)
        if not self.per_frame:
            self._sample()
        self._record_safety()
        if self._completion is None and self.base.lane_change_completed:
            ego = self._ego
            end = ego.lane_change_end_time
            start = ego.lane_change_start_time
            self._completion = (
                self._snap(float(start)) if start is not None else _NAN,
                self._snap(float(end)) if end is not None else _NAN,
            )
        if self.done:
            self.detach()

    def _sample(self) -> None:
        ego = self._ego
        state = _vehicle_state(ego)
        others = [_vehicle_state(v) for v in self._road.vehicles if v is not ego]
        safety = instant_safety(state, others)
        self.times.append(self._snap(float(ego.time)))
        self.xs.append(state.x)
        self.ys.append(state.y)
        self.headings.append(state.heading)
        self.speeds.append(state.speed)
        self.ttcs.append(safety.ttc)
        self.gaps.append(safety.gap)
        self.centre_distances.append(safety.centre_distance)
        if self._crash_sample is None and bool(ego.crashed):
            self._crash_sample = len(self.times) - 1

    def _safety_state(self) -> tuple[bool, tuple[int, int, int]]:
        """(guard lowered the last command, (guard interventions, proper responses, emergency brakes))."""
        executor = getattr(self.base, "executor", None)
        if executor is None:
            return False, (0, 0, 0)
        counts = (
            int(getattr(executor, "guard_interventions", 0)),
            int(getattr(executor, "proper_responses", 0)),
            int(getattr(executor, "emergency_brakes", 0)),
        )
        return bool(getattr(executor, "guard_active", False)), counts

    def _record_safety(self) -> None:
        """Keep the interval of the step just taken if the safety layer acted during it."""
        active, counts = self._safety_state()
        end = self._snap(float(self._ego.time))
        acted = active or any(now > before for now, before in zip(counts, self._safety_counts, strict=True))
        if acted and end > self._step_start:
            self.interventions.append((self._step_start, end))
        self._safety_counts = counts
        self._step_start = end

    def _snap(self, t: float) -> float:
        """A time on the simulation-frame grid (removes the rounding of the ego's summed ``dt``)."""
        frequency = float(self.base.config["simulation_frequency"])
        return round(t * frequency) / frequency

    def _on_frame(self, env: Any) -> None:
        """The frame callback: one sample right after the simulation frame.

        :param env: the env that simulated the frame (``self.base``).
        """
        self._sample()

    def detach(self) -> None:
        """Remove the per-frame callback, if added (idempotent)."""
        if self._frame_callback is not None:
            self.base.remove_frame_callback(self._frame_callback)
            self._frame_callback = None

    def samples(self) -> dict[str, FloatArray]:
        """The recorder's samples, one entry per sample: ``t`` [s], ``x``, ``y`` [m], ``heading``
        [rad], ``speed`` [m/s], ``ttc`` [s], ``gap`` and ``centre_distance`` [m]."""
        return {
            "t": np.asarray(self.times, dtype=np.float64),
            "x": np.asarray(self.xs, dtype=np.float64),
            "y": np.asarray(self.ys, dtype=np.float64),
            "heading": np.asarray(self.headings, dtype=np.float64),
            "speed": np.asarray(self.speeds, dtype=np.float64),
            "ttc": np.asarray(self.ttcs, dtype=np.float64),
            "gap": np.asarray(self.gaps, dtype=np.float64),
            "centre_distance": np.asarray(self.centre_distances, dtype=np.float64),
        }

    # ------------------------------------------------------------------------------------- results
    def _longitudinal(self, boundaries: FloatArray, acceleration: FloatArray) -> tuple[float, float, bool]:
        """(peak averaged longitudinal jerk, peak 2 s deceleration, hard braking demanded) of the
        acceleration held on ``(boundaries[i], boundaries[i+1]]``."""
        if acceleration.size == 0:
            return _NAN, _NAN, False
        jerk = moving_average_jerk(boundaries[1:], acceleration, self.jerk_window)
        demanded = hard_braking_demanded(
            boundaries, acceleration, self.interventions, HARD_BRAKING_WINDOW, ISO_HARD_BRAKING_DECELERATION
        )
        return peak_abs(jerk), peak_windowed_deceleration(boundaries, acceleration), demanded

    def _comfort(self, collision: bool) -> _Comfort:
        """The comfort figures, from the telemetry if recorded, else from the samples."""
        telemetry = getattr(self._ego, "telemetry", None)
        if telemetry is not None and len(telemetry) > 0:
            a = telemetry.as_arrays()
            t, lat, acc, speed = a["t"], a["lateral_acceleration"], a["acceleration"], a["speed"]
            end = len(t)
            if collision:
                end = _pre_crash_frames(acc, speed, a["steering"])
            jerk = moving_average_jerk(t[:end], lat[:end], self.jerk_window)
            frame = 1.0 / float(self.base.config["simulation_frequency"])
            # frame k's acceleration holds from t_k - frame to t_k
            longitudinal = self._longitudinal(np.concatenate([t[:1] - frame, t[:end]]), acc[:end])
            if abs(t[0] - self.times[0] - frame) < 0.5 * frame:  # the reset state, then frame 1
                mean_speed = time_average(
                    np.concatenate([[self.times[0]], t]), np.concatenate([[self.speeds[0]], speed])
                )
            else:
                mean_speed = time_average(t, speed)
            return _Comfort(
                peak_abs(lat[:end]),
                peak_abs(jerk),
                peak_deceleration(acc[:end]),
                *longitudinal,
                mean_speed,
                "telemetry",
            )
        s = self.samples()
        t, y, v = s["t"], s["y"], s["speed"]
        mean_speed = time_average(t, v)
        end_pos = end_speed = len(t)
        if self._crash_sample is not None:
            c = self._crash_sample
            # The crash sample's position holds highway-env's impact displacement: not a motion.
            end_pos = c
            # Its speed is a real motion if the last interval is one frame; later frames brake a
            # crashed vehicle at -speed.
            frames = int(self.base.config["simulation_frequency"])
            one_frame = c >= 1 and round((t[c] - t[c - 1]) * frames) <= 1
            end_speed = c + 1 if one_frame else c
        lat = lateral_acceleration_from_positions(
            t[:end_pos], s["x"][:end_pos], y[:end_pos], s["heading"][:end_pos]
        )
        jerk = moving_average_jerk(t[:end_pos], lat, self.jerk_window)
        tv, vv = t[:end_speed], v[:end_speed]
        acc = np.diff(vv) / np.diff(tv) if tv.size >= 2 else np.empty(0)
        return _Comfort(
            peak_abs(lat),
            peak_abs(jerk),
            peak_deceleration(acc),
            *self._longitudinal(tv, acc),
            mean_speed,
            "frames" if self.per_frame else "steps",
        )

    def metrics(self) -> EpisodeMetrics:
        """The episode's metrics (of the part recorded so far if it has not ended).

        :raises RuntimeError: before :meth:`reset`.
        """
        if not self._started or not self.times:
            raise RuntimeError("call EpisodeRecorder.reset() after env.reset() first")
        base = self.base
        ego = self._ego
        policy_frequency = float(base.config["policy_frequency"])
        collision = bool(ego.crashed)
        completed = bool(base.lane_change_completed)
        start_step = base.lane_change_start_step
        first_start = float(start_step) / policy_frequency if start_step is not None else _NAN
        if self._completion is not None:
            attempt_start, end = self._completion
            duration = self._snap(end - attempt_start)
            total = self._snap(end - first_start)
            to_complete = end
        else:
            duration = total = to_complete = _NAN
        comfort = self._comfort(collision)
        record = getattr(base, "collision", None) if collision else None
        ttc = np.asarray(self.ttcs, dtype=np.float64)
        interval = float(np.median(np.diff(self.times))) if len(self.times) >= 2 else _NAN
        return EpisodeMetrics(
            seed=self.seed,
            env_id=self.env_id,
            steps=self.steps,
            control_steps=int(base.control_steps),
            episode_length=float(base.time),
            episode_return=self.episode_return,
            terminated=self.terminated,
            truncated=self.truncated,
            collision=collision,
            reached_end=bool(base.reached_end),
            lane_change_started=bool(base.lane_change_started),
            lane_change_completed=completed,
            lane_change_success=completed and not collision,
            aborts=int(base.lane_change_aborts),
            lane_change_start_time=first_start,
            lane_change_duration=duration,
            lane_change_total_duration=total,
            time_to_complete=to_complete,
            peak_lateral_acceleration=comfort.peak_lateral_acceleration,
            peak_lateral_jerk=comfort.peak_lateral_jerk,
            peak_longitudinal_deceleration=comfort.peak_longitudinal_deceleration,
            min_ttc=float(np.min(ttc)),
            min_gap=_nanmin(self.gaps),
            min_centre_distance=_nanmin(self.centre_distances),
            mean_speed=comfort.mean_speed,
            comfort_source=comfort.source,
            safety_interval=interval,
            at_fault_collision=bool(collision and record is not None and record.at_fault),
            collision_role="" if record is None else record.role,
            collision_kind="" if record is None else record.kind,
            peak_longitudinal_jerk=comfort.peak_longitudinal_jerk,
            peak_deceleration_2s=comfort.peak_deceleration_2s,
            hard_braking_2s=comfort.peak_deceleration_2s > ISO_HARD_BRAKING_DECELERATION,
            hard_braking_2s_demanded=comfort.hard_braking_2s_demanded,
            traffic_collision=not collision
            and any(bool(v.crashed) for v in base.road.vehicles if v is not ego),
        )


def _vehicle_state(vehicle: Any) -> VehicleState:
    """What the safety measures need of a highway-env vehicle (position [m], speed [m/s], heading
    [rad], size [m])."""
    return VehicleState(
        float(vehicle.position[0]),
        float(vehicle.position[1]),
        float(vehicle.speed),
        float(vehicle.heading),
        float(vehicle.LENGTH),
        float(vehicle.WIDTH),
    )


def _nanmin(values: Sequence[float]) -> float:
    v = np.asarray(values, dtype=np.float64)
    v = v[~np.isnan(v)]
    return float(np.min(v)) if v.size else _NAN


def _pre_crash_frames(acceleration: FloatArray, speed: FloatArray, steering: FloatArray) -> int:
    """Number of telemetry frames before the trailing frames of a crashed vehicle.

    highway-env brakes a crashed vehicle with ``acceleration = -speed`` and zero steering
    (``Vehicle.clip_actions``); those frames (after the crash frame, within its control step) are
    dropped from the comfort peaks. Frame ``k`` is such a frame when ``a_k == -v_{k-1}`` exactly
    and ``steering_k == 0``.
    """
    end = len(acceleration)
    while end >= 2 and steering[end - 1] == 0.0 and acceleration[end - 1] == -speed[end - 2]:
        end -= 1
    return end


#: A policy: a callable ``observation -> action`` or an object with SB3-style ``predict``.
Policy = Any


def _act(policy: Policy, obs: Any) -> Any:
    predict = getattr(policy, "predict", None)
    if callable(predict):
        action, _ = predict(obs, deterministic=True)
        return action
    if callable(policy):
        return policy(obs)
    raise TypeError(f"policy must be callable or have predict(obs, deterministic=True), got {policy!r}")


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int | None = None,
    *,
    per_frame: bool = False,
    options: dict[str, Any] | None = None,
) -> EpisodeMetrics:
    """Run one episode with ``policy`` and return its metrics.

    :param env: a lane-change env, possibly wrapped (left open).
    :param policy: a callable ``observation -> action``, or an object with SB3's
        ``predict(observation, deterministic=True) -> (action, state)`` (preferred when both exist).
    :param seed: the reset seed.
    :param per_frame: sample the safety measures every simulation frame (see :class:`EpisodeRecorder`).
    :param options: reset options.
    """
    recorder = EpisodeRecorder(env, per_frame=per_frame, seed=seed)
    obs, info = env.reset(seed=seed, options=options)
    recorder.reset(obs, info)
    try:
        while not recorder.done:
            obs, reward, terminated, truncated, info = env.step(_act(policy, obs))
            recorder.step(obs, float(reward), bool(terminated), bool(truncated), info)
    finally:
        recorder.detach()
    return recorder.metrics()
