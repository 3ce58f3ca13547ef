"""Validation of the lane-change environments' configs against the table of :mod:`highway_lc_hrl.envs.config`.

:func:`validate_config` checks a complete ``lane-change-v0`` family config,
:func:`validate_flat_lane_change_config` the flat baseline's; each failure a ``ValueError`` (or a
``TypeError`` for a value of the wrong kind) naming the key and the allowed range or choices, and
nothing is clamped.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

from highway_lc_hrl.envs.config import (
    BOUNDS,
    EVENT_KEYS,
    INITIAL_CONDITION_KEYS,
    MAX_WEIGHT,
    ZERO_ALLOWED,
)


def _number(config: Mapping[str, Any], key: str) -> float:
    value = config[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"config {key!r} must be a finite number, got {value!r}")
    return float(value)


def _positive(config: Mapping[str, Any], key: str, allow_zero: bool = False) -> float:
    value = _number(config, key)
    if value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"config {key!r} must be {bound}, got {value!r}")
    return value


def _integer(config: Mapping[str, Any], key: str, minimum: int) -> int:
    value = config[key]
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"config {key!r} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"config {key!r} must be >= {minimum}, got {value!r}")
    return value


def _range(config: Mapping[str, Any], key: str, positive: bool = False) -> tuple[float, float]:
    value = config[key]
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ValueError(f"config {key!r} must be a [min, max] pair, got {value!r}")
    low, high = value
    for v in (low, high):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"config {key!r} must hold finite numbers, got {value!r}")
    if low > high:
        raise ValueError(f"config {key!r} has min > max: {value!r}")
    if positive and low <= 0:
        raise ValueError(f"config {key!r} must be positive, got {value!r}")
    return float(low), float(high)


def _choice(config: Mapping[str, Any], key: str, allowed: tuple[str, ...]) -> str:
    value = config[key]
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"config {key!r} must be one of {allowed}, got {value!r}")
    return value


def _boolean(config: Mapping[str, Any], key: str) -> bool:
    value = config[key]
    if not isinstance(value, bool):
        raise ValueError(f"config {key!r} must be True or False, got {value!r}")
    return value


def _weights(config: Mapping[str, Any], key: str, count: int) -> None:
    value = config[key]
    if not isinstance(value, list | tuple) or len(value) != count:
        raise ValueError(f"config {key!r} must be a list of {count} weights, got {value!r}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
            raise ValueError(f"config {key!r} weights must be finite and >= 0, got {value!r}")


def _lookup(config: Mapping[str, Any], key: str) -> Any:
    section, _, sub = key.partition(".")
    value = config.get(section)
    if not sub:
        return value
    return value.get(sub) if isinstance(value, Mapping) else None


def _check_bounds(config: Mapping[str, Any]) -> None:
    """Every numeric value (or both ends of a pair) within :data:`BOUNDS`, and every weight within
    ``[0, MAX_WEIGHT]``; absent or ``None`` entries are left to the structural checks."""
    for key, (low, high, unit) in BOUNDS.items():
        value = _lookup(config, key)
        if value is None:
            continue
        items = value if isinstance(value, list | tuple) else [value]
        for v in items:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"config {key!r} must be a number in [{low}, {high}] {unit}, got {value!r}")
            if not (math.isfinite(v) and low <= v <= high):
                raise ValueError(f"config {key!r} must be in [{low}, {high}] {unit}, got {value!r}")
    for key in (
        "car_following_reward_weights",
        "gap_adjustment_reward_weights",
        "decision_reward_weights",
        "comfort_reward_weights",
    ):
        value = config.get(key)
        if isinstance(value, list | tuple):
            for v in value:
                if (
                    isinstance(v, int | float)
                    and not isinstance(v, bool)
                    and math.isfinite(v)
                    and v > MAX_WEIGHT
                ):
                    raise ValueError(f"config {key!r} weights must be in [0, {MAX_WEIGHT:g}], got {value!r}")


def _validate_traffic_class(config: Mapping[str, Any]) -> None:
    """``other_vehicles_type``: the dotted path of an importable ``IDMVehicle`` subclass (a
    ``LaneKeepingIDMVehicle`` one when a stress event scripts the traffic, not one with
    ``traffic_lane_changes``, since it keeps its lane whatever it is told)."""
    import importlib

    from highway_env.vehicle.behavior import IDMVehicle

    path = config["other_vehicles_type"]
    if not isinstance(path, str) or "." not in path:
        raise TypeError(
            "config 'other_vehicles_type' must be a dotted class path such as "
            f"'highway_lc_hrl.vehicle.traffic.LaneKeepingIDMVehicle', got {path!r}"
        )
    module_name, _, name = path.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(f"config 'other_vehicles_type' {path!r} cannot be imported: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, IDMVehicle)):
        raise ValueError(
            "config 'other_vehicles_type' must name an IDMVehicle subclass (the paper's traffic is IDM), "
            f"got {path!r}"
        )
    from highway_lc_hrl.vehicle.traffic import LaneKeepingIDMVehicle

    scripted = [
        e for e in ("leader_brake", "execution_brake", "gap_closing", "aggressive_follower") if config.get(e)
    ]
    _boolean(config, "traffic_lane_changes")
    if config["traffic_lane_changes"] and issubclass(cls, LaneKeepingIDMVehicle):
        raise ValueError(
            "config 'traffic_lane_changes' needs an 'other_vehicles_type' that changes lanes, such as "
            f"'highway_env.vehicle.behavior.IDMVehicle'; {path!r} keeps its lane"
        )
    if scripted and not issubclass(cls, LaneKeepingIDMVehicle):
        raise ValueError(
            f"config {scripted[0]!r} scripts the traffic and needs 'other_vehicles_type' to be a "
            f"LaneKeepingIDMVehicle subclass, got {path!r}"
        )


def validate_config(config: Mapping[str, Any]) -> None:
    """Check every value of a complete config: types, :data:`BOUNDS`, and the cross-key rules.

    :raises ValueError: (or ``TypeError`` for a value of the wrong kind) naming the first offending
        key, its value and the allowed range.
    """
    _check_bounds(config)
    lanes = _integer(config, "lanes_count", 2)
    _positive(config, "lane_width")
    _positive(config, "segment_length")
    ego_lane = _integer(config, "ego_lane", 0)
    target_lane = _integer(config, "target_lane", 0)
    if ego_lane >= lanes:
        raise ValueError(f"config 'ego_lane' must be < lanes_count={lanes}, got {ego_lane!r}")
    if target_lane >= lanes:
        raise ValueError(f"config 'target_lane' must be < lanes_count={lanes}, got {target_lane!r}")
    if abs(ego_lane - target_lane) != 1:
        raise ValueError(
            f"config 'target_lane' must be adjacent to 'ego_lane'={ego_lane}, got {target_lane!r}"
        )
    if config["speed_limit"] is not None:
        _positive(config, "speed_limit")
    _integer(config, "vehicles_count", 3)
    _, speed_high = _range(config, "initial_speed_range", positive=True)
    if config["speed_limit"] is not None and speed_high > float(config["speed_limit"]):
        raise ValueError(
            f"config 'initial_speed_range' max {speed_high!r} exceeds 'speed_limit'="
            f"{config['speed_limit']!r}: IDM would brake those vehicles to the limit; raise "
            "'speed_limit' (or set it to None)"
        )
    te_low, _ = _range(config, "entry_delay_range")
    if te_low <= 0:
        raise ValueError(f"config 'entry_delay_range' must be positive, got {config['entry_delay_range']!r}")
    _range(config, "gap_length_range", positive=True)
    _range(config, "gap_offset_range")
    _range(config, "traffic_headway_range", positive=True)
    if config["traffic_time_headway_range"] is not None:
        _range(config, "traffic_time_headway_range", positive=True)
    _positive(config, "feasibility_deceleration")
    _validate_initial_condition(config["initial_condition"])
    if _boolean(config, "mirror_lanes"):
        mirrored = 2 * target_lane - ego_lane
        if not 0 <= mirrored < lanes:
            raise ValueError(
                f"config 'mirror_lanes' needs the lane on the other side of target_lane={target_lane} "
                f"(lane {mirrored}) within lanes_count={lanes}; e.g. lanes_count 3, ego_lane 2, target_lane 1"
            )
    for event in EVENT_KEYS:
        _validate_event(config, event)  # the stress events, the safety guard and the RSS parameters
    _boolean(config, "far_lane_caution")
    _boolean(config, "emergency_release")
    horizon = _positive(config, "prediction_horizon", allow_zero=True)
    if horizon > 10.0:
        raise ValueError(f"config 'prediction_horizon' must be in [0, 10] s, got {horizon!r}")
    _positive(config, "duration")
    _boolean(config, "terminate_on_lane_change")
    sim = _integer(config, "simulation_frequency", 1)
    policy = _integer(config, "policy_frequency", 1)
    if sim % policy != 0:
        raise ValueError(
            f"config 'simulation_frequency'={sim} must be a multiple of 'policy_frequency'={policy}"
        )
    steps = float(config["duration"]) * policy
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise ValueError(
            f"config 'duration'={config['duration']!r} must be a whole number of control steps "
            f"at policy_frequency={policy}"
        )
    acc_low, acc_high = _range(config, "acceleration_range")
    if not acc_low < 0 < acc_high:
        raise ValueError(
            f"config 'acceleration_range' must contain 0 strictly inside, got {[acc_low, acc_high]}"
        )
    guard, rss_config = config["safety_guard"], config["rss"]
    if guard is not None and rss_config is not None:
        if float(guard["emergency_deceleration"]) < float(rss_config["min_braking"]):
            raise ValueError(
                "config 'safety_guard.emergency_deceleration' "
                f"{guard['emergency_deceleration']!r} m/s^2 must be >= 'rss.min_braking' "
                f"{rss_config['min_braking']!r} m/s^2"
            )
    if config["rss"] is not None and float(config["rss"]["min_braking"]) > -acc_low:
        raise ValueError(
            f"config 'rss.min_braking' {config['rss']['min_braking']!r} m/s^2 exceeds the ego's braking "
            f"-acceleration_range[0] = {-acc_low!r} m/s^2: the proper response would be unachievable"
        )
    _integer(config, "decision_period", 1)
    _choice(config, "decision_space", ("gaps", "paper"))
    _boolean(config, "withdraw_on_decision")
    _choice(config, "initial_gap", ("random", "behind", "beside", "ahead"))
    if config["jerk_limit"] is not None:
        _positive(config, "jerk_limit")
    if config["guard_jerk_limit"] is not None:
        _positive(config, "guard_jerk_limit")
    if config["deceleration_limit"] is not None:
        _positive(config, "deceleration_limit")
    _choice(config, "gap_selection", ("held", "every_decision"))
    if config["lateral_acceleration_limit"] is not None:
        _positive(config, "lateral_acceleration_limit")
    if config["lane_change_duration"] is not None:
        _positive(config, "lane_change_duration")
    if config["lane_change_retime_tolerance"] is not None:
        _positive(config, "lane_change_retime_tolerance")
    if config["stationary_queue_gap"] is not None:
        _positive(config, "stationary_queue_gap")
    if config["pull_out_gap"] is not None:
        _positive(config, "pull_out_gap")
    if config["queue_creep_speed"] is not None:
        _positive(config, "queue_creep_speed")
    if config["gap_speed_match"] is not None:
        _positive(config, "gap_speed_match")
    if config["gap_alignment"] is not None:
        _positive(config, "gap_alignment")
    _boolean(config, "gap_commitment")
    _boolean(config, "start_braking_prediction")
    _boolean(config, "guard_braking_onset")
    _boolean(config, "abort_unsafe_lane_change")
    _positive(config, "lane_change_time_gap", allow_zero=True)
    _positive(config, "reaction_time", allow_zero=True)
    _positive(config, "braking_deceleration")
    _positive(config, "safety_threshold", allow_zero=True)
    _positive(config, "minimum_distance", allow_zero=True)
    _weights(config, "car_following_reward_weights", 2)
    _weights(config, "gap_adjustment_reward_weights", 2)
    _weights(config, "decision_reward_weights", 4)
    _weights(config, "comfort_reward_weights", 2)
    _number(config, "collision_reward")
    _number(config, "lane_change_reward")
    gamma = _number(config, "gamma")
    if not 0 <= gamma <= 1:
        raise ValueError(f"config 'gamma' must be in [0, 1], got {gamma!r}")
    _boolean(config, "fast_simulation")
    _boolean(config, "record_trajectory")
    observation = config["observation"]
    if observation.get("type") != "LaneChangeObservation":
        raise ValueError(
            f"config 'observation.type' must be 'LaneChangeObservation', got {observation.get('type')!r}"
        )
    if not isinstance(observation["normalize"], bool):
        raise ValueError(
            f"config 'observation.normalize' must be True or False, got {observation['normalize']!r}"
        )
    if not isinstance(observation["observe_follower_speed"], bool):
        raise ValueError(
            "config 'observation.observe_follower_speed' must be True or False, got "
            f"{observation['observe_follower_speed']!r}"
        )
    noise = observation["noise_std"]
    if (
        isinstance(noise, bool)
        or not isinstance(noise, int | float)
        or not (math.isfinite(noise) and noise >= 0)
    ):
        raise ValueError(f"config 'observation.noise_std' must be >= 0, got {noise!r}")
    perception = observation["perception_distance"]
    if isinstance(perception, bool) or not isinstance(perception, int | float) or not perception > 0:
        raise ValueError(f"config 'observation.perception_distance' must be > 0, got {perception!r}")
    for key in ("screen_width", "screen_height"):
        _integer(config, key, 1)
    _positive(config, "scaling")
    for key in (
        "show_trajectories",
        "render_agent",
        "manual_control",
        "real_time_rendering",
        "neighbour_vehicles_connected_lanes",
    ):
        _boolean(config, key)
    if config["offscreen_rendering"] is not None:
        _boolean(config, "offscreen_rendering")
    centering = config["centering_position"]
    if (
        not isinstance(centering, list | tuple)
        or len(centering) != 2
        or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in centering
        )
    ):
        raise ValueError(f"config 'centering_position' must be a pair of finite numbers, got {centering!r}")
    _validate_traffic_class(config)


def _validate_initial_condition(value: Any) -> None:
    if value is None:
        return
    if not isinstance(value, Mapping):
        raise ValueError(f"config 'initial_condition' must be a dict or None, got {value!r}")
    for key, v in value.items():
        if key not in INITIAL_CONDITION_KEYS:
            raise ValueError(
                f"unknown config key 'initial_condition.{key}'; known keys: {sorted(INITIAL_CONDITION_KEYS)}"
            )
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"config 'initial_condition.{key}' must be a finite number, got {v!r}")
        if key != "gap_offset" and v <= 0:
            raise ValueError(f"config 'initial_condition.{key}' must be > 0, got {v!r}")
    if "leader_distance" in value and "entry_delay" in value:
        raise ValueError("config 'initial_condition' sets both 'leader_distance' and 'entry_delay'; pick one")


def _validate_event(config: Mapping[str, Any], event: str) -> None:
    value = config[event]
    if value is None:
        return
    keys = EVENT_KEYS[event]
    if not isinstance(value, Mapping):
        raise ValueError(f"config {event!r} must be None or a dict with keys {sorted(keys)}, got {value!r}")
    unknown = set(value) - set(keys)
    missing = set(keys) - set(value)
    if unknown:
        raise ValueError(f"unknown config key '{event}.{sorted(unknown)[0]}'; known keys: {sorted(keys)}")
    if missing:
        raise ValueError(f"config {event!r} misses key '{sorted(missing)[0]}' ({keys[sorted(missing)[0]]})")
    for key in value:
        sub = {f"{event}.{key}": value[key]}
        if key.endswith("_range"):
            _range(sub, f"{event}.{key}")
        else:
            _positive(sub, f"{event}.{key}", allow_zero=key in ZERO_ALLOWED)
    if event == "stress_mix":
        low, high = value["count_range"]
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (low, high)) or low < 1:
            raise ValueError(
                f"config 'stress_mix.count_range' must be integers >= 1, got {value['count_range']!r}"
            )
    if event in ("cut_in_front", "stalled_vehicle") and value["distance_range"][0] <= 0:
        raise ValueError(f"config '{event}.distance_range' must be positive, got {value['distance_range']!r}")
    if event == "cut_in":
        far = 2 * int(config["target_lane"]) - int(config["ego_lane"])
        if not 0 <= far < int(config["lanes_count"]):
            raise ValueError(
                "config 'cut_in' needs a lane beyond the target lane (ego_lane, target_lane, far lane "
                f"{far}) within lanes_count={config['lanes_count']}; "
                "e.g. lanes_count 3, ego_lane 2, target_lane 1"
            )


def validate_flat_lane_change_config(config: Mapping[str, Any]) -> None:
    """Check the :data:`FLAT_LANE_CHANGE_KEYS` of a ``flat-lane-change-v0`` config (the other keys
    are :func:`validate_config`'s).

    :param config: a complete ``flat-lane-change-v0`` config.
    :raises ValueError: for a non-finite ``target_lane_reward`` or ``time_penalty`` [1/s], or a
        ``target_speeds`` [m/s] that is not at least two strictly increasing finite speeds.
    """
    _number(config, "target_lane_reward")
    _number(config, "time_penalty")
    speeds = config["target_speeds"]
    if (
        not isinstance(speeds, list | tuple)
        or len(speeds) < 2
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in speeds)
        or any(b <= a for a, b in itertools.pairwise(speeds))
    ):
        raise ValueError(f"config 'target_speeds' must be >= 2 increasing speeds [m/s], got {speeds!r}")
