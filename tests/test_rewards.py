"""The reward functions of eq. (4)-(13) against hand-computed values, and their use in the env."""

from __future__ import annotations

import numpy as np
import pytest

from highway_lc_hrl.envs import CarFollowingEnv, GapAdjustmentEnv
from highway_lc_hrl.envs import rewards as R


def test_desired_following_distance_eq6() -> None:
    # d_ego = v tau + v^2 / (2 a) + d_t = 30 * 1 + 900 / 10 + 5
    assert R.desired_following_distance(30.0, 1.0, 5.0, 5.0) == pytest.approx(125.0)
    assert R.desired_following_distance(0.0, 1.0, 5.0, 2.0) == pytest.approx(2.0)


def test_desired_target_distance_eq5() -> None:
    # d_target = v_ego t + dx_target + tau (v_target - v_ego) + d_0 = 25*4 + 30 + 1*(20-25) + 5
    assert R.desired_target_distance(25.0, 30.0, 20.0, 4.0, 1.0, 5.0) == pytest.approx(130.0)


def test_decision_reward_eq4_both_branches() -> None:
    w = (0.1, 0.2, 0.3, 0.4)
    common = {
        "d_ego": 100.0,
        "dx_leader": 60.0,
        "v_ego": 25.0,
        "v_leader": 20.0,
        "d_gap": 70.0,
        "v_target": 28.0,
    }
    # a_I = 0: -w1 |d_ego - dx_leader| - w2 |v_ego - v_leader| = -0.1*40 - 0.2*5
    assert R.decision_reward(0, d_target=50.0, weights=w, **common) == pytest.approx(-5.0)
    # a_I = 1: w3 (d_gap - d_target) - w4 |v_ego - v_target| = 0.3*20 - 0.4*3
    assert R.decision_reward(1, d_target=50.0, weights=w, **common) == pytest.approx(4.8)
    # a narrow gap makes "now" worse than "not now"
    assert R.decision_reward(1, d_target=120.0, weights=w, **common) < R.decision_reward(
        0, d_target=120.0, weights=w, **common
    )
    with pytest.raises(ValueError, match="decision"):
        R.decision_reward(2, d_target=50.0, weights=w, **common)


def test_car_following_eq8_to_10() -> None:
    r_dis, r_dv, r_c = R.car_following_reward(80.0, 100.0, 22.0, 25.0, (0.05, 0.5))
    assert r_dis == pytest.approx(-1.0)  # -0.05 * |80 - 100|
    assert r_dv == pytest.approx(-1.5)  # -0.5 * |22 - 25|
    assert r_c == pytest.approx(-2.5)
    assert R.car_following_reward(100.0, 100.0, 25.0, 25.0, (1.0, 1.0))[2] == 0.0


def test_gap_distance_without_a_follower_is_zero() -> None:
    # a missing follower reads as one 300 m behind: eq. (11) would pull the ego back 150 m
    assert R.gap_distance_reward(40.0, 30.0, 300.0, 0.1) == pytest.approx(-27.0)
    assert R.gap_distance_reward(40.0, 30.0, 300.0, 0.1, follower_present=False) == 0.0
    r_dis, r_dv, r_a = R.gap_adjustment_reward(
        40.0, 30.0, 300.0, 24.0, 26.0, 20.0, (0.1, 0.5), follower_present=False
    )
    assert (r_dis, r_dv, r_a) == pytest.approx((0.0, -2.0, -2.0))


def test_comfort_term() -> None:
    # -w_a a^2 - w_j (a - a_prev)^2 = -0.1*4 - 0.5*9
    assert R.comfort_reward(2.0, -1.0, (0.1, 0.5)) == pytest.approx(-4.9)
    assert R.comfort_reward(0.0, 0.0, (1.0, 1.0)) == 0.0


def test_gap_adjustment_eq11_to_13() -> None:
    # min(dx_leader, dx_target) = 30; dx_follow = 10 -> r_dis = -0.1 * 20
    # min(v_leader, v_target) = 20 -> R_dv = -0.5 * |24 - 20|
    r_dis, r_dv, r_a = R.gap_adjustment_reward(50.0, 30.0, 10.0, 24.0, 26.0, 20.0, (0.1, 0.5))
    assert (r_dis, r_dv, r_a) == pytest.approx((-2.0, -2.0, -4.0))
    # midway and at the slower speed: zero
    assert R.gap_adjustment_reward(40.0, 20.0, 20.0, 20.0, 20.0, 25.0, (0.1, 0.5))[2] == 0.0


def test_env_reward_terms_follow_the_functions() -> None:
    env = CarFollowingEnv()
    env.reset(seed=3)
    _, reward, _, _, info = env.step(np.array([0.0], dtype=np.float32))
    m = env.measurements
    c = env.config
    d_ego = R.desired_following_distance(
        m.v_ego, c["reaction_time"], c["braking_deceleration"], c["safety_threshold"]
    )
    expected = R.car_following_reward(
        m.dx_leader, d_ego, m.v_ego, m.v_leader, c["car_following_reward_weights"]
    )
    terms = info["rewards"]
    assert terms["desired_following_distance"] == pytest.approx(d_ego)
    assert (
        terms["car_following_distance"],
        terms["car_following_speed"],
        terms["car_following"],
    ) == pytest.approx(expected)
    assert reward == pytest.approx(expected[2])
    w1, w2, _, _ = c["decision_reward_weights"]
    assert terms["decision_not_now"] == pytest.approx(
        -w1 * abs(d_ego - m.dx_leader) - w2 * abs(m.v_ego - m.v_leader)
    )
    gap = R.gap_adjustment_reward(
        m.dx_leader,
        m.dx_target,
        m.dx_follow,
        m.v_ego,
        m.v_leader,
        m.v_target,
        c["gap_adjustment_reward_weights"],
    )
    assert terms["gap_adjustment"] == pytest.approx(gap[2])


def test_gap_env_returns_r_a_and_collision_penalty_once() -> None:
    env = GapAdjustmentEnv(
        config={
            "initial_condition": {"ego_speed": 37.0, "leader_speed": 21.0, "leader_distance": 40.0},
            "safety_guard": None,
            "jerk_limit": None,
            "initial_gap": "beside",
        }
    )
    env.reset(seed=0)
    penalties = []
    previous = 0.0
    for _ in range(100):
        _, reward, terminated, _, info = env.step(np.array([5.0], dtype=np.float32))
        terms = info["rewards"]
        w_a, w_j = env.config["comfort_reward_weights"]
        assert terms["comfort"] == pytest.approx(-w_a * 25.0 - w_j * (5.0 - previous) ** 2)
        previous = 5.0
        assert reward == pytest.approx(
            terms["gap_adjustment"] + terms["comfort"] + terms["collision"] + terms["lane_change"]
        )
        penalties.append(info["rewards"]["collision"])
        if terminated:
            break
    assert info["crashed"] and terminated
    assert penalties.count(env.config["collision_reward"]) == 1


def test_reward_terms_of_a_hand_built_state() -> None:
    from highway_lc_hrl.envs.config import default_config
    from highway_lc_hrl.envs.observation import Measurements

    m = Measurements(40.0, 30.0, 20.0, 25.0, 1.0, 24.0, 26.0, 23.0, True, True, True)
    c = default_config()
    terms = R.reward_terms(m, c, 4.5, previous_acceleration=0.5, crashed_now=True, completed_now=False)
    d_ego = R.desired_following_distance(
        25.0, c["reaction_time"], c["braking_deceleration"], c["safety_threshold"]
    )
    assert terms["desired_following_distance"] == pytest.approx(d_ego)
    assert terms["car_following"] == pytest.approx(
        R.car_following_reward(40.0, d_ego, 25.0, 24.0, c["car_following_reward_weights"])[2]
    )
    assert terms["desired_target_distance"] == pytest.approx(
        R.desired_target_distance(25.0, 30.0, 26.0, 4.5, c["reaction_time"], c["minimum_distance"])
    )
    assert terms["comfort"] == pytest.approx(R.comfort_reward(1.0, 0.5, c["comfort_reward_weights"]))
    assert terms["collision"] == float(c["collision_reward"]) != 0.0 and terms["lane_change"] == 0.0
    done = R.reward_terms(m, c, 4.5, previous_acceleration=0.5, crashed_now=False, completed_now=True)
    assert done["collision"] == 0.0 and done["lane_change"] == float(c["lane_change_reward"])
