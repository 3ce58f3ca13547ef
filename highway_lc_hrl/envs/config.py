"""Configuration of the lane-change environments: the table of keys, defaults and ranges, and merging.

Validation (:func:`~highway_lc_hrl.envs.validation.validate_config`) lives next door, in
:mod:`highway_lc_hrl.envs.validation`.

The config is highway-env's flat dict (``env.unwrapped.config``), with the keys of
``highway_env.envs.common.abstract.AbstractEnv`` plus the scenario, reward and execution keys below.
Unlike highway-env, an unknown key or an out-of-range value raises ``ValueError`` naming it; nested
dicts (``observation``) are merged key by key, so ``{"observation": {"normalize": False}}`` keeps the
other observation keys.

Units are SI: metres, seconds, metres per second, metres per second squared.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

KMH = 1.0 / 3.6  # [m/s per km/h]

#: Keys highway-env's ``AbstractEnv`` defines; kept with highway-env's meaning.
HIGHWAY_ENV_KEYS: dict[str, Any] = {
    "observation": {
        "type": "LaneChangeObservation",
        "normalize": True,
        "perception_distance": 300.0,
        "observe_follower_speed": False,
        "noise_std": 0.0,
    },
    "action": {"type": "LaneChangeAction"},
    "simulation_frequency": 10,
    "policy_frequency": 10,
    "other_vehicles_type": "highway_lc_hrl.vehicle.traffic.LaneKeepingIDMVehicle",
    "screen_width": 900,
    "screen_height": 180,
    "centering_position": [0.35, 0.5],
    "scaling": 5.5,
    "show_trajectories": False,
    "render_agent": True,
    "offscreen_rendering": None,
    "manual_control": False,
    "real_time_rendering": False,
    "neighbour_vehicles_connected_lanes": False,
}

#: The paper's scenario (section IV.A) and the parameters of its equations (4)-(13).
LANE_CHANGE_KEYS: dict[str, Any] = {
    # --- road (section IV.A)
    "segment_length": 1000.0,  # [m] the ego's task ends when it reaches x = segment_length
    "lanes_count": 2,  # ego lane and target lane; more lanes get other traffic
    "lane_width": 3.75,  # [m]
    "ego_lane": 1,  # index of the ego's lane; lane 0 is the leftmost
    "target_lane": 0,  # index of the target lane; must be adjacent to ego_lane
    "speed_limit": 40.0,  # [m/s] lane speed limit read by IDM; >= the fastest initial speed
    # --- traffic and initial state (section IV.A)
    "vehicles_count": 8,  # surrounding vehicles: leader, target leader, target follower and others
    "initial_speed_range": [75.0 * KMH, 136.0 * KMH],  # [m/s] every vehicle's initial speed
    "entry_delay_range": [0.1, 7.0],  # [s] t_e: the ego enters t_e after its leader
    "gap_length_range": [40.0, 120.0],  # [m] target follower to target leader, centre to centre
    "gap_offset_range": [-30.0, 30.0],  # [m] centre of the target gap relative to the ego
    "traffic_headway_range": [1.5, 4.0],  # [s] time headway between other traffic vehicles
    "traffic_lane_changes": False,  # the traffic changes lanes by its own rule (highway-env's MOBIL);
    # needs an other_vehicles_type that can, e.g. highway_env.vehicle.behavior.IDMVehicle
    "traffic_time_headway_range": None,  # [s] per-vehicle IDM desired time headway T ~ U (None: the class's)
    "feasibility_deceleration": 4.0,  # [m/s^2] initial gaps admit braking to the leader's speed
    "initial_condition": None,  # optional dict fixing parts of the initial state (see presets)
    # --- stress events (None: off); see highway_lc_hrl.envs.scenarios for the presets
    "leader_brake": None,  # {"deceleration" [m/s^2], "time_range" [s], "duration" [s]}
    "gap_closing": None,  # {"acceleration" [m/s^2]}: the target follower closes in during execution
    "cut_in": None,  # {"time_range" [s], "offset_range" [m]}: a far-lane vehicle cuts into the gap
    "cut_in_front": None,  # {"time_range" [s], "distance_range" [m]}: a target-lane car cuts in ahead
    "aggressive_follower": None,  # {"acceleration" [m/s^2], "time_headway" [s]}: the follower denies the gap
    "execution_brake": None,  # {"deceleration" [m/s^2], "duration" [s], "delay_range" [s]}: leader brakes
    "stalled_vehicle": None,  # {"distance_range" [m]}: the leader is a stopped car
    "stress_mix": None,  # {"count_range": [min, max]}: per episode, that many configured events are on
    "mirror_lanes": False,  # per episode, probability 1/2: the ego starts on the target lane's other side
    # --- episode
    "duration": 40.0,  # [s] time limit, counted in control steps (truncation)
    "terminate_on_lane_change": True,  # end the episode when the lane change completes
    # --- control
    "acceleration_range": [-5.0, 5.0],  # [m/s^2] bounds of the longitudinal action a_E, eq. (3)
    "decision_period": 10,  # [control steps] between two decisions of the decision layer
    "decision_space": "gaps",  # "gaps": keep lane or a candidate gap (behind/beside/ahead); "paper": a_I 0/1
    "withdraw_on_decision": False,  # a decision 0 withdraws a started lane change (the paper's reading)
    "gap_selection": "every_decision",  # gaps: a named gap is resolved again at every decision time
    # ("every_decision", what the shipped bundles were trained with) or only when it changes ("held")
    "initial_gap": "random",  # gaps, adjusting start: "random" candidate, or "behind"/"beside"/"ahead"
    "jerk_limit": 2.0,  # [m/s^3] rate limit of the commanded a_E before the guard (None: off); ISO 15622's
    # 2.5 with a margin for the guard's onsets (docs/paper-mapping.md, "An onset rate for the guard")
    "deceleration_limit": None,  # [m/s^2] floor -D of the commanded a_E before the guard (None: off)
    "emergency_release": True,  # once the guard's emergency brake (below the action box) lets go,
    # the rate limit resumes from the box's lower bound (docs/paper-mapping.md, "Letting go of the
    # emergency brake")
    "gap_speed_match": None,  # [m/s^2] adjusting inside the chosen gap, slower than its rear car and
    # clear of its front car, the executor raises the command towards the gap's speed by at most
    # this (None: off)
    "gap_alignment": None,  # [m/s^2] adjusting inside a chosen gap long enough for the start rule,
    # the executor steers the ego to the position where both clearances hold, at most this hard
    # (None: off; docs/paper-mapping.md, "Aligning in the gap")
    "gap_commitment": False,  # adjusting inside a chosen gap long enough for the start rule, a
    # decision naming another gap keeps it (docs/paper-mapping.md, "Aligning in the gap")
    "lane_change_duration": None,  # [s] t of eq. (5) and the quintic; None: the ego's comfort policy
    "abort_unsafe_lane_change": True,  # abort the manoeuvre when the target gap becomes unsafe
    "lateral_acceleration_limit": 3.0,  # [m/s^2] the guard bounds the speed on a running
    # manoeuvre's path so that its lateral acceleration stays within this (3: ISO 11270); None: off
    "lane_change_retime_tolerance": 0.02,  # [-] re-time a running manoeuvre's path when the speed
    # departs from its planned speed by more than this fraction (None: keep the path of the start)
    "stationary_queue_gap": 40.0,  # [m] before its lane change, the guard brings the ego to rest at
    # least this far behind a stopped vehicle in its lane, braking evenly from afar (None: off)
    "queue_creep_speed": 1.5,  # [m/s] with stationary_queue_gap: brake evenly to this speed at the
    # queue gap and hold it inside, continuously, instead of to rest with a let-go below 5 m/s and a
    # step to the box's floor inside the gap (None: that; docs/paper-mapping.md, "A creep speed
    # behind a stopped car")
    "pull_out_gap": 1.0,  # [m] past a stopped car in the lane the ego leaves: its lane change follows
    # a path that clears the car this far ahead of it, and the guard stops the ego this far behind
    # it instead of holding IDM's gap (None: off: IDM's gap and the comfort policy's plan)
    "start_braking_prediction": False,  # the start rule predicts a braking ego as easing off its
    # brake no faster than jerk_limit, not at constant speed, towards the car behind in the target
    # lane (off: measured, not adopted; docs/paper-mapping.md, "Starting while braking")
    "lane_change_time_gap": 0.5,  # [s] time gap (beyond d_0) a safe gap keeps, ahead and behind
    "guard_jerk_limit": 2.0,  # [m/s^3] rate at which the guard's IDM bound may lower the applied a_E;
    # its other bounds (lateral envelope, queue, RSS proper response, emergency brake) at once (None: at once)
    "guard_braking_onset": True,  # with guard_jerk_limit and rss, the guard starts braking at that
    # rate early enough to keep the RSS distance to the car ahead, before the proper response would
    # step to -b_min at once (docs/paper-mapping.md, "A braking onset that keeps the RSS distance")
    "safety_guard": {  # cap on a_E: IDM bound, RSS proper response, emergency brake (None: off)
        "time_headway": 1.0,
        "minimum_gap": 2.0,
        "comfort_deceleration": 3.0,
        "emergency_deceleration": 8.0,
    },
    # --- safety layer (highway_lc_hrl.safety): RSS parameters (None: the paper's rules only)
    "rss": {
        "response_time": 0.5,  # [s] rho
        "max_acceleration": 2.0,  # [m/s^2] longitudinal acceleration during rho
        "min_braking": 5.0,  # [m/s^2] the rear car's braking after rho; the ego's proper response
        "max_braking": 5.0,  # [m/s^2] the front car's hardest braking
        "lateral_fluctuation_margin": 0.2,  # [m] mu
        "lateral_max_acceleration": 0.5,  # [m/s^2] lateral acceleration during rho
        "lateral_min_braking": 1.0,  # [m/s^2] lateral braking after rho
    },
    "prediction_horizon": 2.0,  # [s] H: lateral prediction of the corridor (who can enter it)
    "far_lane_caution": True,  # with rss: start only with the lane beyond the target lane at RSS distance
    # --- desired distances, eq. (5)-(6)
    "reaction_time": 1.0,  # [s] tau
    "braking_deceleration": 5.0,  # [m/s^2] a in eq. (6): the stopping-distance term v^2 / (2a)
    "safety_threshold": 5.0,  # [m] d_t in eq. (6)
    "minimum_distance": 5.0,  # [m] d_0 in eq. (5), also the bumper-to-bumper minimum of a safe gap
    # --- reward weights
    "car_following_reward_weights": [0.02, 0.3],  # [1/m, s/m] (w_dis, w_dv), eq. (8)-(9)
    "gap_adjustment_reward_weights": [0.05, 0.1],  # [1/m, s/m] (w_dis, w_dv), eq. (11)-(12)
    "decision_reward_weights": [0.002, 0.01, 0.002, 0.01],  # (w1, w2, w3, w4), eq. (4), per control step
    "comfort_reward_weights": [0.01, 0.02],  # (w_a, w_j): -w_a a^2 - w_j (a - a_prev)^2 (not in eq. 10/13)
    "collision_reward": -100.0,  # added on the step of a collision (not in the paper)
    "lane_change_reward": 100.0,  # added on the step the lane change completes (not in the paper)
    "gamma": 0.99,  # discount of the decision env's macro step; must equal the learner's gamma
    # --- simulation and logging
    "fast_simulation": True,  # FastRoad; False builds highway-env's stock Road
    "record_trajectory": False,  # keep the ego's per-frame telemetry (Fig. 8); see env.trajectory
}

OBSERVATION_KEYS = frozenset(HIGHWAY_ENV_KEYS["observation"])

#: Extra keys of the baseline ``flat-lane-change-v0``
#: (:class:`~highway_lc_hrl.envs.baselines.FlatLaneChangeEnv`) with their defaults; the other envs
#: neither have nor accept them (:func:`flat_lane_change_config`,
#: :func:`~highway_lc_hrl.envs.validation.validate_flat_lane_change_config`).
FLAT_LANE_CHANGE_KEYS: dict[str, Any] = {
    "target_lane_reward": 10.0,  # added when the lane change into the target lane completes
    "time_penalty": 0.2,  # [1/s] subtracted per second of simulated time
    "target_speeds": [15.0 + 2.5 * i for i in range(11)],  # [m/s] MDPVehicle speed grid (15-40)
}

#: Keys of each stress event dict, with their meaning.
EVENT_KEYS: dict[str, dict[str, str]] = {
    "leader_brake": {
        "deceleration": "braking deceleration of the leader [m/s^2], > 0",
        "time_range": "[min, max] start time [s], drawn uniformly",
        "duration": "longest braking time [s] (braking also stops below 1 m/s)",
    },
    "gap_closing": {
        "acceleration": "acceleration of the target follower while the ego executes [m/s^2], > 0"
    },
    "cut_in": {
        "time_range": "[min, max] time [s] at which the far-lane vehicle starts its lane change",
        "offset_range": "[min, max] position of that vehicle relative to the gap centre [m]",
    },
    "cut_in_front": {
        "time_range": "[min, max] earliest time [s] of the cut-in, drawn uniformly",
        "distance_range": "[min, max] centre distance [m] ahead of the ego of the car that cuts in",
    },
    "aggressive_follower": {
        "acceleration": "acceleration of the target follower once the ego adjusts [m/s^2], > 0",
        "time_headway": "IDM time headway of that follower [s], > 0",
    },
    "execution_brake": {
        "deceleration": "braking deceleration of the leader [m/s^2], > 0",
        "duration": "longest braking time [s] (braking also stops below 1 m/s)",
        "delay_range": "[min, max] delay [s] after the ego starts executing, drawn uniformly",
    },
    "stalled_vehicle": {
        "distance_range": "[min, max] distance [m] of the stopped car ahead of the ego, drawn uniformly",
    },
    "stress_mix": {
        "count_range": "[min, max] number of configured stress events active per episode (integers >= 1)",
    },
    "rss": {
        "response_time": "RSS response time rho [s], > 0",
        "max_acceleration": "RSS longitudinal acceleration during rho [m/s^2], > 0",
        "min_braking": "RSS braking of the rear car after rho, and the ego's proper response [m/s^2], > 0",
        "max_braking": "RSS hardest braking of the front car [m/s^2], > 0",
        "lateral_fluctuation_margin": "RSS lateral margin mu [m], >= 0",
        "lateral_max_acceleration": "RSS lateral acceleration during rho [m/s^2], > 0",
        "lateral_min_braking": "RSS lateral braking after rho [m/s^2], > 0",
    },
    "safety_guard": {
        "time_headway": "desired time headway T of the guard's IDM bound [s], > 0",
        "minimum_gap": "jam distance s_0 of the guard's IDM bound, bumper to bumper [m], > 0",
        "comfort_deceleration": "comfortable deceleration b of the guard's IDM bound [m/s^2], > 0",
        "emergency_deceleration": "deceleration of the guard's emergency brake [m/s^2], >= rss.min_braking",
    },
}

#: Nested keys that may be 0.
ZERO_ALLOWED = frozenset({"lateral_fluctuation_margin"})

#: Keys an ``initial_condition`` dict may fix.
INITIAL_CONDITION_KEYS = frozenset(
    {
        "ego_speed",  # [m/s]
        "leader_speed",  # [m/s]
        "leader_distance",  # [m] centre to centre, overrides entry_delay
        "entry_delay",  # [s] t_e
        "target_leader_speed",  # [m/s]
        "target_follower_speed",  # [m/s]
        "gap_length",  # [m]
        "gap_offset",  # [m]
    }
)

#: The paper's "typical initial condition" (section IV.B, Fig. 7): leader at 35.5 m/s, ego at 17 m/s,
#: 68 m apart, with only the leader and the target gap on the road (no traffic ahead of the leader
#: that would make it brake). Merge it into a config: ``config={**TYPICAL_INITIAL_CONDITION}``.
TYPICAL_INITIAL_CONDITION: dict[str, Any] = {
    "initial_condition": {"leader_speed": 35.5, "ego_speed": 17.0, "leader_distance": 68.0},
    "vehicles_count": 3,
}


def default_config() -> dict[str, Any]:
    """A fresh copy of every key with its default."""
    config = copy.deepcopy(HIGHWAY_ENV_KEYS)
    config.update(copy.deepcopy(LANE_CHANGE_KEYS))
    return config


def flat_lane_change_config() -> dict[str, Any]:
    """A fresh copy of every key of ``flat-lane-change-v0``: :func:`default_config` plus
    :data:`FLAT_LANE_CHANGE_KEYS`."""
    config = default_config()
    config.update(copy.deepcopy(FLAT_LANE_CHANGE_KEYS))
    return config


def merge_config(config: dict[str, Any], update: Mapping[str, Any] | None) -> None:
    """Merge ``update`` into ``config`` in place, rejecting unknown keys.

    :param config: the current config (every key present).
    :param update: keys to change; ``observation`` is merged key by key.
    :raises ValueError: for a key the env does not know.
    """
    if not update:
        return
    if not isinstance(update, Mapping):
        raise ValueError(f"config must be a dict, got {type(update).__name__}")
    for key, value in update.items():
        if key not in config:
            raise ValueError(f"unknown config key {key!r}; known keys: {sorted(config)}")
        if key == "observation":
            if not isinstance(value, Mapping):
                raise ValueError(f"config 'observation' must be a dict, got {value!r}")
            for sub in value:
                if sub not in OBSERVATION_KEYS:
                    raise ValueError(
                        f"unknown config key 'observation.{sub}'; known keys: {sorted(OBSERVATION_KEYS)}"
                    )
            config["observation"] = {**config["observation"], **copy.deepcopy(dict(value))}
        elif (
            key in ("safety_guard", "rss")
            and isinstance(value, Mapping)
            and isinstance(config.get(key), Mapping)
        ):
            # merged key by key, like ``observation`` (unknown keys are caught by validate_config)
            config[key] = {**config[key], **copy.deepcopy(dict(value))}
        elif key == "action":
            if not isinstance(value, Mapping) or set(value) - {"type"}:
                raise ValueError(f"config 'action' only holds 'type', got {value!r}")
            config["action"] = {**config["action"], **dict(value)}
        else:
            config[key] = copy.deepcopy(value)


#: Allowed range [low, high] and unit of every numeric key (nested keys as ``section.key``; a
#: ``[min, max]`` pair must lie within it). The upper bounds keep the simulation physical and a step
#: cheap: 500 vehicles at 200 Hz costs well under 1 s per control step; speeds stay within highway-env's
#: ``Vehicle.MAX_SPEED`` (40 m/s) so that observations stay inside their box; decelerations,
#: weights and distances stay where every reward term is finite.
BOUNDS: dict[str, tuple[float, float, str]] = {
    "lanes_count": (2, 10, "lanes"),
    "lane_width": (2.5, 10.0, "m"),  # a car is 2 m wide: narrower lanes put every car on two lanes
    "segment_length": (1.0, 100_000.0, "m"),
    "speed_limit": (1.0, 100.0, "m/s"),
    "vehicles_count": (3, 500, "vehicles"),
    "initial_speed_range": (0.1, 40.0, "m/s"),
    "entry_delay_range": (0.01, 60.0, "s"),
    "gap_length_range": (1.0, 1000.0, "m"),
    "gap_offset_range": (-500.0, 500.0, "m"),
    "traffic_headway_range": (0.1, 60.0, "s"),
    "traffic_time_headway_range": (0.1, 10.0, "s"),
    "feasibility_deceleration": (0.5, 20.0, "m/s^2"),
    "initial_condition.ego_speed": (0.1, 40.0, "m/s"),
    "initial_condition.leader_speed": (0.1, 40.0, "m/s"),
    "initial_condition.target_leader_speed": (0.1, 40.0, "m/s"),
    "initial_condition.target_follower_speed": (0.1, 40.0, "m/s"),
    "initial_condition.leader_distance": (1.0, 2000.0, "m"),
    "initial_condition.entry_delay": (0.01, 60.0, "s"),
    "initial_condition.gap_length": (1.0, 1000.0, "m"),
    "initial_condition.gap_offset": (-500.0, 500.0, "m"),
    "leader_brake.deceleration": (0.1, 15.0, "m/s^2"),
    "leader_brake.time_range": (0.0, 3600.0, "s"),
    "leader_brake.duration": (0.1, 120.0, "s"),
    "execution_brake.deceleration": (0.1, 15.0, "m/s^2"),
    "execution_brake.duration": (0.1, 120.0, "s"),
    "execution_brake.delay_range": (0.0, 60.0, "s"),
    "gap_closing.acceleration": (0.1, 10.0, "m/s^2"),
    "aggressive_follower.acceleration": (0.1, 10.0, "m/s^2"),
    "aggressive_follower.time_headway": (0.1, 5.0, "s"),
    "cut_in.time_range": (0.0, 3600.0, "s"),
    "cut_in.offset_range": (-100.0, 100.0, "m"),
    "cut_in_front.time_range": (0.0, 3600.0, "s"),
    "cut_in_front.distance_range": (1.0, 300.0, "m"),
    "stalled_vehicle.distance_range": (10.0, 2000.0, "m"),
    "stress_mix.count_range": (1, 7, "events"),
    "rss.response_time": (0.01, 5.0, "s"),
    "rss.max_acceleration": (0.1, 15.0, "m/s^2"),
    "rss.min_braking": (0.1, 15.0, "m/s^2"),
    "rss.max_braking": (0.1, 15.0, "m/s^2"),
    "rss.lateral_fluctuation_margin": (0.0, 5.0, "m"),
    "rss.lateral_max_acceleration": (0.01, 10.0, "m/s^2"),
    "rss.lateral_min_braking": (0.1, 10.0, "m/s^2"),
    "safety_guard.time_headway": (0.1, 10.0, "s"),
    "safety_guard.minimum_gap": (0.1, 50.0, "m"),
    "safety_guard.comfort_deceleration": (0.1, 15.0, "m/s^2"),
    "safety_guard.emergency_deceleration": (0.1, 20.0, "m/s^2"),
    "prediction_horizon": (0.0, 10.0, "s"),
    "duration": (0.1, 3600.0, "s"),
    "simulation_frequency": (1, 200, "Hz"),
    "policy_frequency": (1, 200, "Hz"),
    "acceleration_range": (-20.0, 20.0, "m/s^2"),
    "decision_period": (1, 1000, "control steps"),
    "jerk_limit": (0.1, 1000.0, "m/s^3"),
    "guard_jerk_limit": (0.1, 1000.0, "m/s^3"),
    "deceleration_limit": (0.1, 20.0, "m/s^2"),
    "lateral_acceleration_limit": (0.1, 100.0, "m/s^2"),
    "lane_change_retime_tolerance": (0.001, 1.0, "fraction of the planned speed"),
    "stationary_queue_gap": (0.1, 200.0, "m"),
    "pull_out_gap": (0.1, 20.0, "m"),
    "queue_creep_speed": (0.1, 10.0, "m/s"),
    "gap_speed_match": (0.1, 5.0, "m/s^2"),
    "gap_alignment": (0.1, 5.0, "m/s^2"),
    "lane_change_duration": (0.5, 30.0, "s"),
    "lane_change_time_gap": (0.0, 10.0, "s"),
    "reaction_time": (0.0, 10.0, "s"),
    "braking_deceleration": (0.1, 20.0, "m/s^2"),
    "safety_threshold": (0.0, 100.0, "m"),
    "minimum_distance": (0.0, 50.0, "m"),
    "collision_reward": (-1e6, 1e6, "-"),
    "lane_change_reward": (-1e6, 1e6, "-"),
    "observation.noise_std": (0.0, 1.0, "feature scales"),
    "observation.perception_distance": (10.0, 1000.0, "m"),
    "screen_width": (1, 10_000, "px"),
    "screen_height": (1, 10_000, "px"),
    "scaling": (0.01, 100.0, "px/m"),
}
#: Upper bound of every reward weight.
MAX_WEIGHT = 1000.0
