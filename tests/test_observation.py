"""The observation of eq. (1): values against the vehicles' states, normalisation, missing vehicles."""

from __future__ import annotations

import numpy as np
import pytest

from highway_lc_hrl.envs import CarFollowingEnv, GapAdjustmentEnv
from highway_lc_hrl.envs.observation import BASE_FEATURES, SPEED_SCALE


def _raw(env: CarFollowingEnv) -> dict[str, float]:
    return env.observation_type.decode(env.observation_type.observe())


def test_features_match_vehicle_states() -> None:
    env = CarFollowingEnv(
        config={"observation": {"normalize": False}, "safety_guard": None, "jerk_limit": None}
    )
    env.reset(seed=5)
    env.step(np.array([1.0], dtype=np.float32))
    f = _raw(env)
    ego, leader, tl, tf = env.vehicle, env.leader, env.target_leader, env.target_follower
    assert env.road.neighbour_vehicles(ego)[0] is leader
    assert f["dx_leader"] == pytest.approx(leader.position[0] - ego.position[0], abs=1e-4)
    assert f["dx_target"] == pytest.approx(tl.position[0] - ego.position[0], abs=1e-4)
    assert f["dx_follow"] == pytest.approx(ego.position[0] - tf.position[0], abs=1e-4)
    assert f["dv_leader"] == pytest.approx(leader.speed - ego.speed, abs=1e-5)
    assert f["dv_target"] == pytest.approx(tl.speed - ego.speed, abs=1e-5)
    assert f["v_ego"] == pytest.approx(ego.speed, abs=1e-5)
    assert f["a_ego"] == pytest.approx(1.0)
    assert list(env.observation_type.features) == list(BASE_FEATURES)


def test_normalisation_scales() -> None:
    raw_env = CarFollowingEnv(config={"observation": {"normalize": False}})
    norm_env = CarFollowingEnv()
    raw, _ = raw_env.reset(seed=2)
    norm, _ = norm_env.reset(seed=2)
    p = norm_env.config["observation"]["perception_distance"]
    a = max(abs(x) for x in norm_env.config["acceleration_range"])
    scales = np.array([p, p, p, SPEED_SCALE, SPEED_SCALE, SPEED_SCALE, a])
    np.testing.assert_allclose(norm, (raw / scales).astype(np.float32), rtol=1e-6)
    assert norm_env.observation_space.contains(norm)


def test_missing_vehicles_read_as_far_at_same_speed() -> None:
    env = CarFollowingEnv(
        config={
            "observation": {"normalize": False, "perception_distance": 50.0},
            "initial_condition": {"leader_distance": 120.0, "gap_offset": 0.0, "gap_length": 150.0},
        }
    )
    env.reset(seed=0)
    f = _raw(env)
    assert f["dx_leader"] == 50.0 and f["dv_leader"] == 0.0
    assert f["dx_target"] == 50.0 and f["dv_target"] == 0.0
    assert f["dx_follow"] == 50.0
    assert not env.measurements.leader_present and not env.measurements.follower_present


def test_follower_speed_option() -> None:
    env = GapAdjustmentEnv(config={"observation": {"observe_follower_speed": True, "normalize": False}})
    obs, _ = env.reset(seed=1)
    assert obs.shape == (8,) and env.observation_space.shape == (8,)
    f = env.observation_type.decode(obs)
    assert f["dv_follow"] == pytest.approx(env.vehicle.speed - env.target_follower.speed, abs=1e-5)


def test_decode_rejects_wrong_shape() -> None:
    env = CarFollowingEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.observation_type.decode(np.zeros(6))
