"""The scenario of section IV.A: distributions, feasibility, determinism."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from highway_lc_hrl.envs import CarFollowingEnv, default_config
from highway_lc_hrl.envs.scenario import (
    EGO,
    LEADER,
    OTHER,
    STALLED,
    TARGET_FOLLOWER,
    TARGET_LEADER,
    feasible_distance,
    sample_scenario,
)

LENGTH = 5.0


def _scenarios(count: int, **overrides: object) -> list:
    config = {**default_config(), **overrides}
    rng = np.random.default_rng(123)
    return [sample_scenario(config, rng, LENGTH) for _ in range(count)]


def test_speeds_within_range_and_roles() -> None:
    config = default_config()
    low, high = config["initial_speed_range"]
    for scenario in _scenarios(300):
        roles = [v.role for v in scenario.vehicles]
        assert roles[:4] == [EGO, LEADER, TARGET_LEADER, TARGET_FOLLOWER]
        assert set(roles[4:]) <= {OTHER}
        assert len(roles) == config["vehicles_count"] + 1
        assert all(low <= v.speed <= high for v in scenario.vehicles)
        assert scenario.by_role(EGO).x == 0.0
        assert scenario.by_role(EGO).lane == config["ego_lane"] == scenario.by_role(LEADER).lane
        assert scenario.by_role(TARGET_LEADER).lane == config["target_lane"]


def test_initial_gap_is_leader_travel_during_entry_delay() -> None:
    config = default_config()
    te_low, te_high = config["entry_delay_range"]
    delays = []
    for scenario in _scenarios(500):
        ego, leader = scenario.by_role(EGO), scenario.by_role(LEADER)
        assert te_low <= scenario.entry_delay <= te_high
        assert leader.x - ego.x == pytest.approx(leader.speed * scenario.entry_delay)
        # feasible: the ego can brake to the leader's speed at feasibility_deceleration
        d_min = feasible_distance(
            ego.speed, leader.speed, LENGTH, config["minimum_distance"], config["feasibility_deceleration"]
        )
        assert leader.x - ego.x >= d_min - 1e-9
        t_min = max(te_low, d_min / leader.speed)
        delays.append((scenario.entry_delay - t_min) / (te_high - t_min))
    # uniform on its feasible part: mean 1/2, variance 1/12
    assert np.mean(delays) == pytest.approx(0.5, abs=0.04)
    assert np.var(delays) == pytest.approx(1 / 12, abs=0.015)


def test_gap_and_same_lane_pairs_are_feasible() -> None:
    config = default_config()
    g_low, g_high = config["gap_length_range"]
    for scenario in _scenarios(300, vehicles_count=20):
        tl, tf = scenario.by_role(TARGET_LEADER), scenario.by_role(TARGET_FOLLOWER)
        assert g_low <= tl.x - tf.x <= g_high
        for lane in {v.lane for v in scenario.vehicles}:
            in_lane = sorted((v for v in scenario.vehicles if v.lane == lane), key=lambda v: v.x)
            for rear, front in itertools.pairwise(in_lane):
                d = feasible_distance(
                    rear.speed,
                    front.speed,
                    LENGTH,
                    config["minimum_distance"],
                    config["feasibility_deceleration"],
                )
                assert front.x - rear.x >= d - 1e-9


def test_nothing_behind_the_ego_in_its_lane() -> None:
    for scenario in _scenarios(200, vehicles_count=15):
        ego = scenario.by_role(EGO)
        assert not [v for v in scenario.vehicles if v.lane == ego.lane and v.x < ego.x]


def test_more_lanes_get_traffic() -> None:
    scenarios = _scenarios(50, lanes_count=3, ego_lane=1, target_lane=0, vehicles_count=12)
    assert any(v.lane == 2 for s in scenarios for v in s.vehicles)


def test_fixed_initial_condition() -> None:
    (scenario,) = _scenarios(
        1, initial_condition={"ego_speed": 17.0, "leader_speed": 35.5, "leader_distance": 68.0}
    )
    assert scenario.by_role(EGO).speed == 17.0
    assert scenario.by_role(LEADER).speed == 35.5
    assert scenario.by_role(LEADER).x == 68.0
    assert math.isnan(scenario.entry_delay)


def test_same_seed_same_scenario_and_env_state() -> None:
    a, b = CarFollowingEnv(), CarFollowingEnv()
    a.reset(seed=11)
    b.reset(seed=11)
    assert a.scenario == b.scenario
    c = CarFollowingEnv()
    c.reset(seed=12)
    assert c.scenario != a.scenario


def test_impossible_ranges_raise() -> None:
    config = {**default_config(), "gap_length_range": [6.0, 7.0]}
    with pytest.raises(ValueError, match="gap_length_range"):
        sample_scenario(config, np.random.default_rng(0), LENGTH)


def test_traffic_time_headways_are_drawn_per_driver_after_the_scene() -> None:
    """``traffic_time_headway_range``: each driver but the ego and a stalled car gets its own T in
    the range; the positions and speeds of the same draws do not change; unset, every T is None."""
    config = {**default_config(), "vehicles_count": 12, "stalled_vehicle": {"distance_range": [60.0, 80.0]}}
    with_headways = {**config, "traffic_time_headway_range": [0.8, 1.5]}
    plain = [sample_scenario(config, np.random.default_rng(seed), LENGTH) for seed in range(50)]
    drawn = [sample_scenario(with_headways, np.random.default_rng(seed), LENGTH) for seed in range(50)]
    headways = []
    for a, b in zip(plain, drawn, strict=True):
        assert all(spec.time_headway is None for spec in a.vehicles)
        assert [(s.role, s.lane, s.x, s.speed) for s in a.vehicles] == [
            (s.role, s.lane, s.x, s.speed) for s in b.vehicles
        ]
        for spec in b.vehicles:
            if spec.role in (EGO, STALLED):
                assert spec.time_headway is None
            else:
                assert spec.time_headway is not None and 0.8 <= spec.time_headway <= 1.5
                headways.append(spec.time_headway)
    assert np.mean(headways) == pytest.approx(1.15, abs=0.03)  # uniform on [0.8, 1.5]
    assert len(set(headways)) == len(headways)  # one draw per driver


def test_env_gives_each_driver_its_time_headway() -> None:
    env = CarFollowingEnv(config={"traffic_time_headway_range": [1.0, 1.2]})
    env.reset(seed=4)
    specs = {spec.x: spec for spec in env.scenario.vehicles if spec.role != EGO}
    traffic = [v for v in env.road.vehicles if v is not env.vehicle]
    assert len(traffic) == len(specs)
    for vehicle in traffic:
        assert 1.0 <= vehicle.TIME_WANTED <= 1.2
    assert len({v.TIME_WANTED for v in traffic}) == len(traffic)
    assert type(traffic[0]).TIME_WANTED == 1.5  # the class keeps highway-env's value
    default = CarFollowingEnv()
    default.reset(seed=4)
    assert all(v.TIME_WANTED == 1.5 for v in default.road.vehicles if v is not default.vehicle)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("1.0", "must be a number"),
        ([1.0], r"\[min, max\] pair"),
        ([1.5, 1.0], "min > max"),
        ([0.0, 1.0], r"in \[0.1, 10.0\] s"),
    ],
)
def test_bad_traffic_time_headway_range_is_refused(value: object, message: str) -> None:
    with pytest.raises(ValueError, match=f"traffic_time_headway_range.*{message}"):
        CarFollowingEnv(config={"traffic_time_headway_range": value})
