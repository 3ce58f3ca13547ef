"""The longitudinal safety guard under the learned modules (config ``safety_guard``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from highway_lc_hrl.envs import CarFollowingEnv
from highway_lc_hrl.envs.lane_change import LaneChangeEnv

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


def _slow_start(limit: float | None, retime: float | None = None) -> tuple[LaneChangeEnv, float, list[float]]:
    """A lane change started at 4 m/s into an empty gap, commanding full throttle all along."""
    config = {
        "vehicles_count": 3,
        "record_trajectory": True,
        "jerk_limit": None,
        "lateral_acceleration_limit": limit,
        "lane_change_retime_tolerance": retime,
        "initial_condition": {
            "ego_speed": 4.0,
            "leader_speed": 30.0,
            "leader_distance": 250.0,
            "target_leader_speed": 30.0,
            "target_follower_speed": 4.0,
            "gap_length": 200.0,
            "gap_offset": 60.0,
        },
    }
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    bounds = []
    info: dict = {}
    for _ in range(200):
        _, _, terminated, truncated, info = env.step({"decision": 2, "acceleration": FULL})
        assert env.executor is not None
        if env.executor.phase == "executing":
            bounds.append(env.executor.lateral_envelope_bound())
        if terminated or truncated:
            break
    assert info["lane_change_completed"] and not info["crashed"]
    telemetry = env.vehicle.telemetry.as_arrays()
    return env, float(np.nanmax(np.abs(telemetry["lateral_acceleration"]))), bounds


def test_lateral_envelope_keeps_a_slow_lane_change_within_its_limit() -> None:
    """The path is tracked whatever the speed: speeding up on a lane change planned at 4 m/s
    corners harder than planned, unless the guard bounds the speed on the rest of the path."""
    _, free_peak, free_bounds = _slow_start(None)
    env, peak, bounds = _slow_start(3.0)
    assert free_peak > 3.5 and peak <= 3.0 + 0.1 < free_peak
    assert all(b == 5.0 for b in free_bounds)  # no limit: the bound is the action box's top
    assert min(bounds) < 5.0  # it bound the command on the way
    assert env.executor is not None and env.executor.lateral_envelope_bound() == 5.0  # done: free
    with pytest.raises(ValueError, match="lateral_acceleration_limit"):
        LaneChangeEnv(config={"lateral_acceleration_limit": -1.0})


def test_retiming_keeps_a_slow_lane_change_gentle_without_the_envelope() -> None:
    """Re-timed to the driven speed (the default), the same full-throttle slow start stays near
    its planned lateral acceleration with no envelope at all."""
    free, free_peak, _ = _slow_start(None)
    retimed, peak, bounds = _slow_start(None, retime=0.02)
    assert free_peak > 3.5 and peak < 1.5
    assert all(b == 5.0 for b in bounds)
    assert retimed.vehicle.retimes > 0 and free.vehicle.retimes == 0


# ---------------------------------------------------------------------- the guard's onset rate
def _closing_commands(
    guard_jerk_limit: float | None, config: dict | None = None
) -> tuple[list[float], list[bool], dict]:
    """Applied commands [m/s^2] and proper-response flags of a full-throttle ego closing in."""
    env = CarFollowingEnv(config={**CLOSING, "guard_jerk_limit": guard_jerk_limit, **(config or {})})
    env.reset(seed=0)
    applied, responses, info = [], [], {}
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(FULL)
        assert env.executor is not None
        applied.append(float(env.vehicle.acceleration_command))
        responses.append(env.executor.proper_responses > 0 or env.executor.emergency_brakes > 0)
        if terminated or truncated:
            break
    return applied, responses, info


def test_guard_jerk_limit_lowers_the_command_at_its_rate_until_the_bound() -> None:
    """The IDM bound alone (no RSS): at once it brakes at the box's floor from the first step; rate
    limited it gets there at J / f per step and still stops the closing ego in time."""
    limit, step = 2.5, 2.5 / 10.0  # policy_frequency 10 Hz
    free = {"jerk_limit": None, "rss": None}
    at_once, _, _ = _closing_commands(None, free)
    ramped, responses, info = _closing_commands(limit, free)
    assert not info["crashed"] and not any(responses)
    assert at_once[:5] == [-5.0] * 5
    first = ramped.index(-5.0)
    assert ramped[:first] == pytest.approx([-step * (i + 1) for i in range(first)])
    assert first == 19  # 0 -> -5 m/s^2 at 0.25 m/s^2 per step
    assert np.diff(ramped).min() >= -step - 1e-9


def test_guard_jerk_limit_is_validated() -> None:
    assert CarFollowingEnv(config={"guard_jerk_limit": 2.5}).config["guard_jerk_limit"] == 2.5
    for bad in (-1.0, 0.0, "fast"):
        with pytest.raises(ValueError, match="guard_jerk_limit"):
            CarFollowingEnv(config={"guard_jerk_limit": bad})


# ---------------------------------------------------------------------- the braking onset
@pytest.mark.parametrize("scene", [(30.0, 22.0, 150.0), (35.0, 20.0, 200.0), (30.0, 25.0, 80.0)])
def test_braking_onset_spares_a_full_throttle_ego_the_proper_response(
    scene: tuple[float, float, float],
) -> None:
    """A full-throttle ego closing in on a slower car, RSS-safe at first: without the onset the RSS
    proper response steps the command to -5 m/s^2 at once; with it (config ``guard_braking_onset``)
    the guard eases in at ``guard_jerk_limit`` early enough that RSS's distance is never crossed."""
    ego_speed, leader_speed, distance = scene
    initial = {"ego_speed": ego_speed, "leader_speed": leader_speed, "leader_distance": distance}
    step = 2.0 / 10.0  # guard_jerk_limit 2 m/s^3 at 10 Hz
    for onset in (False, True):
        applied, responses, info = _closing_commands(
            2.0, {"initial_condition": initial, "guard_braking_onset": onset}
        )
        assert not info["crashed"] and len(applied) == 100
        if onset:
            assert not any(responses)
            assert np.diff(applied).min() >= -step - 1e-9
            assert min(applied) > -3.0
        else:
            assert any(responses) and min(applied) == -5.0 and np.diff(applied).min() < -4.0


def test_guard_braking_onset_is_validated() -> None:
    assert CarFollowingEnv(config={"guard_braking_onset": True}).config["guard_braking_onset"] is True
    with pytest.raises((ValueError, TypeError), match="guard_braking_onset"):
        CarFollowingEnv(config={"guard_braking_onset": "yes"})
