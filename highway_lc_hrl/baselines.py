"""Baselines a user would pick instead of the hierarchical agent, on the same scenario and metrics.

Three ways to do the lane change of Shi et al. (2019) without the paper's learned layers, each usable
on its own and each evaluated with :mod:`highway_lc_hrl.metrics` like the hierarchical agent:

- :class:`GapAcceptancePolicy` (``gap-acceptance``): a classic critical-gap rule decides *when*
  (decision 1 while the target gap's lead and lag gaps exceed their critical values), the default
  longitudinal policies (:class:`~highway_lc_hrl.envs.policies.IDMFollowingPolicy`,
  :class:`~highway_lc_hrl.envs.policies.GapSeekingPolicy`) drive, and our executor (quintic + Pure
  Pursuit, the env's start and abort rules) does *how*. It acts on ``lane-change-v0``.
- :class:`IDMMobilLaneChangeEnv` (``idm-mobil-lane-change-v0``): the ego is highway-env's own
  ``IDMVehicle`` with MOBIL lane changes, given the incentive to reach the target lane through
  highway-env's route mechanism (MOBIL then only checks its safety criterion), and highway-env's own
  lateral controller executes the change. Its action space is ``Discrete(1)``: the ego drives itself.
- :class:`FlatLaneChangeEnv` (``flat-lane-change-v0``): the ego is highway-env's ``MDPVehicle``
  driven by highway-env's discrete meta-actions (``LANE_LEFT``, ``IDLE``, ``LANE_RIGHT``,
  ``FASTER``, ``SLOWER``), one every ``decision_period`` control steps, for an end-to-end learner
  (``train/flat_dqn.py`` trains SB3's DQN on it). Reward: ``target_lane_reward`` when the lane
  change into the target lane completes, ``collision_reward`` on a crash and ``-time_penalty`` per
  second.

Both envs subclass :class:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv`: same road, scenario
sampling (the same seed gives the same initial scene as ``lane-change-v0``), traffic, stress events,
observation (eq. (1), :class:`~highway_lc_hrl.envs.observation.LaneChangeObservation`), info keys and
config keys. Only the ego differs. Its manoeuvre is tracked by the rule of our ego
(:class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo`): a lane change *starts* on the frame the ego's
``target_lane_index`` first differs from the lane it keeps and *completes* when its centre is within
0.05 m of the target lane's centre line with a heading within 0.01 rad of the lane's; it is
*aborted* when the target lane is set back to the lane of origin before that. So the phases,
``lane_change_*`` info keys, the ``lane_change_start_time`` / ``lane_change_end_time`` read by
:class:`~highway_lc_hrl.metrics.EpisodeRecorder` and the per-frame
:class:`~highway_lc_hrl.vehicle.telemetry.EgoTelemetry` (``record_trajectory=True``) mean the same
for every agent. Both egos saturate their longitudinal acceleration at ``acceleration_range``, the
actuator bounds our agents act within.

Config keys that only our executor reads (``lane_change_duration``, ``abort_unsafe_lane_change``)
have no effect in these two envs.

The envs are registered (idempotently) when this module is imported:
``gym.make("highway_lc_hrl.baselines:flat-lane-change-v0")`` works without a prior import.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry
from highway_env.envs.common.action import DiscreteMetaAction
from highway_env.road.road import LaneIndex
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle, MDPVehicle
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.envs.action import LaneChangeActionType, ParsedAction
from highway_lc_hrl.envs.base import LaneChangeBaseEnv
from highway_lc_hrl.envs.config import default_config
from highway_lc_hrl.envs.policies import GapSeekingPolicy, IDMFollowingPolicy
from highway_lc_hrl.envs.scenario import VehicleSpec
from highway_lc_hrl.safety.executor import LaneChangeExecutor, Phase
from highway_lc_hrl.vehicle.telemetry import EgoTelemetry

__all__ = [
    "BASELINE_ENV_IDS",
    "FlatLaneChangeEnv",
    "GapAcceptancePolicy",
    "IDMMobilLaneChangeEnv",
    "MetaActionEgo",
    "MobilEgo",
    "ObservedManoeuvre",
    "critical_lag_gap",
    "critical_lead_gap",
    "register_baseline_envs",
]

#: Registered ids of the baseline envs, mapped to their entry points.
BASELINE_ENV_IDS: dict[str, str] = {
    "idm-mobil-lane-change-v0": "highway_lc_hrl.baselines:IDMMobilLaneChangeEnv",
    "flat-lane-change-v0": "highway_lc_hrl.baselines:FlatLaneChangeEnv",
}

#: Settle rule of a manoeuvre, the same as :class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo`'s
#: defaults: lateral distance to the target lane centre [m] and heading error [rad].
SETTLE_LATERAL_ERROR = 0.05
SETTLE_HEADING_ERROR = 0.01


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _lane_tuple(index: Any) -> LaneIndex:
    return (str(index[0]), str(index[1]), int(index[2]))


# ============================================================================ the tracked egos


class _TrackedEgo(Vehicle):
    """Manoeuvre tracking, actuator saturation and telemetry for a highway-env controlled ego.

    Mixed in before a highway-env vehicle class (``class MobilEgo(_TrackedEgo, IDMVehicle)``); the
    subclass calls :meth:`_init_tracking` at the end of its constructor. The attributes and
    properties are those of :class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo` that the env, the
    metrics recorder and the viewer read.
    """

    #: Lane-change duration [s] reported by :meth:`planned_lane_change_duration` (t of eq. (5), used
    #: in the ``desired_target_distance`` term of ``info["rewards"]`` only): about what highway-env's
    #: lane-centre controller takes to pass the settle test (1.7-2.0 s measured on nominal seeds).
    NOMINAL_LANE_CHANGE_DURATION: ClassVar[float] = 2.0
    MIN_SPEED: float = 0.0

    target_lane_index: LaneIndex
    position: np.ndarray
    heading: float
    speed: float
    crashed: bool
    action: dict[str, float]
    road: Any

    def _init_tracking(
        self,
        acceleration_range: Sequence[float] | None,
        telemetry: bool,
        settle_lateral_error: float = SETTLE_LATERAL_ERROR,
        settle_heading_error: float = SETTLE_HEADING_ERROR,
    ) -> None:
        """Set up the tracking state.

        :param acceleration_range: (min, max) longitudinal acceleration [m/s^2] every command is
            saturated to, or ``None``.
        :param telemetry: record an :class:`EgoTelemetry` every frame.
        :param settle_lateral_error: settle tolerance on the lateral offset [m].
        :param settle_heading_error: settle tolerance on the heading [rad].
        """
        self.acceleration_range: tuple[float, float] | None = (
            None
            if acceleration_range is None
            else (float(acceleration_range[0]), float(acceleration_range[1]))
        )
        self.settle_lateral_error = float(settle_lateral_error)
        self.settle_heading_error = float(settle_heading_error)
        self.telemetry: EgoTelemetry | None = EgoTelemetry() if telemetry else None
        #: Simulated time of this vehicle [s], advanced by :meth:`step`.
        self.time = 0.0
        #: The lane the ego keeps when no manoeuvre runs.
        self.kept_lane_index: LaneIndex = _lane_tuple(self.target_lane_index)
        self.origin_lane_index: LaneIndex | None = None
        self.requested_lane_index: LaneIndex | None = None
        #: Start / settle time of the current or last manoeuvre [s] (aborts included).
        self.lane_change_start_time: float | None = None
        self.lane_change_end_time: float | None = None
        #: Number of manoeuvres withdrawn before they settled.
        self.aborts = 0
        self._state = "idle"
        self._command = 0.0
        self.target_point: tuple[float, float] = (float(self.position[0]), float(self.position[1]))

    # ------------------------------------------------------------------ the ego API
    @property
    def lane_change_state(self) -> str:
        """``idle``, ``active`` (changing lanes), ``completed`` (settled in the requested lane),
        ``aborting`` (returning to the lane of origin) or ``aborted`` (settled back in it)."""
        return self._state

    @property
    def lane_change_active(self) -> bool:
        """Whether a lane change or an abort is running."""
        return self._state in ("active", "aborting")

    @property
    def reference(self) -> None:
        """No planned reference path: highway-env's controllers steer towards a lane centre."""
        return None

    @property
    def acceleration_command(self) -> float:
        """The last longitudinal command after saturation [m/s^2] (the observation's ``a_ego``)."""
        return self._command

    def planned_lane_change_duration(self, target_lane_index: LaneIndex) -> float:
        """Nominal manoeuvre duration [s] (:attr:`NOMINAL_LANE_CHANGE_DURATION`).

        :param target_lane_index: the lane (unused: highway-env's controller plans no duration).
        """
        return float(self.NOMINAL_LANE_CHANGE_DURATION)

    # ------------------------------------------------------------------ control and dynamics
    def act(self, action: Any = None) -> None:
        """The parent's ``act``, then the longitudinal command saturated to ``acceleration_range``.

        :param action: whatever the parent accepts (``None``, a meta-action name).
        """
        super().act(action)
        a = float(self.action.get("acceleration", 0.0))
        if self.acceleration_range is not None:
            a = min(max(a, self.acceleration_range[0]), self.acceleration_range[1])
        self.action["acceleration"] = a
        if not self.crashed:
            self._command = a

    def _track_command(self) -> None:
        """Start, redirect or withdraw a manoeuvre when ``act`` changed ``target_lane_index``."""
        target = _lane_tuple(self.target_lane_index)
        if self._state in ("idle", "completed", "aborted"):
            if target != self.kept_lane_index:
                self.origin_lane_index = self.kept_lane_index
                self.requested_lane_index = target
                self._state = "active"
                self.lane_change_start_time = self.time
                self.lane_change_end_time = None
        elif self._state == "active":
            if target == self.origin_lane_index:
                self._state = "aborting"
                self.aborts += 1
            elif target != self.requested_lane_index:
                self.requested_lane_index = target  # e.g. a second LANE_LEFT during the change
        elif self._state == "aborting" and target != self.origin_lane_index:
            self.requested_lane_index = target  # a new attempt
            self._state = "active"
            self.lane_change_start_time = self.time
            self.lane_change_end_time = None

    def _lane_frame(self) -> tuple[Any, float, float]:
        lane = self.road.network.get_lane(self.target_lane_index)
        s, r = lane.local_coordinates(self.position)
        return lane, float(s), float(r)

    def _track_settle(self) -> None:
        if self._state not in ("active", "aborting"):
            return
        lane, s, r = self._lane_frame()
        heading_error = _wrap(float(self.heading) - float(lane.heading_at(s)))
        if abs(r) <= self.settle_lateral_error and abs(heading_error) <= self.settle_heading_error:
            self._state = "completed" if self._state == "active" else "aborted"
            self.kept_lane_index = _lane_tuple(self.target_lane_index)
            self.lane_change_end_time = self.time

    def step(self, dt: float) -> None:
        """The parent's integration step, with manoeuvre tracking and the telemetry record.

        :param dt: integration step [s].
        """
        self._track_command()
        self.clip_actions()  # idempotent; the parent calls it again
        heading0, speed0 = float(self.heading), float(self.speed)
        delta = float(self.action["steering"])
        acceleration = float(self.action["acceleration"])
        super().step(dt)
        self.time += dt
        self._track_settle()
        lane, s, _ = self._lane_frame()
        reference = lane.position(s, 0.0)
        look = lane.position(s + float(self.speed) * ControlledVehicle.TAU_PURSUIT, 0.0)
        self.target_point = (float(look[0]), float(look[1]))
        if self.telemetry is not None:
            beta = math.atan(0.5 * math.tan(delta))
            self.telemetry.record(
                t=self.time,
                x=float(self.position[0]),
                y=float(self.position[1]),
                heading=float(self.heading),
                speed=float(self.speed),
                frame_heading=heading0,
                vx=speed0 * math.cos(heading0 + beta),
                vy=speed0 * math.sin(heading0 + beta),
                steering=delta,
                acceleration=acceleration,
                yaw_rate=speed0 * math.sin(beta) / (0.5 * float(self.LENGTH)),
                dt=dt,
                ref_x=float(reference[0]),
                ref_y=float(reference[1]),
                target_x=self.target_point[0],
                target_y=self.target_point[1],
                state=self._state,
            )


class MobilEgo(_TrackedEgo, IDMVehicle):
    """highway-env's ``IDMVehicle`` with MOBIL lane changes, routed to a target lane.

    highway-env's IDM (``COMFORT_ACC_MAX`` 3 m/s^2, ``COMFORT_ACC_MIN`` -5 m/s^2, ``TIME_WANTED``
    1.5 s, ``DISTANCE_WANTED`` 10 m) and MOBIL (politeness 0, ``LANE_CHANGE_MAX_BRAKING_IMPOSED``
    2 m/s^2, evaluated every ``LANE_CHANGE_DELAY`` = 1 s) unchanged. With a route whose first lane
    index names the target lane, MOBIL only considers changes towards it and accepts one when
    neither the new follower nor the ego would have to brake harder than 2 m/s^2 (highway-env's
    ``IDMVehicle.mobil``). The change is steered by highway-env's lane-centre controller
    (``ControlledVehicle.steering_control``).

    :param road: the road.
    :param position: centre position [m].
    :param heading: heading [rad].
    :param speed: speed [m/s].
    :param target_lane_index: the lane the ego starts in (and keeps until MOBIL changes it).
    :param route_lane: lane id MOBIL is routed to (the target lane).
    :param target_speed: IDM desired speed [m/s].
    :param acceleration_range: actuator bounds [m/s^2] or ``None``.
    :param telemetry: record an :class:`EgoTelemetry` every frame.
    """

    def __init__(
        self,
        road: Any,
        position: Any,
        heading: float = 0.0,
        speed: float = 0.0,
        *,
        target_lane_index: LaneIndex,
        route_lane: int,
        target_speed: float,
        acceleration_range: Sequence[float] | None = None,
        telemetry: bool = False,
    ) -> None:
        route = [(target_lane_index[0], target_lane_index[1], int(route_lane))]
        IDMVehicle.__init__(
            self,
            road,
            position,
            heading=heading,
            speed=speed,
            target_lane_index=target_lane_index,
            target_speed=target_speed,
            route=route,
            enable_lane_change=True,
        )
        self._init_tracking(acceleration_range, telemetry)


class MetaActionEgo(_TrackedEgo, MDPVehicle):
    """highway-env's ``MDPVehicle``: meta-actions set a target lane and a target speed on a grid,
    highway-env's proportional controllers track them.

    :param road: the road.
    :param position: centre position [m].
    :param heading: heading [rad].
    :param speed: speed [m/s].
    :param target_lane_index: the lane the ego starts in.
    :param target_speeds: the speed grid of ``FASTER`` / ``SLOWER`` [m/s].
    :param acceleration_range: actuator bounds [m/s^2] or ``None``.
    :param telemetry: record an :class:`EgoTelemetry` every frame.
    """

    def __init__(
        self,
        road: Any,
        position: Any,
        heading: float = 0.0,
        speed: float = 0.0,
        *,
        target_lane_index: LaneIndex,
        target_speeds: Sequence[float],
        acceleration_range: Sequence[float] | None = None,
        telemetry: bool = False,
    ) -> None:
        MDPVehicle.__init__(
            self,
            road,
            position,
            heading=heading,
            speed=speed,
            target_lane_index=target_lane_index,
            target_speeds=np.asarray(target_speeds, dtype=np.float64),
        )
        self._init_tracking(acceleration_range, telemetry)


# ============================================================================ the envs


class _NoAction(LaneChangeActionType):
    """``Discrete(1)``: the ego drives itself (the only action, 0, changes nothing)."""

    def space(self) -> spaces.Discrete:
        return spaces.Discrete(1)

    def parse(self, action: Any) -> ParsedAction:
        array = np.asarray(action)
        if array.shape not in ((), (1,)) or array.dtype.kind not in "iu" or int(array.reshape(-1)[0]) != 0:
            raise ValueError(f"this env's only action is 0 (the ego drives itself), got {action!r}")
        return ParsedAction(None, None)


class _MetaAction(LaneChangeActionType):
    """``Discrete(5)``: highway-env's meta-actions ``DiscreteMetaAction.ACTIONS_ALL``
    (0 ``LANE_LEFT``, 1 ``IDLE``, 2 ``LANE_RIGHT``, 3 ``FASTER``, 4 ``SLOWER``)."""

    ACTIONS: ClassVar[dict[int, str]] = dict(DiscreteMetaAction.ACTIONS_ALL)

    def space(self) -> spaces.Discrete:
        return spaces.Discrete(len(self.ACTIONS))

    def meta_action(self, action: Any) -> str:
        """The meta-action name of an action index.

        :raises ValueError: for anything but an integer in ``[0, 5)``.
        """
        array = np.asarray(action)
        if array.shape not in ((), (1,)) or array.dtype.kind not in "iu":
            raise ValueError(f"action must be an integer meta-action index, got {action!r}")
        index = int(array.reshape(-1)[0])
        if index not in self.ACTIONS:
            raise ValueError(f"action must be one of {self.ACTIONS}, got {index}")
        return self.ACTIONS[index]

    def parse(self, action: Any) -> ParsedAction:
        self.meta_action(action)
        return ParsedAction(None, None)


class ObservedManoeuvre(LaneChangeExecutor):
    """The executor of an ego that changes lane on its own (:class:`MobilEgo`, :class:`MetaActionEgo`).

    Decisions and the guard do not apply (the ego, or its meta-actions, decide and drive); the
    phase follows the ego's manoeuvre state at the end of every control step: ``following`` (idle,
    or settled after an abort), ``executing`` (``active``), ``aborting``, ``completed`` (settled in
    the target lane). A change that settles in another lane (two lanes over, with three lanes)
    returns to ``following`` there and is not a completed lane change. The corridor, the lane
    claims and the fault attribution are those of every other agent.
    """

    def apply_decision(self, decision: int) -> None:
        """Unused: the ego (or the meta-actions) decide."""
        self.decision = int(decision)

    def command(self, acceleration: float) -> float:
        """Unused by these egos (their action carries no acceleration): ``acceleration`` unchanged."""
        self.guard_active = False
        return acceleration

    def update(self, control_step: int) -> None:
        """Follow the ego's manoeuvre state (see the class docstring)."""
        ego: Any = self.ego
        self.completed_now = False
        self.lane_change_aborts = int(ego.aborts)
        while len(self.abort_reasons) < self.lane_change_aborts:
            self.abort_reasons.append("controller")
        if ego.crashed:
            return
        if ego.lane_change_start_time is not None and not self.lane_change_started:
            self.lane_change_started = True
            # The ego starts at a frame; at policy_frequency == simulation_frequency (the default)
            # that is a control-step boundary and start_step / policy_frequency is its time exactly.
            self.lane_change_start_step = round(
                float(ego.lane_change_start_time) * self.settings.policy_frequency
            )
        state = ego.lane_change_state
        if state == "active":
            self.phase = Phase.EXECUTING
        elif state == "aborting":
            self.phase = Phase.ABORTING
        elif state == "completed" and self.phase != Phase.COMPLETED:
            if _lane_tuple(ego.kept_lane_index) == _lane_tuple(self.target):
                self.phase = Phase.COMPLETED
                self.lane_change_completed = True
                self.completed_now = True
                self.lane_change_end_step = control_step
                self.leader_lane = self.target
            else:
                self.phase = Phase.FOLLOWING
                self.leader_lane = _lane_tuple(ego.kept_lane_index)
        elif state in ("idle", "aborted"):
            self.phase = Phase.FOLLOWING


class _ExternalEgoEnv(LaneChangeBaseEnv):
    """A lane-change env whose ego is a highway-env controlled vehicle (see the module docstring).

    The phases follow the ego's manoeuvre state at the end of every control step: ``following``
    (idle, or settled after an abort), ``executing`` (``active``), ``aborting``, ``completed``
    (settled in the target lane). A change that settles in another lane (two lanes over, with
    three lanes) returns to ``following`` there and is not a completed lane change.
    """

    ENDS_ON_LANE_CHANGE: ClassVar[bool] = True
    EXECUTOR_CLASS: ClassVar[type[LaneChangeExecutor]] = ObservedManoeuvre

    def _ego_kwargs(self, spec: VehicleSpec) -> dict[str, Any]:
        raise NotImplementedError

    def _ego_class(self) -> type[_TrackedEgo]:
        raise NotImplementedError

    def _make_ego(self, spec: VehicleSpec) -> Any:
        lane_index = self.lane_index(spec.lane)
        lane = self.road.network.get_lane(lane_index)
        s = lane.local_coordinates(np.array([spec.x, 0.0]))[0]
        return self._ego_class()(
            self.road,
            lane.position(s, 0.0),
            heading=float(lane.heading_at(s)),
            speed=spec.speed,
            target_lane_index=lane_index,
            acceleration_range=self.config["acceleration_range"],
            telemetry=bool(self.config["record_trajectory"]),
            **self._ego_kwargs(spec),
        )


class IDMMobilLaneChangeEnv(_ExternalEgoEnv):
    """``idm-mobil-lane-change-v0``: highway-env's IDM + MOBIL ego (:class:`MobilEgo`), routed to
    the target lane, desired speed ``speed_limit`` (40 m/s if None). Action ``Discrete(1)``.

    Reward (not a metric): ``collision_reward`` on a crash plus ``lane_change_reward`` on completion.
    """

    ACTION_TYPE = _NoAction

    def _ego_class(self) -> type[_TrackedEgo]:
        return MobilEgo

    def _ego_kwargs(self, spec: VehicleSpec) -> dict[str, Any]:
        return {
            "route_lane": int(self.config["target_lane"]),
            "target_speed": float(self.config["speed_limit"] or 40.0),
        }

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        return terms["collision"] + terms["lane_change"]


#: Extra config keys of :class:`FlatLaneChangeEnv` with their defaults.
FLAT_KEYS: dict[str, Any] = {
    "target_lane_reward": 10.0,  # added when the lane change into the target lane completes
    "time_penalty": 0.2,  # [1/s] subtracted per second of simulated time
    "target_speeds": [15.0 + 2.5 * i for i in range(11)],  # [m/s] MDPVehicle speed grid (15-40)
}


class FlatLaneChangeEnv(_ExternalEgoEnv):
    """``flat-lane-change-v0``: one learner drives end to end with highway-env's meta-actions.

    Action ``Discrete(5)`` (:class:`_MetaAction`: 0 ``LANE_LEFT``, 1 ``IDLE``, 2 ``LANE_RIGHT``,
    3 ``FASTER``, 4 ``SLOWER``), applied to the :class:`MetaActionEgo` and held for
    ``decision_period`` control steps (1 s by default, the decision layer's period; highway-env's
    ``highway-v0`` also takes a meta-action per second). The macro step ends early on termination or
    truncation. Observation: ``lane-change-v0``'s. Reward per env step: the sum over its control
    steps of ``collision_reward`` (on the crash), ``target_lane_reward`` (on completion of the lane
    change into the target lane) and ``-time_penalty / policy_frequency``. ``info["rewards"]`` holds
    the terms of the last control step, ``info["macro_steps"]`` the control steps taken.

    Extra config keys: :data:`FLAT_KEYS`.
    """

    ACTION_TYPE = _MetaAction
    action_type: _MetaAction

    @classmethod
    def default_config(cls) -> dict:
        """``lane-change-v0``'s keys plus :data:`FLAT_KEYS`."""
        config = default_config()
        config.update({k: list(v) if isinstance(v, list) else v for k, v in FLAT_KEYS.items()})
        return config

    def configure(self, config: dict | None) -> None:
        """As the base env, and checks the extra keys.

        :raises ValueError: for a bad ``target_lane_reward``, ``time_penalty`` or ``target_speeds``.
        """
        super().configure(config)
        for key in ("target_lane_reward", "time_penalty"):
            value = self.config[key]
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"config {key!r} must be a finite number, got {value!r}")
        speeds = self.config["target_speeds"]
        if (
            not isinstance(speeds, list | tuple)
            or len(speeds) < 2
            or not all(isinstance(v, int | float) and math.isfinite(v) for v in speeds)
            or any(b <= a for a, b in itertools.pairwise(speeds))
        ):
            raise ValueError(f"config 'target_speeds' must be >= 2 increasing speeds [m/s], got {speeds!r}")

    def _ego_class(self) -> type[_TrackedEgo]:
        return MetaActionEgo

    def _ego_kwargs(self, spec: VehicleSpec) -> dict[str, Any]:
        return {"target_speeds": [float(v) for v in self.config["target_speeds"]]}

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        reward = terms["collision"] - float(self.config["time_penalty"]) / float(
            self.config["policy_frequency"]
        )
        if self._executor().completed_now:
            reward += float(self.config["target_lane_reward"])
        return reward

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One meta-action held for up to ``decision_period`` control steps.

        :param action: a meta-action index in ``[0, 5)``.
        :raises ValueError: for an invalid action.
        """
        if self.road is None or self.vehicle is None:
            raise RuntimeError("call reset() before step()")
        meta = self.action_type.meta_action(action)
        total = 0.0
        terminated = truncated = False
        taken = 0
        for i in range(int(self.config["decision_period"])):
            if i == 0:
                ego: Any = self.vehicle
                ego.act(meta)  # as highway-env: the meta-action on the first frame only
            self._control_step(ParsedAction(None, None))
            total += self._reward(action)
            taken += 1
            terminated = self._is_terminated()
            truncated = self._is_truncated() and not terminated
            if terminated or truncated:
                break
        obs = self.observation_type.observe()
        info = self._info(obs, action)
        info["macro_steps"] = taken
        info["meta_action"] = meta
        if self.render_mode == "human":
            self.render()
        return obs, total, terminated, truncated, info


def register_baseline_envs() -> None:
    """Register :data:`BASELINE_ENV_IDS` once; calling it again is a no-op."""
    for env_id, entry_point in BASELINE_ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point)


register_baseline_envs()


# ============================================================================ gap acceptance


def critical_lead_gap(
    v_ego: float, v_lead: float, time_gap: float, min_gap: float, safe_deceleration: float
) -> float:
    """Critical lead gap [m]: ``s0 + T_lead v_ego + max(0, v_ego - v_lead)^2 / (2 b)``.

    :param v_ego: ego speed [m/s].
    :param v_lead: speed of the target lane's leader [m/s].
    :param time_gap: T_lead [s].
    :param min_gap: s0 [m].
    :param safe_deceleration: b [m/s^2], > 0.
    """
    closing = max(0.0, v_ego - v_lead)
    return min_gap + time_gap * v_ego + closing * closing / (2.0 * safe_deceleration)


def critical_lag_gap(
    v_ego: float, v_lag: float, time_gap: float, min_gap: float, safe_deceleration: float
) -> float:
    """Critical lag gap [m]: ``s0 + T_lag v_lag + max(0, v_lag - v_ego)^2 / (2 b)``.

    :param v_ego: ego speed [m/s].
    :param v_lag: speed of the target lane's follower [m/s].
    :param time_gap: T_lag [s].
    :param min_gap: s0 [m].
    :param safe_deceleration: b [m/s^2], > 0.
    """
    closing = max(0.0, v_lag - v_ego)
    return min_gap + time_gap * v_lag + closing * closing / (2.0 * safe_deceleration)


class GapAcceptancePolicy:
    """A critical-gap rule for *when*, rule-based longitudinal control, our executor for *how*.

    A ``lane-change-v0`` policy (callable ``observation -> {"decision", "acceleration"}``). Every
    control step it decodes the observation and accepts the target gap when both bumper-to-bumper
    gaps exceed their critical values (:func:`critical_lead_gap`, :func:`critical_lag_gap`):

    - lead gap ``dx_target - L >= s0 + T_lead v_ego + max(0, v_ego - v_lead)^2 / (2 b)``,
    - lag gap ``dx_follow - L >= s0 + T_lag v_lag + max(0, v_lag - v_ego)^2 / (2 b)``.

    The structure (separate lead and lag critical gaps, each growing with the speed at which the
    rear vehicle closes in) is that of the gap-acceptance models of Ahmed (1999, MIT PhD thesis) and
    Toledo, Koutsopoulos & Ben-Akiva (2003, Transp. Res. Rec. 1857); the braking term is Gipps'
    (1986, Transp. Res. B 20(5)) safe-deceleration argument; the parameters are chosen, not
    estimated: ``T_lead`` = 1.0 s, ``T_lag`` = 1.5 s, ``s0`` = 2 m (IDM's s0), ``b`` = 4 m/s^2
    (MOBIL's b_safe). An absent (or unperceived) vehicle leaves an infinite gap.

    Decision 1 while the gap is accepted, with :class:`GapSeekingPolicy` driving; decision 0
    otherwise, with :class:`IDMFollowingPolicy`. Once the execution has started (``env.phase`` is
    ``executing``) the rule commits (decision 1) and only the env's own abort rule can withdraw it.
    The env's start rule (``gap_is_safe``) still gates the start, as for every ``lane-change-v0``
    agent.

    The lag rule needs the follower's speed, which the paper's state (eq. (1)) lacks: the env must
    observe it (``config={"observation": {"observe_follower_speed": True}}``).

    :param env: the ``lane-change-v0`` env (possibly wrapped) whose observations it reads.
    :param lead_time_gap: T_lead [s].
    :param lag_time_gap: T_lag [s].
    :param min_gap: s0 [m].
    :param safe_deceleration: b [m/s^2], > 0.
    :param commit: hold decision 1 once the execution started.
    :raises ValueError: if the env does not observe the follower's speed, or for bad parameters.
    """

    def __init__(
        self,
        env: Any,
        lead_time_gap: float = 1.0,
        lag_time_gap: float = 1.5,
        min_gap: float = 2.0,
        safe_deceleration: float = 4.0,
        commit: bool = True,
    ) -> None:
        base = env.unwrapped
        if not isinstance(base, LaneChangeBaseEnv):
            raise ValueError(f"GapAcceptancePolicy needs a lane-change env, got {type(base).__name__}")
        if not base.config["observation"]["observe_follower_speed"]:
            raise ValueError(
                "GapAcceptancePolicy needs the target follower's speed: make the env with "
                "config={'observation': {'observe_follower_speed': True}}"
            )
        for name, value in (
            ("lead_time_gap", lead_time_gap),
            ("lag_time_gap", lag_time_gap),
            ("min_gap", min_gap),
        ):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(safe_deceleration) and safe_deceleration > 0.0):
            raise ValueError(f"safe_deceleration must be > 0, got {safe_deceleration!r}")
        self.base: LaneChangeBaseEnv = base
        self.lead_time_gap = float(lead_time_gap)
        self.lag_time_gap = float(lag_time_gap)
        self.min_gap = float(min_gap)
        self.safe_deceleration = float(safe_deceleration)
        self.commit = bool(commit)
        self.following = IDMFollowingPolicy(base)
        self.seeking = GapSeekingPolicy(base)

    def reset(self) -> None:
        """Nothing to forget between episodes (the rule is memoryless)."""

    def accepts(self, features: Mapping[str, float]) -> bool:
        """Whether the target gap of a decoded observation is acceptable.

        :param features: :meth:`LaneChangeObservation.decode` output (SI units), with ``dv_follow``.
        """
        length = float(self.base.vehicle.LENGTH)
        perception = float(self.base.config["observation"]["perception_distance"])
        v = features["v_ego"]
        if features["dx_target"] < perception:
            lead = critical_lead_gap(
                v, v + features["dv_target"], self.lead_time_gap, self.min_gap, self.safe_deceleration
            )
            if features["dx_target"] - length < lead:
                return False
        if features["dx_follow"] < perception:
            lag = critical_lag_gap(
                v, v - features["dv_follow"], self.lag_time_gap, self.min_gap, self.safe_deceleration
            )
            if features["dx_follow"] - length < lag:
                return False
        return True

    def __call__(self, observation: Any) -> dict[str, Any]:
        """The ``lane-change-v0`` action for one observation."""
        features = self.base.observation_type.decode(observation)
        committed = self.commit and self.base.phase in ("executing", "completed")
        decision = 1 if committed or self.accepts(features) else 0
        policy = self.seeking if decision == 1 else self.following
        return {"decision": decision, "acceleration": np.array([policy(observation)], dtype=np.float32)}
