"""``vehicle.idm_twins``: highway-env's IDMVehicle (IDM + MOBIL) in floats, checked call for call
against the stock methods on the same states, and whole episodes of our highway on both roads."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from highway_env.road.lane import SineLane, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import AggressiveVehicle, IDMVehicle, LinearVehicle

import highway_lc_hrl  # noqa: F401  (registers the envs)
from highway_lc_hrl.road import FastRoad
from highway_lc_hrl.vehicle import LaneKeepingIDMVehicle, idm_twins


def _decision_state(v: Any) -> tuple:
    return (v.target_lane_index, v.timer, dict(v.action))


def _restore(v: Any, state: tuple) -> None:
    v.target_lane_index, v.timer, action = state
    v.action = dict(action)


def _compare_act_on(road: Road, v: IDMVehicle) -> tuple[bool, bool]:
    """Run the stock ``act`` and the twin on the same state; returns (decided a lane change, checked)."""
    before = _decision_state(v)
    IDMVehicle.act(v)
    stock = _decision_state(v)
    _restore(v, before)
    idm_twins.act(v)
    twin = _decision_state(v)
    assert twin[0] == stock[0], "MOBIL decided differently"
    assert twin[1] == pytest.approx(stock[1], abs=1e-12)
    for key in ("steering", "acceleration"):
        assert twin[2][key] == pytest.approx(float(stock[2][key]), rel=1e-12, abs=1e-12), key
    _restore(v, stock)  # continue on the stock trajectory
    return stock[0] != before[0], True


def _kinematics(v: Any) -> tuple:
    return (v.position.copy(), v.heading, v.speed, v.timer, dict(v.action), v.lane_index, v.lane, v.crashed)


def _set_kinematics(v: Any, state: tuple) -> None:
    v.position[:] = state[0]
    v.heading, v.speed, v.timer, action, v.lane_index, v.lane, v.crashed = state[1:]
    v.action = dict(action)


def _compare_step_on(v: IDMVehicle) -> None:
    before = _kinematics(v)
    IDMVehicle.step(v, 0.1)
    stock = _kinematics(v)
    _set_kinematics(v, before)
    idm_twins.step(v, 0.1)
    twin = _kinematics(v)
    np.testing.assert_allclose(twin[0], stock[0], rtol=0, atol=1e-12)
    assert twin[1:4] == pytest.approx(stock[1:4], abs=1e-12)
    assert twin[5] == stock[5]
    _set_kinematics(v, before)


def test_fast_path_ok_only_for_classes_running_the_stock_methods() -> None:
    assert idm_twins.fast_path_ok(IDMVehicle)
    assert not idm_twins.fast_path_ok(LinearVehicle)  # overrides acceleration
    assert not idm_twins.fast_path_ok(AggressiveVehicle)
    assert not idm_twins.fast_path_ok(LaneKeepingIDMVehicle)  # its own fast path

    class Polite(IDMVehicle):
        POLITENESS = 0.5  # a parameter, not a method: still the stock code

    class OwnMobil(IDMVehicle):
        def mobil(self, lane_index: Any) -> bool:
            return False

    assert idm_twins.fast_path_ok(Polite)
    assert not idm_twins.fast_path_ok(OwnMobil)


@pytest.mark.slow
def test_act_and_step_match_the_stock_methods_along_a_highway_episode() -> None:
    """highway-lane-change-v0 on highway-env's stock Road: at every frame each IDMVehicle's twin act
    (steering, acceleration, MOBIL target lane, timer) and twin step equal the stock ones; MOBIL
    changes lanes in the episode, and our ego is among the vehicles MOBIL evaluates."""
    env = gym.make(
        "highway_lc_hrl:highway-lane-change-v0",
        config={"fast_simulation": False, "vehicles_count": 25, "vehicles_density": 1.5},
    ).unwrapped
    env.reset(seed=0)
    road = env.road
    assert type(road) is Road
    lane_changes = 0
    checked = 0
    decisions = [0, 3, 0, 6, 0]
    for frame in range(100):
        for v in road.vehicles:
            if type(v) is IDMVehicle:
                changed, ok = _compare_act_on(road, v)
                lane_changes += changed
                checked += ok
        # step: the twin vs the stock method from the same state; the env then steps as usual
        for v in road.vehicles:
            if type(v) is IDMVehicle:
                _compare_step_on(v)
        _, _, terminated, truncated, _ = env.step(
            {
                "decision": decisions[(frame // 30) % len(decisions)],
                "acceleration": np.array([0.0], np.float32),
            }
        )
        if terminated or truncated:
            break
    assert checked > 1000
    assert lane_changes > 0, "MOBIL must decide lane changes in the compared states"


@pytest.mark.slow
def test_our_highway_on_the_fast_road_reproduces_the_stock_road() -> None:
    """Same seed, same decisions: FastRoad (twins) and highway-env's Road give the same episode."""
    results = []
    for fast in (True, False):
        env = gym.make("highway_lc_hrl:highway-lane-change-v0", config={"fast_simulation": fast}).unwrapped
        env.reset(seed=3)
        assert isinstance(env.road, FastRoad) == fast
        states = []
        for frame in range(200):
            decision = [0, 2, 0, 5][(frame // 40) % 4]
            _, reward, terminated, truncated, _ = env.step(
                {"decision": decision, "acceleration": np.array([0.4 * np.sin(0.05 * frame)], np.float32)}
            )
            states.append(
                [
                    *[
                        x
                        for v in env.road.vehicles
                        for x in (*v.position, v.heading, v.speed, v.lane_index[2])
                    ],
                    reward,
                ]
            )
            if terminated or truncated:
                break
        results.append(np.array(states))
    assert results[0].shape == results[1].shape
    np.testing.assert_allclose(results[0], results[1], rtol=0, atol=1e-9)


def test_a_sine_lane_falls_back_to_the_stock_lane_methods() -> None:
    """IDM + MOBIL traffic on a sine lane next to a straight one: the twins call highway-env's lane
    methods where the lane is not straight, and the trajectories match the stock road's."""

    def network() -> RoadNetwork:
        net = RoadNetwork()
        net.add_lane("a", "b", StraightLane([0.0, 0.0], [1000.0, 0.0], speed_limit=30.0))
        net.add_lane(
            "a", "b", SineLane([0.0, 4.0], [1000.0, 4.0], 0.5, 2 * np.pi / 200, 0.0, speed_limit=30.0)
        )
        return net

    results = []
    for road_class in (Road, FastRoad):
        road = road_class(network=network(), np_random=np.random.RandomState(0))
        rng = np.random.default_rng(5)
        for k in range(12):
            lane = road.network.get_lane(("a", "b", k % 2))
            s = 18.0 * k
            road.vehicles.append(
                IDMVehicle(road, lane.position(s, 0), lane.heading_at(s), float(rng.uniform(15, 30)))
            )
        states = []
        for _ in range(120):
            road.act()
            road.step(0.1)
            states.append(
                [x for v in road.vehicles for x in (*v.position, v.heading, v.speed, v.lane_index[2])]
            )
        results.append(np.array(states))
    assert len({tuple(row) for row in results[0][:, 4::5]}) > 1, "MOBIL must change lanes here"
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-9)
