"""The longitudinal safety guard under the learned modules (config ``safety_guard``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from highway_lc_hrl.envs import CarFollowingEnv

CLOSING = {
    "initial_condition": {"ego_speed": 37.0, "leader_speed": 21.0, "leader_distance": 60.0},
    "vehicles_count": 3,
}
FULL = np.array([5.0], dtype=np.float32)


def test_guard_brakes_the_ego_and_prevents_the_crash() -> None:
    env = CarFollowingEnv(config=CLOSING)
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, _, info = env.step(FULL)
        if terminated:
            break
    assert not info["crashed"]
    assert info["guard_interventions"] > 0


def test_without_guard_the_same_command_crashes() -> None:
    env = CarFollowingEnv(config={**CLOSING, "safety_guard": None})
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, _, info = env.step(FULL)
        if terminated:
            break
    assert info["crashed"] and info["guard_interventions"] == 0


def test_guard_bound_is_idm_with_unbounded_desired_speed() -> None:
    env = CarFollowingEnv(config=CLOSING)
    env.reset(seed=0)
    ego, leader = env.vehicle, env.leader
    guard = env.config["safety_guard"]
    v, gap = ego.speed, leader.position[0] - ego.position[0] - ego.LENGTH
    s_star = (
        guard["minimum_gap"]
        + v * guard["time_headway"]
        + v * (v - leader.speed) / (2 * math.sqrt(5.0 * guard["comfort_deceleration"]))
    )
    expected = max(5.0 * (1 - (s_star / gap) ** 2), -5.0)
    assert env.guard_bound() == pytest.approx(expected)
    _, _, _, _, info = env.step(FULL)
    assert info["guard_active"] and env.vehicle.acceleration_command == pytest.approx(expected)


def test_guard_leaves_free_driving_alone() -> None:
    env = CarFollowingEnv(
        config={
            "vehicles_count": 3,
            "initial_condition": {"leader_distance": 250.0, "leader_speed": 30.0, "ego_speed": 25.0},
            "jerk_limit": None,
        }
    )
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert not info["guard_active"] and env.vehicle.acceleration_command == 1.0


def test_guard_config_is_merged_and_validated() -> None:
    env = CarFollowingEnv(config={"safety_guard": {"time_headway": 0.5}})
    assert env.config["safety_guard"] == {
        "time_headway": 0.5,
        "minimum_gap": 2.0,
        "comfort_deceleration": 3.0,
        "emergency_deceleration": 8.0,
    }
    with pytest.raises(ValueError, match=r"safety_guard\.time_headway"):
        CarFollowingEnv(config={"safety_guard": {"time_headway": -1.0}})
    with pytest.raises(ValueError, match=r"safety_guard\.headway"):
        CarFollowingEnv(config={"safety_guard": {"headway": 1.0}})
