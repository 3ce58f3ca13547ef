"""Target-gap decisions: gap enumeration on hand-built roads, the executor's chosen gap, the
``gaps`` decision space through the envs and the agent, the paper's binary space, the jerk limit."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN

import highway_lc_hrl  # noqa: F401
from highway_lc_hrl.algos.quadratic_q import QuadraticQ
from highway_lc_hrl.envs.car_following import CarFollowingEnv
from highway_lc_hrl.envs.gap_acceptance import GapAcceptancePolicy
from highway_lc_hrl.envs.lane_change import LaneChangeEnv
from highway_lc_hrl.envs.observation import CANDIDATE_FEATURES
from highway_lc_hrl.hierarchy import HierarchicalAgent, LaneChangeDecisionEnv
from highway_lc_hrl.road import straight_road_network
from highway_lc_hrl.road.fast_road import FastRoad
from highway_lc_hrl.safety import ExecutorSettings, LaneChangeExecutor
from highway_lc_hrl.safety.corridor import TrackedVehicle
from highway_lc_hrl.safety.gaps import candidate_gaps, find_gap, lane_gaps
from highway_lc_hrl.vehicle.ego import PurePursuitEgo
from highway_lc_hrl.vehicle.traffic import LaneKeepingIDMVehicle

W = 3.75


def _t(name: str, s: float, lanes: set[int], v: float = 25.0) -> TrackedVehicle:
    return TrackedVehicle(name, s, 0.0, v, 0.0, 5.0, 2.0, frozenset(lanes), False)


def _names(gap: object) -> tuple[object, object] | None:
    if gap is None:
        return None
    rear, front = gap.rear, gap.front  # type: ignore[attr-defined]
    return (None if rear is None else rear.vehicle, None if front is None else front.vehicle)


# ============================================================================ enumeration


def test_an_empty_lane_has_one_open_gap_and_no_other_candidate() -> None:
    gaps = lane_gaps([_t("x", 10.0, {1})], 0, 0.0)
    assert len(gaps) == 1 and _names(gaps[0]) == (None, None) and gaps[0].length == float("inf")
    c = candidate_gaps([], 0, 0.0)
    assert _names(c["beside"]) == (None, None) and c["behind"] is None and c["ahead"] is None


def test_absent_front_or_rear() -> None:
    only_front = candidate_gaps([_t("f", 30.0, {0})], 0, 0.0)
    assert _names(only_front["beside"]) == (None, "f")
    assert _names(only_front["ahead"]) == ("f", None) and only_front["behind"] is None
    only_rear = candidate_gaps([_t("r", -30.0, {0})], 0, 0.0)
    assert _names(only_rear["beside"]) == ("r", None)
    assert _names(only_rear["behind"]) == (None, "r") and only_rear["ahead"] is None


def test_three_cars_give_behind_beside_ahead_and_lengths() -> None:
    cars = [_t("a", -60.0, {0}), _t("b", -10.0, {0}), _t("c", 40.0, {0}), _t("o", 5.0, {1})]
    c = candidate_gaps(cars, 0, 0.0)
    assert _names(c["behind"]) == ("a", "b")
    assert _names(c["beside"]) == ("b", "c") and c["beside"].length == pytest.approx(50.0)  # type: ignore[union-attr]
    assert _names(c["ahead"]) == ("c", None)
    # a car exactly at the ego's position counts as ahead (as nearest_in_lane does)
    level = candidate_gaps([_t("l", 0.0, {0})], 0, 0.0)
    assert _names(level["beside"]) == (None, "l")
    # a car moving into the lane (claiming it) bounds its gaps; perception cuts the far ones
    far = candidate_gaps([_t("m", 20.0, {0, 1}), _t("z", 400.0, {0})], 0, 0.0, perception_distance=300.0)
    assert _names(far["beside"]) == (None, "m") and _names(far["ahead"]) == ("m", None)


def test_find_gap_drops_a_bound_that_left_the_lane() -> None:
    cars = [_t("b", -10.0, {0}), _t("c", 40.0, {1})]  # "c" changed to lane 1
    gap = find_gap(cars, 0, "b", "c", 0.0)
    assert _names(gap) == ("b", None)


def _road(lanes: int = 3) -> FastRoad:
    network = straight_road_network(
        lanes_count=lanes, lane_width=W, length=2000.0, speed_limit=40.0, x_start=-500.0
    )
    return FastRoad(network=network, np_random=np.random.default_rng(0))


def _car(road: FastRoad, k: int, x: float, speed: float = 25.0) -> LaneKeepingIDMVehicle:
    car = LaneKeepingIDMVehicle(
        road,
        [x, k * W],
        speed=speed,
        target_lane_index=("0", "1", k),
        target_speed=speed,
        enable_lane_change=False,
    )
    road.vehicles.append(car)
    return car


def test_both_sides_on_a_hand_built_road() -> None:
    road = _road()
    ego = PurePursuitEgo(road, [0.0, 1 * W], speed=25.0, target_lane_index=("0", "1", 1))
    road.vehicles.append(ego)
    left = [_car(road, 0, x) for x in (-40.0, 30.0)]
    right = [_car(road, 2, x) for x in (-15.0, 60.0, 120.0)]
    for target, cars, expected in ((0, left, (0, 1)), (2, right, (0, 1))):
        executor = LaneChangeExecutor(road, ego, ("0", "1", 1), ("0", "1", target), ExecutorSettings())
        c = executor.candidates()
        assert _names(c["beside"]) == (cars[expected[0]], cars[expected[1]])
        assert _names(c["behind"]) == (None, cars[0])
        assert _names(c["ahead"]) == (cars[1], None if target == 0 else cars[2])


# ============================================================================ the executor


def test_the_lane_change_starts_only_inside_the_chosen_gap() -> None:
    road = _road(2)
    ego = PurePursuitEgo(road, [0.0, 1 * W], speed=25.0, target_lane_index=("0", "1", 1))
    road.vehicles.append(ego)
    rear, front, far = _car(road, 0, -60.0), _car(road, 0, 60.0), _car(road, 0, 200.0)
    executor = LaneChangeExecutor(road, ego, ("0", "1", 1), ("0", "1", 0), ExecutorSettings())
    assert executor.phase == "adjusting" or executor.phase == "following"
    executor.apply_decision(3)  # the gap ahead: (front, far)
    assert executor.phase == "adjusting" and executor.gap_choice == "ahead"
    assert _names(executor.chosen_gap()) == (front, far)
    assert executor.gap_is_safe() and not executor.in_chosen_gap()
    executor.update(1)
    assert executor.phase == "adjusting"  # the beside gap is safe, but it was not chosen
    executor.apply_decision(3, new=False)  # held: the same gap, not the next one ahead
    assert _names(executor.chosen_gap()) == (front, far)
    executor.apply_decision(2)  # the gap beside: (rear, front)
    assert _names(executor.chosen_gap()) == (rear, front) and executor.in_chosen_gap()
    executor.update(2)
    assert executor.phase == "executing"


def test_a_candidate_that_does_not_exist_keeps_the_lane() -> None:
    road = _road(2)
    ego = PurePursuitEgo(road, [0.0, 1 * W], speed=25.0, target_lane_index=("0", "1", 1))
    road.vehicles.append(ego)
    _car(road, 0, 60.0)  # nothing behind the ego in the target lane: no gap behind
    executor = LaneChangeExecutor(road, ego, ("0", "1", 1), ("0", "1", 0), ExecutorSettings())
    executor.apply_decision(1)
    assert executor.phase == "following" and executor.gap_choice is None
    with pytest.raises(ValueError, match="decision must be in \\[0, 4\\)"):
        executor.apply_decision(4)


def test_held_selection_keeps_the_gap_behind_while_every_decision_moves_back() -> None:
    """Repeating "behind": ``held`` keeps the gap it named; ``every_decision`` (the first
    target-gap bundles' behaviour) names the next gap behind at each decision time."""
    chosen: dict[str, list[int]] = {}
    for selection in ("held", "every_decision"):
        road = _road(2)
        ego = PurePursuitEgo(road, [0.0, 1 * W], speed=25.0, target_lane_index=("0", "1", 1))
        road.vehicles.append(ego)
        cars = [_car(road, 0, x) for x in (-150.0, -70.0, -20.0, 60.0)]
        settings = ExecutorSettings(gap_selection=selection)
        executor = LaneChangeExecutor(road, ego, ("0", "1", 1), ("0", "1", 0), settings)
        executor.apply_decision(1)
        assert _names(executor.chosen_gap()) == (cars[1], cars[2])
        ego.position[0] = -45.0  # the ego dropped back into that gap
        executor.refresh(1.0)
        executor.apply_decision(1, new=True)  # the next decision repeats "behind"
        chosen[selection] = [cars.index(car) for car in _names(executor.chosen_gap()) or ()]
    assert chosen == {"held": [1, 2], "every_decision": [0, 1]}
    with pytest.raises(ValueError, match="gap_selection must be one of"):
        ExecutorSettings(gap_selection="sometimes")


def test_a_missing_candidate_keeps_the_lane_on_every_step_it_is_named() -> None:
    road = _road(2)
    ego = PurePursuitEgo(road, [0.0, 1 * W], speed=25.0, target_lane_index=("0", "1", 1))
    road.vehicles.append(ego)
    _car(road, 0, 60.0)  # nothing behind the ego in the target lane: no gap behind
    held = ExecutorSettings(gap_selection="held")
    executor = LaneChangeExecutor(road, ego, ("0", "1", 1), ("0", "1", 0), held)
    for step in range(3):
        executor.apply_decision(1, new=step == 0)
        assert executor.phase == "following" and executor.chosen_gap() is not None
        assert executor.gap_choice is None
    # a car arrives behind the ego: the named gap exists now and is chosen at once
    behind = _car(road, 0, -30.0)
    executor.refresh(0.3)
    executor.apply_decision(1, new=False)
    assert executor.phase == "adjusting" and _names(executor.chosen_gap()) == (None, behind)
    # every_decision (the default) keeps the lane on the decision's first step only
    legacy = LaneChangeExecutor(road, ego, ("0", "1", 1), ("0", "1", 0), ExecutorSettings())
    road.vehicles.remove(behind)
    legacy.refresh(0.3)
    legacy.apply_decision(1)
    assert legacy.phase == "following"
    legacy.apply_decision(1, new=False)
    assert legacy.phase == "adjusting" and legacy.gap_choice is None


# ============================================================================ envs and agent

FREE = {
    "vehicles_count": 3,
    "initial_condition": {
        "ego_speed": 25.0,
        "leader_speed": 25.0,
        "leader_distance": 150.0,
        "target_leader_speed": 27.0,
        "target_follower_speed": 24.0,
        "gap_length": 100.0,
        "gap_offset": 10.0,
    },
}


def test_spaces_of_both_decision_spaces() -> None:
    gaps = gym.make("highway_lc_hrl:lane-change-decision-v0")
    paper = gym.make("highway_lc_hrl:lane-change-decision-v0", config={"decision_space": "paper"})
    gaps.reset(seed=0)
    paper.reset(seed=0)
    assert gaps.action_space == gym.spaces.Discrete(4) and gaps.observation_space.shape == (22,)
    assert paper.action_space == gym.spaces.Discrete(2) and paper.observation_space.shape == (7,)
    # the modules' envs observe eq. (1) only, whatever the decision space
    assert gym.make("highway_lc_hrl:gap-adjustment-v0").observation_space.shape == (7,)
    with pytest.raises(ValueError, match="0 \\(not now\\) or 1 \\(now\\)"):
        paper.step(2)


def test_candidate_features_by_hand() -> None:
    env = LaneChangeEnv(config={**FREE, "observation": {"normalize": False}})
    obs, _ = env.reset(seed=0)
    f = env.observation_type.decode(obs)
    assert set(CANDIDATE_FEATURES) <= set(f)
    ego, tl, tf = env.vehicle, env.target_leader, env.target_follower
    assert f["beside_exists"] == 1.0
    assert f["beside_dx_front"] == pytest.approx(tl.position[0] - ego.position[0], abs=1e-3)
    assert f["beside_dx_rear"] == pytest.approx(ego.position[0] - tf.position[0], abs=1e-3)
    assert f["beside_dv_front"] == pytest.approx(2.0, abs=1e-4)
    assert f["beside_dv_rear"] == pytest.approx(1.0, abs=1e-4)
    # only two cars in the target lane: open gaps behind and ahead of them
    assert f["behind_exists"] == 1.0 and f["behind_dx_front"] == pytest.approx(-f["beside_dx_rear"], abs=1e-3)
    assert f["behind_dx_rear"] == pytest.approx(300.0)
    assert f["ahead_exists"] == 1.0 and f["ahead_dx_rear"] == pytest.approx(-f["beside_dx_front"], abs=1e-3)


def test_a_gap_behind_is_held_and_reached() -> None:
    """Decision 1 (the gap behind) held: the ego drops back behind the target follower and changes
    lane into that gap, never into the one it started beside."""
    config = {**FREE, "vehicles_count": 4, "gap_length_range": [40.0, 120.0]}
    env = LaneChangeDecisionEnv(config=config)
    env.reset(seed=0)
    base = env.base
    follower = base.target_follower
    env.step(1)
    assert base.executor is not None and base.executor.gap_choice == "behind"
    assert _names(base.executor.chosen_gap())[1] is follower  # its front is the old follower
    for _ in range(30):
        _, _, terminated, truncated, info = env.step(2 if base.executor.in_chosen_gap() else 1)
        if terminated or truncated:
            break
    assert info["lane_change_completed"] and not info["crashed"]
    assert base.vehicle.position[0] < follower.position[0]  # it changed lane behind the old follower


def test_decision_zero_keeps_the_lane_and_the_car_following_module_drives() -> None:
    seen: list[str] = []
    env = LaneChangeDecisionEnv(
        config=FREE,
        car_following_policy=lambda obs: seen.append("follow") or 0.0,  # type: ignore[func-returns-value]
        gap_adjustment_policy=lambda obs: seen.append("adjust") or 0.0,  # type: ignore[func-returns-value]
    )
    env.reset(seed=0)
    _, _, _, _, info = env.step(0)
    assert info["lane_change_phase"] == "following" and set(seen) == {"follow"}
    seen.clear()
    _, _, _, _, info = env.step(3)
    assert set(seen) == {"adjust"}


def _tiny_agent(config: dict) -> HierarchicalAgent:
    decision_env = gym.make("highway_lc_hrl:lane-change-v0", config=config)
    module_env = gym.make("highway_lc_hrl:car-following-v0", config=config)

    class _DecisionView(gym.Env):  # the decision layer's spaces
        observation_space = decision_env.observation_space
        action_space = decision_env.action_space["decision"]

    dqn = DQN("MlpPolicy", _DecisionView(), seed=0, learning_starts=10, buffer_size=100, device="cpu")
    cf = QuadraticQ("MlpPolicy", module_env, seed=0, buffer_size=100, device="cpu")
    ga = QuadraticQ("MlpPolicy", module_env, seed=1, buffer_size=100, device="cpu")
    return HierarchicalAgent(dqn, cf, ga, env_config=config)


def test_agent_in_the_gaps_space_predicts_saves_and_loads(tmp_path: Path) -> None:
    agent = _tiny_agent({})
    env = agent.make_env()
    obs, _ = env.reset(seed=0)
    assert obs.shape == (22,) and agent.car_following.features == 7
    for _ in range(12):
        action, _ = agent.predict(obs)
        assert env.action_space.contains(action)
        module = agent.car_following if action["decision"] == 0 else agent.gap_adjustment
        assert action["acceleration"][0] == pytest.approx(module(obs[:7]), abs=1e-6)
        obs, *_ = env.step(action)
    loaded = HierarchicalAgent.load(agent.save(tmp_path / "b"))
    obs, _ = env.reset(seed=3)
    assert (
        loaded.predict(obs, episode_start=True)[0]["decision"]
        == agent.predict(obs, episode_start=True)[0]["decision"]
    )


def test_a_bundle_from_before_the_gaps_space_loads_as_the_paper_agent(tmp_path: Path) -> None:
    agent = _tiny_agent({"decision_space": "paper"})
    path = agent.save(tmp_path / "old")
    manifest = json.loads((path / "manifest.json").read_text())
    for key in (
        "decision_space",
        "withdraw_on_decision",
        "jerk_limit",
        "gap_selection",
        "lateral_acceleration_limit",
        "deceleration_limit",
    ):
        del manifest["env_config"][key]
    (path / "manifest.json").write_text(json.dumps(manifest))
    loaded = HierarchicalAgent.load(path)
    assert loaded.env_config["decision_space"] == "paper"
    assert loaded.env_config["withdraw_on_decision"] is True and loaded.env_config["jerk_limit"] is None
    assert loaded.env_config["gap_selection"] == "every_decision"
    assert loaded.env_config["lateral_acceleration_limit"] is None
    assert loaded.env_config["deceleration_limit"] is None
    with pytest.raises(ValueError, match="Discrete\\(4\\)"):
        HierarchicalAgent(agent.decision_model, agent.car_following_model, agent.gap_adjustment_model)


# ============================================================================ jerk limit, baselines


def test_jerk_limit_rate_limits_the_command_but_not_the_guard() -> None:
    ic = {"leader_distance": 250.0, "leader_speed": 30.0, "ego_speed": 25.0}
    env = CarFollowingEnv(config={"vehicles_count": 3, "initial_condition": ic, "jerk_limit": 2.0})
    env.reset(seed=0)
    env.step(np.array([5.0], dtype=np.float32))
    assert env.vehicle.acceleration_command == pytest.approx(0.2)  # 2 m/s^3 over 0.1 s
    env.step(np.array([-5.0], dtype=np.float32))
    assert env.vehicle.acceleration_command == pytest.approx(0.0)
    # the guard brakes at once: a leader 8 m ahead at a standstill
    close = CarFollowingEnv(
        config={
            "vehicles_count": 3,
            "jerk_limit": 2.0,
            "initial_condition": {**ic, "leader_distance": 30.0, "leader_speed": 5.0},
        }
    )
    close.reset(seed=0)
    close.step(np.array([0.0], dtype=np.float32))
    assert close.vehicle.acceleration_command < -1.0


def test_deceleration_limit_floors_the_command_but_not_the_guard() -> None:
    ic = {"leader_distance": 250.0, "leader_speed": 30.0, "ego_speed": 25.0}
    config = {"vehicles_count": 3, "initial_condition": ic, "jerk_limit": None, "deceleration_limit": 3.0}
    env = CarFollowingEnv(config=config)
    env.reset(seed=0)
    env.step(np.array([-5.0], dtype=np.float32))
    assert env.vehicle.acceleration_command == pytest.approx(-3.0)
    env.step(np.array([2.0], dtype=np.float32))
    assert env.vehicle.acceleration_command == pytest.approx(2.0)  # accelerating is untouched
    # the guard still brakes beyond it: a slow leader 30 m ahead
    close = CarFollowingEnv(
        config={**config, "initial_condition": {**ic, "leader_distance": 30.0, "leader_speed": 5.0}}
    )
    close.reset(seed=0)
    close.step(np.array([0.0], dtype=np.float32))
    assert close.vehicle.acceleration_command < -3.0
    for bad in (0.0, -1.0, 25.0):
        with pytest.raises(ValueError, match="deceleration_limit"):
            CarFollowingEnv(config={"deceleration_limit": bad})


@pytest.mark.parametrize("release", [True, False])
def test_after_the_emergency_brake_the_command_eases_off_from_the_box(release: bool) -> None:
    """``emergency_release``: the guard's emergency brake (-8 m/s^2, below the action box: a slow
    leader far too close) does not drag the command once it lets go; off, the rate limit eases it
    off at J from -8."""
    config = {
        "vehicles_count": 3,
        "deceleration_limit": 2.5,
        "jerk_limit": 2.0,
        "emergency_release": release,
        "initial_condition": {"leader_distance": 30.0, "leader_speed": 5.0, "ego_speed": 25.0},
    }
    env = CarFollowingEnv(config=config)
    env.reset(seed=0)
    env.step(np.array([0.0], dtype=np.float32))
    assert env.vehicle.acceleration_command == pytest.approx(-8.0)  # the emergency brake
    low = env.config["acceleration_range"][0]
    env._previous_acceleration = env.vehicle.acceleration_command
    assert env.rate_limited(5.0) == pytest.approx(low + 0.2 if release else -7.8)
    # within the box the rate limit is the same either way: the key changes nothing there
    env._previous_acceleration = -4.0
    assert env.rate_limited(5.0) == pytest.approx(-3.8)
    with pytest.raises(ValueError, match="emergency_release"):
        CarFollowingEnv(config={"emergency_release": "yes"})


def test_gap_acceptance_picks_the_nearest_passing_gap() -> None:
    env = LaneChangeEnv(config={**FREE, "observation": {"observe_follower_speed": True}})
    env.reset(seed=0)
    policy = GapAcceptancePolicy(env)
    base = {"v_ego": 25.0, "dx_leader": 300.0, "dv_leader": 0.0}  # no leader perceived (P = 300 m)
    absent = {
        f"{c}_{k}": 0.0
        for c in ("behind", "beside", "ahead")
        for k in ("exists", "dx_front", "dx_rear", "dv_front", "dv_rear")
    }
    short_beside = {**absent, "beside_exists": 1.0, "beside_dx_front": 8.0, "beside_dx_rear": 8.0}
    long_ahead = {**short_beside, "ahead_exists": 1.0, "ahead_dx_rear": -8.0, "ahead_dx_front": 140.0}
    long_behind = {**long_ahead, "behind_exists": 1.0, "behind_dx_front": -8.0, "behind_dx_rear": 90.0}
    assert policy.choose({**base, **short_beside}) == 0
    assert policy.choose({**base, **long_ahead}) == 3
    assert (
        policy.choose({**base, **long_behind}) == 1
    )  # its centre (49 m behind) is nearer than the one ahead (74 m)
    roomy = {**short_beside, "beside_dx_front": 60.0, "beside_dx_rear": 60.0}
    assert policy.choose({**base, **roomy}) == 2
    # long enough (90 m between the centres: 66.5 m needed), the ego not yet where it fits (its lead
    # gap 15 m < 27 m): still the gap beside, nearer than the one ahead, for the adjustment law
    misplaced = {**long_ahead, "beside_dx_front": 20.0, "beside_dx_rear": 80.0}
    assert policy.choose({**base, **misplaced}) == 2
    env.close()


def test_gap_acceptance_skips_a_gap_ahead_it_cannot_reach() -> None:
    """The gap ahead is taken only when the car-following law lets the ego get there: its lag place
    (rear car 8 m ahead + L 5 m + critical lag gap 39.5 m = 52.5 m) behind the distance the law
    keeps to the ego's own leader (eq. (6) at 25 m/s: 92.5 m), and its rear car below the speed
    limit (40 m/s)."""
    env = LaneChangeEnv(config={**FREE, "observation": {"observe_follower_speed": True}})
    env.reset(seed=0)
    policy = GapAcceptancePolicy(env)
    absent = {
        f"{c}_{k}": 0.0
        for c in ("behind", "beside", "ahead")
        for k in ("exists", "dx_front", "dx_rear", "dv_front", "dv_rear")
    }
    gaps = {**absent, "beside_exists": 1.0, "beside_dx_front": 8.0, "beside_dx_rear": 8.0}
    gaps.update({"ahead_exists": 1.0, "ahead_dx_rear": -8.0, "ahead_dx_front": 140.0})
    free = {"v_ego": 25.0, "dx_leader": 300.0, "dv_leader": 0.0, **gaps}
    assert policy.reachable_ahead(free) and policy.choose(free) == 3
    far_leader = {**free, "dx_leader": 52.5 + 92.5 + 1e-6}
    assert policy.reachable_ahead(far_leader)
    near_leader = {**free, "dx_leader": 52.5 + 92.5 - 1e-3}
    assert not policy.reachable_ahead(near_leader) and policy.choose(near_leader) == 0
    at_the_limit = {**free, "ahead_dv_rear": 25.0 - 40.0}  # its rear car at 40 m/s
    assert not policy.reachable_ahead(at_the_limit) and policy.choose(at_the_limit) == 0
    env.close()


def test_gap_acceptance_adjustment_law_bounds_the_car_following_law() -> None:
    """``adjustment``: the car-following IDM held between the virtual cars at the ends of the
    acceptable interval (k_p = 0.3, k_v = 0.9, margin s0 = 2 m; v = 20 m/s, L = 5 m)."""
    env = LaneChangeEnv(config={**FREE, "observation": {"observe_follower_speed": True}})
    env.reset(seed=0)
    policy = GapAcceptancePolicy(env)
    far = 300.0
    nobody = {"v_ego": 20.0, "dx_leader": far, "dv_leader": 0.0, "dx_target": far, "dv_target": 0.0}
    nobody |= {"dx_follow": far, "dv_follow": 0.0, "a_ego": 0.0}
    follow = policy.following.follow(nobody)
    assert follow > 0.0
    # no car of the target lane perceived: the car-following law, not a "middle" of 300 m
    assert policy.adjustment(nobody) == pytest.approx(follow)
    # at rest beside an empty lane the ego drives off (the old law held it at 0 m/s)
    assert policy.adjustment({**nobody, "v_ego": 0.0}) > 1.0
    # a front car 20 m ahead at the ego's speed: high = 20 - 5 - (2 + 20) = -7 m, a = 0.3 (-7 - 2)
    close_front = {**nobody, "dx_target": 20.0}
    assert policy.acceptable_interval(close_front) == (-math.inf, pytest.approx(-7.0))
    assert policy.adjustment(close_front) == pytest.approx(-2.7)
    # a rear car 10 m behind at 21 m/s: low = 5 + (2 + 31.5 + 1 / 8) - 10 = 28.625 m; the lower bound
    # 0.3 (28.625 + 2) + 0.9 * 1 = 10.09 is cut at a_max = 2, then at the car-following law
    close_rear = {**nobody, "dx_follow": 10.0, "dv_follow": -1.0}
    low, high = policy.acceptable_interval(close_rear)
    assert low == pytest.approx(28.625) and high == math.inf
    assert policy.adjustment(close_rear) == pytest.approx(min(2.0, follow))
    # a rear car far behind and slower sets no binding bound: the car-following law again
    assert policy.adjustment({**nobody, "dx_follow": 150.0, "dv_follow": 5.0}) == pytest.approx(follow)
    # both, the gap too short for the two critical gaps
    # (low = 5 + 32 - 25 = 12 m above high = -7 m): the middle of the two bounds, 0.75 m/s^2
    short = {**close_front, "dx_follow": 25.0, "dv_follow": 0.0}
    assert policy.adjustment(short) == pytest.approx(0.5 * (0.3 * (12.0 + 2.0) + 0.3 * (-7.0 - 2.0)))
    # the ego's own leader bounds the interval too, and its IDM caps the command
    behind_leader = {**nobody, "dx_leader": 20.0}
    assert policy.acceptable_interval(behind_leader)[1] == pytest.approx(-7.0)
    assert policy.adjustment(behind_leader) == pytest.approx(
        max(-5.0, min(policy.following.follow(behind_leader), 2.0))
    )
    with pytest.raises(ValueError, match="position_gain"):
        GapAcceptancePolicy(env, position_gain=0.0)
    with pytest.raises(ValueError, match="speed_gain"):
        GapAcceptancePolicy(env, speed_gain=float("nan"))
    env.close()


def test_gap_speed_match_floors_the_command_inside_the_chosen_gap_only() -> None:
    """``gap_speed_match``: adjusting inside the chosen gap, 5 m/s slower than the slower of its
    cars, far enough behind its front, the floor is min(limit, deficit / SPEED_MATCH_TIME); outside
    the gap, following, off, faster than the gap, without a rear car or too close to the front: none."""
    from highway_lc_hrl.safety.settings import SPEED_MATCH_TIME

    def scene(front_x: float, rear: bool = True) -> tuple[FastRoad, PurePursuitEgo]:
        road = _road(2)
        ego = PurePursuitEgo(road, [0.0, 1 * W], speed=20.0, target_lane_index=("0", "1", 1))
        road.vehicles.append(ego)
        cars = [(front_x, 27.0), (front_x + 170.0, 27.0)] + ([(-30.0, 25.0)] if rear else [])
        for x, speed in cars:  # the gap beside (25 and 27 m/s), and one more car: a gap ahead
            _car(road, 0, x, speed)
        return road, ego

    def executor(road: FastRoad, ego: PurePursuitEgo, limit: float | None) -> LaneChangeExecutor:
        return LaneChangeExecutor(
            road, ego, ("0", "1", 1), ("0", "1", 0), ExecutorSettings(gap_speed_match=limit)
        )

    road, ego = scene(30.0)
    on = executor(road, ego, 2.0)
    assert on.speed_match_floor() is None  # following: nothing chosen
    on.apply_decision(2)  # the gap beside
    assert on.in_chosen_gap() and on.front_is_clear(on.chosen_gap().front)
    assert on.speed_match_floor() == pytest.approx(min(2.0, 5.0 / SPEED_MATCH_TIME))
    small = executor(road, ego, 1.0)
    small.apply_decision(2)
    assert small.speed_match_floor() == pytest.approx(1.0)  # the limit caps it
    on.apply_decision(3)  # the gap ahead: the ego is not in it
    assert not on.in_chosen_gap() and on.speed_match_floor() is None
    off = executor(road, ego, None)
    off.apply_decision(2)
    assert off.speed_match_floor() is None
    ego.speed = 26.0  # faster than the gap's slower car: nothing to catch up
    on.apply_decision(2)
    on.refresh(0.1)
    assert on.speed_match_floor() is None
    # 8 m behind the front car (centre to centre): it must drop back first, no floor to undo that
    road, ego = scene(8.0)
    close = executor(road, ego, 2.0)
    close.apply_decision(2)
    assert close.in_chosen_gap() and not close.front_is_clear(close.chosen_gap().front)
    assert close.speed_match_floor() is None
    # no rear car: nobody the deficit endangers
    road, ego = scene(30.0, rear=False)
    open_behind = executor(road, ego, 2.0)
    open_behind.apply_decision(2)
    assert open_behind.in_chosen_gap() and open_behind.speed_match_floor() is None


def test_gap_speed_match_raises_the_applied_command_and_is_validated() -> None:
    """Through the env: an ego inside the chosen gap that commands braking is raised to the floor
    (after the rate limit, within the guard); bad values are a clear error naming the key."""
    config = {
        **FREE,
        "jerk_limit": None,
        "gap_speed_match": 1.5,
        # 6 m/s slower than the follower 30 m behind: the RSS start rule refuses the gap
        "initial_condition": {
            **FREE["initial_condition"],
            "ego_speed": 18.0,
            "gap_length": 60.0,
            "gap_offset": 0.0,
        },
    }
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    env.step({"decision": 0, "acceleration": np.array([-1.0], dtype=np.float32)})
    assert env.vehicle.acceleration_command == pytest.approx(-1.0)  # following: the module's command
    executor = env.executor
    assert executor is not None
    env.step({"decision": 2, "acceleration": np.array([-1.0], dtype=np.float32)})
    assert executor.phase == "adjusting" and executor.in_chosen_gap()
    assert env.vehicle.acceleration_command == pytest.approx(1.5)  # lifted to the floor
    off = LaneChangeEnv(config={**config, "gap_speed_match": None})
    off.reset(seed=0)
    off.step({"decision": 0, "acceleration": np.array([-1.0], dtype=np.float32)})
    off.step({"decision": 2, "acceleration": np.array([-1.0], dtype=np.float32)})
    assert off.vehicle.acceleration_command == pytest.approx(-1.0)
    for bad in (0.0, -1.0, 6.0, "fast"):
        with pytest.raises((ValueError, TypeError), match="gap_speed_match"):
            LaneChangeEnv(config={"gap_speed_match": bad})


def test_start_refusal_names_the_part_of_the_start_rule_that_refuses() -> None:
    """``start_refusal`` walks the start rule in its order and ``gap_is_safe`` is exactly "no
    refusal": a rear car too close is ``rear-clearance``, one at the clearance but faster than the
    RSS distance allows is ``rear-rss``, a front car too close is ``front-clearance``, one alongside
    ``front-alongside``; a gap with room on both sides admits the start."""
    from highway_lc_hrl.safety.rules import START_REFUSALS

    def refusal(cars: list[tuple[float, float]], speed: float = 20.0) -> str | None:
        road = _road(2)
        ego = PurePursuitEgo(road, [0.0, 1 * W], speed=speed, target_lane_index=("0", "1", 1))
        road.vehicles.append(ego)
        for x, speed in cars:
            _car(road, 0, x, speed)
        executor = LaneChangeExecutor(road, ego, ("0", "1", 1), ("0", "1", 0), ExecutorSettings())
        executor.apply_decision(2)
        found = executor.start_refusal()
        assert found is None or found in START_REFUSALS
        assert executor.gap_is_safe() == (found is None)
        return found

    # d_0 + tau_g v = 5 + 0.5 * 20 = 15 m bumper to bumper each side, 5 m cars
    assert refusal([(40.0, 20.0), (-40.0, 20.0)]) is None
    assert refusal([(40.0, 20.0), (-18.0, 20.0)]) == "rear-clearance"  # 13 m behind
    # at 40 m/s, matched: 26 m behind holds d_0 + tau_g v = 25 m but not RSS's 0.7 v + 0.35 = 28.35 m
    assert refusal([(80.0, 40.0), (-31.0, 40.0)], speed=40.0) == "rear-rss"
    assert refusal([(18.0, 20.0), (-40.0, 20.0)]) == "front-clearance"  # 13 m ahead
    assert refusal([(0.0, 20.0), (-60.0, 20.0)]) == "front-alongside"  # level with the ego


def test_the_start_rule_predicts_a_braking_ego_as_easing_off_no_faster_than_the_jerk_limit() -> None:
    """``start_braking_jerk``: an ego braking at 4.6 m/s^2 with a faster car 25 m behind in the
    target lane passes the constant-speed prediction (25 - 2 t >= 5 + 0.5 * 12 over t ~ 4.5 s) but
    not the one where its brake eases off at 2 m/s^3 (it travels about 20 m less); an ego that does
    not brake passes both; through the env the key maps to the actuator's ``jerk_limit``."""
    from highway_lc_hrl.vehicle.laws import recovery_travel

    def refusal(applied: float, jerk: float | None) -> str | None:
        road = _road(2)
        ego = PurePursuitEgo(road, [0.0, 1 * W], speed=10.0, target_lane_index=("0", "1", 1))
        road.vehicles.append(ego)
        _car(road, 0, 100.0, 10.0)
        _car(road, 0, -30.0, 12.0)
        executor = LaneChangeExecutor(
            road, ego, ("0", "1", 1), ("0", "1", 0), ExecutorSettings(start_braking_jerk=jerk)
        )
        executor.apply_decision(2)
        ego.acceleration_command = applied
        t = executor.manoeuvre_duration
        assert 3.0 < t < 6.0
        travel = executor.ego_travel(t)
        if jerk is None:
            assert travel is None
        else:
            assert travel == pytest.approx(recovery_travel(10.0, applied, jerk, t))
        return executor.start_refusal()

    assert refusal(-4.6, None) is None
    assert refusal(-4.6, 2.0) == "rear-clearance"
    assert refusal(0.5, 2.0) is None and refusal(-0.2, 2.0) is None

    def jerk_of(**config: object) -> float | None:
        env = LaneChangeEnv(config=config)
        env.reset(seed=0)
        assert env.executor is not None
        return env.executor.settings.start_braking_jerk

    assert jerk_of() is None  # off by default (measured, not adopted)
    assert jerk_of(start_braking_prediction=True) == 2.0  # the default jerk_limit, 2 m/s^3
    assert jerk_of(start_braking_prediction=True, jerk_limit=1.5) == 1.5
    # an actuator that lets go at once: constant speed
    assert jerk_of(start_braking_prediction=True, jerk_limit=None) is None
    with pytest.raises((ValueError, TypeError), match="start_braking_prediction"):
        LaneChangeEnv(config={"start_braking_prediction": "yes"})


def test_gap_alignment_steers_to_where_both_clearances_hold_and_only_there() -> None:
    """``gap_alignment``: inside the chosen gap, long enough for both required clearances, the
    command is ``K_P e + K_V (v_gap - v)`` (bounded), towards equal margins; outside the gap, in a gap
    too short, without a rear car, following, or off: none. Through the env the aligned command
    replaces the module's, and the key is validated."""
    from highway_lc_hrl.safety.settings import ALIGNMENT_GAINS

    k_p = ALIGNMENT_GAINS[0]

    def executor(cars: list[tuple[float, float]], limit: float | None = 2.0) -> LaneChangeExecutor:
        road = _road(2)
        ego = PurePursuitEgo(road, [0.0, 1 * W], speed=20.0, target_lane_index=("0", "1", 1))
        road.vehicles.append(ego)
        for x, speed in cars:
            _car(road, 0, x, speed)
        return LaneChangeExecutor(
            road, ego, ("0", "1", 1), ("0", "1", 0), ExecutorSettings(gap_alignment=limit)
        )

    # rear 18 m behind (13 m bumper, needs 15), front 26 m ahead (21 m, needs 15): 4 m too far back
    on = executor([(26.0, 20.0), (-18.0, 20.0)])
    assert on.alignment_command() is None  # following
    on.apply_decision(2)
    assert on.in_chosen_gap() and on.start_refusal() == "rear-clearance"
    error = 0.5 * ((21.0 - 15.0) - (13.0 - 15.0))
    assert on.alignment_command() == pytest.approx(k_p * error)
    # the gap's cars 2 m/s faster than the ego: the speed term adds to it, and the bound caps it
    faster = executor([(30.0, 22.0), (-30.0, 22.0)], limit=0.5)
    faster.apply_decision(2)
    assert faster.alignment_command() == pytest.approx(0.5)
    # a gap too short for both clearances at these speeds: the module keeps control
    short = executor([(18.0, 20.0), (-18.0, 20.0)])
    short.apply_decision(2)
    assert short.in_chosen_gap() and short.alignment_command() is None
    # the gap ahead: the ego is not in it
    ahead = executor([(26.0, 20.0), (-18.0, 20.0), (120.0, 20.0)])
    ahead.apply_decision(3)
    assert not ahead.in_chosen_gap() and ahead.alignment_command() is None
    open_behind = executor([(26.0, 20.0)])
    open_behind.apply_decision(2)
    assert open_behind.in_chosen_gap() and open_behind.alignment_command() is None
    off = executor([(26.0, 20.0), (-18.0, 20.0)], limit=None)
    off.apply_decision(2)
    assert off.alignment_command() is None

    config = {
        **FREE,
        "jerk_limit": None,
        "gap_alignment": 1.0,
        "initial_condition": {**FREE["initial_condition"], "gap_length": 60.0, "gap_offset": -10.0},
    }
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    executor_ = env.executor
    assert executor_ is not None
    env.step({"decision": 2, "acceleration": np.array([-3.0], dtype=np.float32)})
    aligned = executor_.alignment_command()
    assert executor_.phase == "adjusting" and aligned is not None
    env.step({"decision": 2, "acceleration": np.array([-3.0], dtype=np.float32)})
    assert env.vehicle.acceleration_command != pytest.approx(-3.0)  # the module's command replaced
    assert abs(env.vehicle.acceleration_command) <= 1.0 + 1e-9
    for bad in (0.0, -1.0, 6.0, "fast"):
        with pytest.raises((ValueError, TypeError), match="gap_alignment"):
            LaneChangeEnv(config={"gap_alignment": bad})


def test_gap_commitment_keeps_a_gap_that_fits_and_lets_go_of_one_that_does_not() -> None:
    """``gap_commitment``: inside a chosen gap long enough for the start rule, naming another gap
    keeps it (keeping the lane still leaves it); once a car cuts in between, the space left is the
    start rule's (nearest claimers), too short, and the next gap named is taken; off: the old rule."""

    def executor(commit: bool) -> tuple[FastRoad, LaneChangeExecutor]:
        road = _road(2)
        ego = PurePursuitEgo(road, [0.0, 1 * W], speed=20.0, target_lane_index=("0", "1", 1))
        road.vehicles.append(ego)
        for x in (26.0, -18.0, -80.0):  # the gap beside fits (34 m of clearance for 30), one behind
            _car(road, 0, x, 20.0)
        settings = ExecutorSettings(gap_alignment=1.0, gap_commitment=commit)
        return road, LaneChangeExecutor(road, ego, ("0", "1", 1), ("0", "1", 0), settings)

    road, on = executor(True)
    on.apply_decision(2)
    held = on.chosen_gap()
    assert on.gap_fit() is not None
    on.apply_decision(1)  # "behind": committed, the gap stays
    assert on.chosen_gap() == held and on.phase == "adjusting"
    _, off = executor(False)
    off.apply_decision(2)
    off.apply_decision(1)
    assert off.chosen_gap() != held  # without commitment the gap behind is taken
    # a car cuts in 12 m ahead of the ego: the nearest T-front, 7 m of clearance, too short
    _car(road, 0, 12.0, 20.0)
    on.refresh(0.1)
    assert on.in_chosen_gap() and on.gap_fit() is None and on.alignment_command() is None
    on.apply_decision(1)
    assert on.chosen_gap() != held
    _, kept = executor(True)
    kept.apply_decision(2)
    assert kept.gap_fit() is not None
    kept.apply_decision(0)  # keeping the lane leaves even a gap that fits
    assert kept.phase == "following" and kept.gap_choice is None
