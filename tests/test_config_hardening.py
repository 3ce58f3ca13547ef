"""Config hardening: bounds on every key, the traffic class checked at configure, deferred mid-episode
changes, observations inside their box, and a property-based fuzz over configs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from highway_lc_hrl.envs import CarFollowingEnv, LaneChangeEnv
from highway_lc_hrl.envs.config import BOUNDS

BAD = [
    ({"vehicles_count": 10_000}, r"'vehicles_count' must be in \[3, 500\]"),
    ({"simulation_frequency": 10_000}, r"'simulation_frequency' must be in \[1, 200\] Hz"),
    ({"acceleration_range": [-1e9, 1e9]}, r"'acceleration_range' must be in \[-20.0, 20.0\] m/s\^2"),
    ({"observation": {"perception_distance": math.inf}}, r"'observation.perception_distance' must be in"),
    ({"observation": {"noise_std": 1e300}}, r"'observation.noise_std' must be in \[0.0, 1.0\]"),
    ({"braking_deceleration": 1e-320}, r"'braking_deceleration' must be in \[0.1, 20.0\]"),
    ({"reaction_time": 1e300}, r"'reaction_time' must be in \[0.0, 10.0\] s"),
    ({"lane_width": 1e-9}, r"'lane_width' must be in \[2.5, 10.0\] m"),
    ({"initial_condition": {"ego_speed": 1e6}}, r"'initial_condition.ego_speed' must be in \[0.1, 40.0\]"),
    (
        {"leader_brake": {"deceleration": 1e9, "time_range": [1, 2], "duration": 1}},
        r"'leader_brake.deceleration'",
    ),
    ({"collision_reward": -1e308}, r"'collision_reward' must be in"),
    ({"car_following_reward_weights": [1e308, 0.1]}, r"'car_following_reward_weights' weights must be in"),
    ({"minimum_distance": 1e5}, r"'minimum_distance' must be in \[0.0, 50.0\] m"),
    ({"vehicles_count": "8"}, r"'vehicles_count' must be a number"),
    ({"lane_change_retime_tolerance": 0.0}, r"'lane_change_retime_tolerance' must be in \[0.001, 1.0\]"),
    ({"stationary_queue_gap": 500.0}, r"'stationary_queue_gap' must be in \[0.1, 200.0\] m"),
]


@pytest.mark.parametrize(("config", "match"), BAD)
def test_out_of_bounds_values_name_the_key_and_range(config: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        LaneChangeEnv(config=config)


def test_traffic_class_is_checked_when_configured_and_nothing_is_left_half_changed() -> None:
    with pytest.raises(TypeError, match="other_vehicles_type"):
        LaneChangeEnv(config={"other_vehicles_type": 42})
    with pytest.raises(ValueError, match="cannot be imported"):
        LaneChangeEnv(config={"other_vehicles_type": "no.such.Module"})
    with pytest.raises(ValueError, match="IDMVehicle subclass"):
        LaneChangeEnv(config={"other_vehicles_type": "highway_env.vehicle.kinematics.Vehicle"})
    env = LaneChangeEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="other_vehicles_type"):
        env.reset(seed=1, options={"config": {"other_vehicles_type": "no.such.Module"}})
    assert env.config["other_vehicles_type"].endswith("LaneKeepingIDMVehicle")
    env.reset(seed=1)  # still works
    env.step({"decision": 0, "acceleration": np.array([0.0], dtype=np.float32)})


def test_configure_mid_episode_waits_for_the_next_reset() -> None:
    env = LaneChangeEnv()
    env.reset(seed=0)
    act = {"decision": 0, "acceleration": np.array([0.0], dtype=np.float32)}
    env.step(act)
    env.configure({"simulation_frequency": 50, "policy_frequency": 5})
    assert env.config["policy_frequency"] == 10 and env.pending_config is not None
    times = [env.step(act)[4]["time"] for _ in range(3)]
    assert times == pytest.approx([0.2, 0.3, 0.4])  # the running episode keeps its 10 Hz
    env.reset(seed=0)
    assert env.config["policy_frequency"] == 5 and env.pending_config is None
    assert env.step(act)[4]["time"] == pytest.approx(0.2)
    with pytest.raises(ValueError, match="vehicles_count"):
        env.configure({"vehicles_count": 10_000})  # validated at once, even when deferred


def test_observation_stays_in_its_box_while_the_emergency_brake_acts() -> None:
    config = {"stalled_vehicle": {"distance_range": [40.0, 40.0]}, "vehicles_count": 3}
    env = CarFollowingEnv(config={**config, "initial_condition": {"ego_speed": 30.0}})
    env.reset(seed=0)
    braked = False
    for _ in range(40):
        obs, _, terminated, _, info = env.step(np.array([5.0], dtype=np.float32))
        assert env.observation_space.contains(obs)
        braked |= env.vehicle.acceleration_command < -5.0
        if terminated:
            break
    assert braked and info["emergency_brakes"] > 0


@st.composite
def _configs(draw: st.DrawFn) -> dict:
    keys = sorted(k for k in BOUNDS if "." not in k and not k.endswith("_range") and k != "screen_width")
    config = {}
    for key in draw(st.lists(st.sampled_from(keys), min_size=1, max_size=4, unique=True)):
        low, high, _ = BOUNDS[key]
        if isinstance(low, int) and isinstance(high, int):
            config[key] = draw(st.integers(min_value=int(low) - 2, max_value=min(int(high) + 2, 60)))
        else:
            config[key] = draw(
                st.one_of(
                    st.floats(min_value=low, max_value=high),
                    st.floats(allow_nan=True, allow_infinity=True),
                )
            )
    return config


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(_configs())
def test_fuzzed_configs_are_refused_by_name_or_run_finite(config: dict) -> None:
    try:
        env = LaneChangeEnv(config=config)
        obs, _ = env.reset(seed=0)
    except (ValueError, TypeError) as exc:
        assert "config" in str(exc) or "lane" in str(exc) or "gap" in str(exc) or "t_e" in str(exc)
        return
    act = {"decision": 1, "acceleration": np.array([0.5], dtype=np.float32)}
    for _ in range(5):
        assert env.observation_space.contains(obs) and np.isfinite(obs).all()
        obs, reward, terminated, truncated, _ = env.step(act)
        assert math.isfinite(reward)
        if terminated or truncated:
            break
