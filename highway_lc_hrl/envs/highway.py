"""``highway-lane-change-v0``: highway-env's own highway, driven by our ego with discretionary lane
changes to both sides.

The road and the traffic are highway-env's ``highway-fast-v0`` (``HighwayEnv``): a straight road of
``lanes_count`` lanes of 4 m (``road_length`` long), the ego created by ``Vehicle.create_random``
(speed ``ego_speed``, ``initial_lane_id``, ``ego_spacing``), then ``vehicles_count`` vehicles of
``other_vehicles_type`` (highway-env's ``IDMVehicle``: IDM with MOBIL lane changes) by
``create_random`` with spacing ``1 / vehicles_density`` and ``randomize_behavior()``: the same
calls in the same order, so a seed gives the same initial traffic as ``highway-fast-v0``. The
defaults are ``highway-fast-v0``'s (3 lanes, 20 vehicles, 30 s, spacing 1.5) except the
frequencies, which are ours (10 Hz control and simulation, which Pure Pursuit needs; highway-fast
simulates at 5 Hz and decides at 1 Hz).

The ego is ours: :class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo` (quintic + Pure Pursuit) under
the safety layer, one :class:`~highway_lc_hrl.safety.executor.LaneChangeExecutor` per manoeuvre:
the executor of the side last named, rebuilt from the ego's lane when a decision names the other
side (while no manoeuvre runs) and after each completed lane change.

Action ``Dict(decision=Discrete(7), acceleration=Box(1))``: 0 keeps the lane, 1-3 name the gap
behind / beside / ahead in the lane to the left, 4-6 in the lane to the right
(:data:`SIDE_DECISIONS`); a side with no lane keeps the lane. Observation: eq. (1)'s features
relative to the current executor's gap, then the candidate gaps of both sides (``left_*``,
``right_*``, zeros for a side with no lane).

Reward (:mod:`highway_lc_hrl.envs.rewards`): highway-env's own terms, speed towards the top of
``reward_speed_range`` (``high_speed_reward``), keeping right (``right_lane_reward``), collision
(``collision_reward``), normalised as highway-env does (``normalize_reward``), plus
``lane_change_reward`` per completed lane change and our comfort term. ``info["highway_env_reward"]``
is highway-env's reward for the same step, so that agents of both envs are scored alike;
``info["lane_changes"]`` counts the completed lane changes to each side. The episode ends on a crash
(terminated) or after ``duration`` (truncated); no task completes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, ClassVar

from highway_env import utils
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.envs import rewards
from highway_lc_hrl.envs.action import LaneChangeAction, ParsedAction
from highway_lc_hrl.envs.base import LaneChangeBaseEnv
from highway_lc_hrl.envs.config import default_config
from highway_lc_hrl.envs.config_types import HighwayLaneChangeConfig
from highway_lc_hrl.envs.events import StressEvents
from highway_lc_hrl.envs.observation import candidate_gap_features, measure
from highway_lc_hrl.road import FastRoad, straight_road_network
from highway_lc_hrl.safety.gaps import CANDIDATES, candidate_gaps
from highway_lc_hrl.safety.settings import ExecutorSettings, Phase

#: The sides, in decision order.
SIDES: tuple[str, ...] = ("left", "right")
#: Decision -> (side, candidate gap); 0 keeps the lane.
SIDE_DECISIONS: dict[int, tuple[str, str]] = {
    1 + len(CANDIDATES) * k + i: (side, candidate)
    for k, side in enumerate(SIDES)
    for i, candidate in enumerate(CANDIDATES)
}
#: The number of decisions.
HIGHWAY_DECISIONS = 1 + len(SIDE_DECISIONS)

#: highway-env's highway keys (``HighwayEnv`` / ``highway-fast-v0``), with their defaults.
HIGHWAY_KEYS: dict[str, Any] = {
    "vehicles_density": 1.0,  # traffic spacing 1 / density in create_random
    "ego_spacing": 1.5,  # the ego's create_random spacing
    "initial_lane_id": None,  # the ego's lane (None: drawn)
    "ego_speed": 25.0,  # [m/s] the ego's initial speed (highway-env's create_random(speed=25))
    "road_length": 10_000.0,  # [m] highway-env's straight_road_network length
    "right_lane_reward": 0.1,
    "high_speed_reward": 0.4,
    "reward_speed_range": [20.0, 30.0],  # [m/s]
    "normalize_reward": True,
}
#: Keys of ``lane-change-v0`` whose default differs here (highway-fast-v0's values, or highway-env's
#: meaning of a shared key).
HIGHWAY_OVERRIDES: dict[str, Any] = {
    "lanes_count": 3,
    "lane_width": 4.0,
    "vehicles_count": 20,
    "duration": 30.0,
    "speed_limit": 30.0,
    "other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle",
    # create_random's traffic changes lanes by MOBIL (refused otherwise: validate_highway_config)
    "traffic_lane_changes": True,
    "collision_reward": -1.0,
    "lane_change_reward": 0.0,
    "terminate_on_lane_change": False,
    "initial_gap": "beside",
    # highway-env's Vehicle.DEFAULT_INITIAL_SPEEDS: what create_random draws (the scenario sampler's
    # keys, initial_speed_range among them, are not read here)
    "initial_speed_range": [float(v) for v in Vehicle.DEFAULT_INITIAL_SPEEDS],
}


def highway_config() -> dict[str, Any]:
    """A fresh copy of every key of ``highway-lane-change-v0``."""
    config = default_config()
    config.update(HIGHWAY_OVERRIDES)
    config.update({k: list(v) if isinstance(v, list) else v for k, v in HIGHWAY_KEYS.items()})
    return config


def validate_highway_config(config: Mapping[str, Any]) -> None:
    """Check the :data:`HIGHWAY_KEYS` of a config (the others are ``lane-change-v0``'s).

    :raises ValueError: naming the key and the allowed range.
    """

    def positive(key: str) -> float:
        value = config[key]
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
            or value <= 0
        ):
            raise ValueError(f"config {key!r} must be a finite number > 0, got {value!r}")
        return float(value)

    if config["traffic_lane_changes"] is not True:
        raise ValueError(
            "config 'traffic_lane_changes' must be True in highway-lane-change-v0: highway-env's "
            f"traffic (create_random) changes lanes by MOBIL, got {config['traffic_lane_changes']!r}"
        )
    positive("vehicles_density")
    positive("ego_spacing")
    positive("ego_speed")
    positive("road_length")
    for key in ("right_lane_reward", "high_speed_reward"):
        value = config[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"config {key!r} must be a finite number, got {value!r}")
    low_high = config["reward_speed_range"]
    if (
        not isinstance(low_high, list | tuple)
        or len(low_high) != 2
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in low_high)
        or not low_high[0] < low_high[1]
    ):
        raise ValueError(
            f"config 'reward_speed_range' must be [low, high] m/s with low < high, got {low_high!r}"
        )
    if not isinstance(config["normalize_reward"], bool):
        raise ValueError(f"config 'normalize_reward' must be a bool, got {config['normalize_reward']!r}")
    lane = config["initial_lane_id"]
    lanes = config["lanes_count"]
    if lane is not None and (isinstance(lane, bool) or not isinstance(lane, int) or not 0 <= lane < lanes):
        raise ValueError(f"config 'initial_lane_id' must be None or a lane in [0, {lanes}), got {lane!r}")
    if lanes < 2:
        raise ValueError(f"config 'lanes_count' must be >= 2 in highway-lane-change-v0, got {lanes!r}")
    if config["decision_space"] != "gaps":
        raise ValueError(
            "config 'decision_space' must be 'gaps' in highway-lane-change-v0 (keep, or a gap on either side)"
        )
    unused = [
        k for k in ("leader_brake", "execution_brake", "gap_closing", "aggressive_follower") if config[k]
    ]
    unused += [
        k
        for k in ("cut_in", "cut_in_front", "stalled_vehicle", "stress_mix", "initial_condition")
        if config[k]
    ]
    if unused or config["mirror_lanes"]:
        raise ValueError(
            f"config {unused or ['mirror_lanes']} set: highway-lane-change-v0 runs highway-env's traffic, "
            "the lane-change scenario's events and sampler do not apply"
        )


class HighwayLaneChangeAction(LaneChangeAction):
    """``Dict(decision=Discrete(7), acceleration=Box(1))``: see :data:`SIDE_DECISIONS`."""

    def __init__(self, env: LaneChangeBaseEnv, **kwargs: Any) -> None:
        super().__init__(env, **kwargs)
        self.decision_count = HIGHWAY_DECISIONS


class HighwayLaneChangeEnv(LaneChangeBaseEnv):
    """``highway-lane-change-v0`` (see the module docstring).

    :param config: highway-env style config dict (``lane-change-v0``'s keys, :data:`HIGHWAY_KEYS`).
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    """

    ACTION_TYPE = HighwayLaneChangeAction
    ENDS_ON_LANE_CHANGE: ClassVar[bool] = False
    config: HighwayLaneChangeConfig

    @classmethod
    def default_config(cls) -> dict:
        """``lane-change-v0``'s keys with :data:`HIGHWAY_OVERRIDES`, plus :data:`HIGHWAY_KEYS`."""
        return highway_config()

    def configure(self, config: dict | None) -> None:
        """As ``lane-change-v0``, and checks :data:`HIGHWAY_KEYS` on the merged config first.

        :raises ValueError: for a bad key (nothing is changed then).
        """
        base = self.pending_config if self.pending_config is not None else self.config
        validate_highway_config({**base, **(config or {})})
        super().configure(config)

    @property
    def observes_candidate_gaps(self) -> bool:
        """Always: the decision layer chooses among both sides' candidate gaps."""
        return True

    @property
    def candidate_sides(self) -> tuple[str, ...]:
        """Both sides (:data:`SIDES`), whether or not the ego's lane has a neighbour there."""
        return SIDES

    # ------------------------------------------------------------------ the scene
    def _reset(self) -> None:
        self.control_steps = 0
        self.time = 0.0
        self.episode_config = self.config
        self.roles = {}
        self.leader = None
        self.gap_front: Any = None
        self.gap_rear: Any = None
        self._create_highway()
        #: Completed lane changes of the episode, per side.
        self.lane_changes = dict.fromkeys(SIDES, 0)
        #: Counters of the executors of earlier manoeuvres of the episode (aborts, guard, ...).
        self._earlier = {"aborts": 0, "guard_interventions": 0, "proper_responses": 0, "emergency_brakes": 0}
        self.highway_decision = 0
        side = "left" if self._side_lane("left") is not None else "right"
        self._switch_executor(side)
        self.events = StressEvents(self, {})
        self.collision = None
        self._crashed_before = False
        self._previous_acceleration = 0.0
        self._measure()

    def _create_highway(self) -> None:
        """highway-env's ``HighwayEnv._create_road`` and ``_create_vehicles`` with our ego."""
        config = self.config
        road_class = FastRoad if config["fast_simulation"] else Road
        self.road = road_class(
            network=straight_road_network(
                lanes_count=config["lanes_count"],
                lane_width=float(config["lane_width"]),
                length=float(config["road_length"]),
                speed_limit=config["speed_limit"],
            ),
            np_random=self.np_random,
            record_history=config["show_trajectories"],
            neighbour_vehicles_connected_lanes=config["neighbour_vehicles_connected_lanes"],
        )
        self.road.vehicles = []
        self.road.objects = []
        start = Vehicle.create_random(
            self.road,
            speed=float(config["ego_speed"]),
            lane_id=config["initial_lane_id"],
            spacing=config["ego_spacing"],
        )
        ego_class = self.action_type.vehicle_class
        self.vehicle = ego_class(
            self.road,
            start.position,
            heading=start.heading,
            speed=start.speed,
            target_lane_index=start.lane_index,
            lane_change_duration=config["lane_change_duration"],
            retime_tolerance=config["lane_change_retime_tolerance"],
            telemetry=config["record_trajectory"],
        )
        self.road.vehicles.append(self.vehicle)
        traffic_class = utils.class_from_path(config["other_vehicles_type"])
        for _ in range(config["vehicles_count"]):
            vehicle = traffic_class.create_random(self.road, spacing=1 / config["vehicles_density"])
            vehicle.randomize_behavior()
            self.road.vehicles.append(vehicle)

    # ------------------------------------------------------------------ sides and executors
    def _ego_lane(self) -> LaneIndex:
        """The ego's lane index (highway-env's closest lane)."""
        index = self.vehicle.lane_index
        assert index is not None
        return (str(index[0]), str(index[1]), int(index[2]))

    def _side_lane(self, side: str) -> LaneIndex | None:
        """The lane to the ``side`` of the ego's lane, or ``None`` at the road's edge."""
        origin = self._ego_lane()
        lane = origin[2] + (-1 if side == "left" else 1)
        if not 0 <= lane < self.config["lanes_count"]:
            return None
        return (origin[0], origin[1], lane)

    @property
    def side(self) -> str:
        """The side of the current executor's target lane."""
        executor = self._executor()
        return "left" if executor.target[2] < executor.origin[2] else "right"

    def _switch_executor(self, side: str) -> None:
        """A new executor from the ego's lane towards ``side`` (the earlier one's counters kept)."""
        old = self.executor
        if old is not None:
            self._earlier["aborts"] += old.lane_change_aborts
            self._earlier["guard_interventions"] += old.guard_interventions
            self._earlier["proper_responses"] += old.proper_responses
            self._earlier["emergency_brakes"] += old.emergency_brakes
        target = self._side_lane(side)
        assert target is not None
        self.ego_lane_index = self._ego_lane()
        self.target_lane_index = target
        self.executor = self.EXECUTOR_CLASS(
            self.road, self.vehicle, self.ego_lane_index, target, ExecutorSettings.from_config(self.config)
        )
        self.executor.refresh(self.time)

    def executor_decision(self, decision: int) -> int:
        """Translate a highway decision into the current executor's (0 keep, 1-3 a candidate of its
        target lane). After a completed lane change a fresh executor starts from the ego's new lane
        (towards the same side, or the other one at the road's edge); a decision naming the other
        side switches the executor's side while no manoeuvre runs (``following``, ``adjusting``).

        :param decision: an integer in ``[0, 7)``.
        """
        if self._executor().phase == Phase.COMPLETED:
            self._switch_executor(self.side if self._side_lane(self.side) is not None else _other(self.side))
        if decision == 0:
            return 0
        side, candidate = SIDE_DECISIONS[decision]
        if self._side_lane(side) is None:
            return 0  # no lane on that side: the lane is kept
        if side != self.side:
            if self._executor().phase not in (Phase.FOLLOWING, Phase.ADJUSTING):
                return 0  # a manoeuvre to the other side runs: it goes on
            self._switch_executor(side)
        return 1 + CANDIDATES.index(candidate)

    def _control_step(self, parsed: ParsedAction) -> None:
        if parsed.decision is not None:
            self.highway_decision = int(parsed.decision)
            parsed = ParsedAction(self.executor_decision(parsed.decision), parsed.acceleration)
        super()._control_step(parsed)
        executor = self._executor()
        if executor.completed_now:
            self.lane_changes[self.side] += 1

    # ------------------------------------------------------------------ measurements
    def _measure(self) -> None:
        """eq. (1) from the current executor, then the candidate gaps of both sides."""
        executor = self._executor()
        perception = self.config["observation"]["perception_distance"]
        m, self.gap_front, self.gap_rear = measure(
            executor, self.vehicle, self.leader_lane_index, perception, False
        )
        s, v = executor.ego_state.s, float(self.vehicle.speed)
        origin = executor.corridor.lane_number(self._ego_lane())
        values: tuple[float, ...] = ()
        for side in SIDES:
            lane = self._side_lane(side)
            number = None if lane is None or origin is None else executor.corridor.lane_number(lane)
            gaps: dict[str, Any] = (
                dict.fromkeys(CANDIDATES)
                if number is None
                else candidate_gaps(executor.tracked, number, s, executor.settings.perception_distance)
            )
            values += candidate_gap_features(gaps, s, v, perception)
        self.measurements = replace(m, candidates=values)

    # ------------------------------------------------------------------ rewards, end, info
    def _rewards(self, action: Any) -> dict[str, float]:
        terms = super()._rewards(action)
        config = self.config
        forward = float(self.vehicle.speed) * math.cos(float(self.vehicle.heading))
        low, high = (float(v) for v in config["reward_speed_range"])
        high_speed = rewards.high_speed_reward(forward, (low, high))
        right_lane = rewards.right_lane_reward(int(self._ego_lane()[2]), int(config["lanes_count"]))
        on_road = float(self.vehicle.on_road)
        crashed = float(self.vehicle.crashed)
        terms.update(
            high_speed_reward=high_speed,
            right_lane_reward=right_lane,
            on_road_reward=on_road,
            highway_env_reward=rewards.highway_env_reward(crashed, right_lane, high_speed, on_road, config),
        )
        return terms

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        completed = float(self._executor().completed_now)
        return terms["highway_env_reward"] + self.config["lane_change_reward"] * completed + terms["comfort"]

    def _is_terminated(self) -> bool:
        return bool(self.vehicle.crashed)

    @property
    def reached_end(self) -> bool:
        """Whether the ego's centre passed the end of the road."""
        return float(self.vehicle.position[0]) >= float(self.config["road_length"])

    def _info(self, obs: Any, action: Any | None = None) -> dict:
        info = super()._info(obs, action)
        executor = self._executor()
        info["decision"] = self.highway_decision
        info["lane_changes"] = dict(self.lane_changes)
        info["lane_change_aborts_total"] = self._earlier["aborts"] + executor.lane_change_aborts
        info["guard_interventions_total"] = (
            self._earlier["guard_interventions"] + executor.guard_interventions
        )
        info["highway_env_reward"] = info["rewards"]["highway_env_reward"]
        info["side"] = self.side
        return info


def _other(side: str) -> str:
    return "right" if side == "left" else "left"


__all__ = ["HIGHWAY_KEYS", "SIDE_DECISIONS", "HighwayLaneChangeEnv", "highway_config"]
