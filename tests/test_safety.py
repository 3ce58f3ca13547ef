"""The safety layer on hand-built roads: RSS closed forms worked by hand, the corridor's lane claims,
the executor's start / abort / proper-response rules, and fault attribution."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from highway_env.road.road import Road
from highway_env.vehicle.behavior import IDMVehicle

from highway_lc_hrl.road import FastRoad, straight_road_network
from highway_lc_hrl.safety import (
    Corridor,
    ExecutorSettings,
    LaneChangeExecutor,
    Phase,
    RSSParameters,
    TrackedVehicle,
    classify_collision,
    lateral_safe_distance,
    longitudinal_safe_distance,
)
from highway_lc_hrl.safety.rss import is_dangerous, proper_response_acceleration
from highway_lc_hrl.vehicle.ego import PurePursuitEgo
from highway_lc_hrl.vehicle.traffic import LaneKeepingIDMVehicle

P = RSSParameters(
    response_time=0.5,
    max_acceleration=2.0,
    min_braking=4.0,
    max_braking=5.0,  # not the defaults (5, 5): hand-worked values with b_min != b_max
    lateral_fluctuation_margin=0.2,
    lateral_max_acceleration=0.5,
    lateral_min_braking=1.0,
)
W = 3.75


def lane(k: int) -> tuple[str, str, int]:
    return ("0", "1", k)


# ---------------------------------------------------------------------------------- RSS, by hand
def test_longitudinal_safe_distance_worked_by_hand() -> None:
    # 30 * 0.5 + 2 * 0.25 / 2 + 31^2 / 8 - 20^2 / 10 = 15 + 0.25 + 120.125 - 40
    assert longitudinal_safe_distance(30.0, 20.0, P) == pytest.approx(95.375)
    # a faster front car: 5 + 0.25 + 121 / 8 - 900 / 10 < 0, clipped to 0
    assert longitudinal_safe_distance(10.0, 30.0, P) == 0.0
    # equal braking, equal speeds: only the response time's travel and acceleration count
    equal = RSSParameters(min_braking=5.0, max_braking=5.0)
    assert longitudinal_safe_distance(20.0, 20.0, equal) == pytest.approx(10 + 0.25 + 21**2 / 10 - 40)


def test_lateral_safe_distance_worked_by_hand() -> None:
    # v1 = 1 towards car 2, v2 = -0.5 towards car 1: v1r = 1.25, v2r = -0.75
    # 0.2 + [(1 + 1.25) / 2 * 0.5 + 1.25^2 / 2 - ((-0.5 - 0.75) / 2 * 0.5 - 0.75^2 / 2)]
    assert lateral_safe_distance(1.0, -0.5, P) == pytest.approx(0.2 + 0.5625 + 0.78125 + 0.3125 + 0.28125)
    # both lane keeping: only the response time's lateral acceleration counts
    assert lateral_safe_distance(0.0, 0.0, P) == pytest.approx(0.2 + 2 * (0.0625 + 0.03125))
    # two cars moving apart fast need no more than the margin
    assert lateral_safe_distance(-3.0, 3.0, P) == pytest.approx(0.2)


def test_dangerous_needs_both_distances_below_safe() -> None:
    assert is_dangerous(10.0, 20.0, 0.1, 0.4)
    assert not is_dangerous(25.0, 20.0, 0.1, 0.4)
    assert not is_dangerous(10.0, 20.0, 1.0, 0.4)
    assert proper_response_acceleration(P, -5.0) == -4.0
    with pytest.raises(ValueError, match="min_braking"):
        proper_response_acceleration(P, -3.0)


# ---------------------------------------------------------------------------------- hand-built road
def _road(lanes: int = 3, fast: bool = True) -> Road:
    network = straight_road_network(
        lanes_count=lanes, lane_width=W, length=2000.0, speed_limit=40.0, x_start=-500.0
    )
    return (FastRoad if fast else Road)(network=network, np_random=np.random.default_rng(0))


def _ego(road: Road, k: int, x: float = 0.0, speed: float = 25.0) -> PurePursuitEgo:
    ego = PurePursuitEgo(road, [x, k * W], speed=speed, target_lane_index=lane(k))
    road.vehicles.append(ego)
    return ego


def _car(road: Road, k: int, x: float, speed: float = 25.0, cls: type = LaneKeepingIDMVehicle) -> IDMVehicle:
    car = cls(
        road, [x, k * W], speed=speed, target_lane_index=lane(k), target_speed=speed, enable_lane_change=False
    )
    road.vehicles.append(car)
    return car


def _executor(
    road: Road, ego: PurePursuitEgo, origin: int = 2, target: int = 1, **kw: object
) -> LaneChangeExecutor:
    settings = ExecutorSettings(**kw)  # type: ignore[arg-type]
    return LaneChangeExecutor(road, ego, lane(origin), lane(target), settings, initial_phase="adjusting")


def _step(road: Road, executor: LaneChangeExecutor, step: int, acceleration: float = 0.0) -> None:
    executor.ego.act({"acceleration": executor.command(acceleration)})
    road.act()
    road.step(0.1)
    executor.refresh(step * 0.1)
    executor.update(step)


def test_corridor_claims_follow_the_lateral_motion() -> None:
    road = _road()
    ego = _ego(road, 2)
    keeper = _car(road, 1, 30.0)
    changer = _car(road, 0, 5.0)
    changer.target_lane_index = lane(1)
    corridor = Corridor(road, lane(2))
    assert corridor.centres == pytest.approx((-2 * W, -W, 0.0))  # lanes 0, 1, 2 in the frame of lane 2
    claims = {id(t.vehicle): t for t in corridor.snapshot(exclude=ego)}
    # lane numbers are positions in corridor.lanes: 0 is lane 0, 1 lane 1, 2 lane 2
    assert corridor.lanes == (lane(0), lane(1), lane(2))
    assert claims[id(keeper)].lanes == frozenset({1}) and not claims[id(keeper)].changing
    # a car told to change lane claims its target lane from the moment it starts
    assert claims[id(changer)].lanes == frozenset({0, 1}) and claims[id(changer)].changing
    # a lateral speed towards the next lane claims it too, over the horizon
    drifting = _car(road, 0, 60.0)
    drifting.heading = 0.05  # 1.25 m/s to the right: 2.5 m over the 2 s horizon
    assert Corridor(road, lane(2)).track(drifting).lanes == frozenset({0, 1})


def test_a_car_moving_into_the_target_lane_beside_the_ego_stops_the_start() -> None:
    road = _road()
    ego = _ego(road, 2)
    beside = _car(road, 0, 3.0)
    executor = _executor(road, ego, far_lane_caution=False)
    assert executor.gap_is_safe()  # two lanes away and keeping its lane: no constraint
    beside.target_lane_index = lane(1)  # now it moves into the target lane
    executor.refresh(0.0)
    assert not executor.gap_is_safe()
    _step(road, executor, 1)
    assert executor.phase == Phase.ADJUSTING


def test_far_lane_caution_waits_for_a_car_beside_two_lanes_over() -> None:
    road = _road()
    ego = _ego(road, 2)
    beside = _car(road, 0, 3.0)
    assert not _executor(road, ego).gap_is_safe()  # it could merge into the target lane with the ego
    beside.position[0] = 80.0  # far ahead: at the RSS distance, no constraint
    assert _executor(road, ego).gap_is_safe()


def test_a_car_moving_into_the_target_lane_during_the_manoeuvre_triggers_a_safe_abort() -> None:
    road = _road()
    ego = _ego(road, 2)
    beside = _car(road, 0, 3.0)
    executor = _executor(road, ego, far_lane_caution=False)
    _step(road, executor, 1)
    assert executor.phase == Phase.EXECUTING
    for step in range(2, 6):
        _step(road, executor, step)
    assert executor.phase == Phase.EXECUTING
    beside.target_lane_index = lane(1)  # the cut-in starts while the ego executes
    phases = []
    for step in range(6, 80):
        _step(road, executor, step)
        phases.append(executor.phase)
        assert not ego.crashed and not beside.crashed
    assert executor.abort_reasons == ["cut-in"] and phases[0] == Phase.ABORTING
    # settled back in its lane, then (the decision is still 1) adjusting to the new gap
    assert Phase.ADJUSTING in phases[phases.index(Phase.ABORTING) :]
    assert executor.lane_change_aborts == 1


def test_when_returning_is_unsafe_too_the_ego_brakes_by_the_proper_response() -> None:
    road = _road()
    ego = _ego(road, 2)
    beside = _car(road, 0, 3.0)
    executor = _executor(road, ego, far_lane_caution=False)
    _step(road, executor, 1)
    assert executor.phase == Phase.EXECUTING
    # a car entering the lane of origin right ahead of the ego makes the return unsafe too
    merging = _car(road, 1, 20.0, speed=25.0)  # 15 m bumper gap: RSS (17.85 m) violated
    beside.target_lane_index = lane(1)
    merging.target_lane_index = lane(2)
    executor.refresh(0.1)
    assert not executor.continue_is_safe() and not executor.return_is_safe()
    executor.update(2)
    assert executor.phase == Phase.EXECUTING and executor.proper_response
    assert executor.command(2.0) == pytest.approx(-5.0)  # -b_min (and the IDM bound's floor)
    assert executor.guard_active


def test_without_rss_the_executor_ignores_cars_entering_the_corridor_the_paper_way() -> None:
    road = _road()
    ego = _ego(road, 2)
    beside = _car(road, 0, 3.0)
    beside.target_lane_index = lane(1)
    executor = _executor(road, ego, rss=None)
    # the corridor still sees it in the target lane: the eq. (5) clearance rule refuses the start
    assert not executor.gap_is_safe()


def test_guard_sees_a_car_cutting_in_ahead_before_it_is_in_the_lane() -> None:
    road = _road()
    ego = _ego(road, 2, speed=30.0)
    ahead = _car(road, 1, 15.0, speed=25.0)
    executor = _executor(road, ego)
    executor.phase = Phase.FOLLOWING
    assert executor.guard_bound() == pytest.approx(5.0)  # nobody ahead in the ego's lane
    ahead.target_lane_index = lane(2)
    executor.refresh(0.0)
    assert executor.guard_bound() == pytest.approx(-5.0)  # IDM bound at the box's floor, RSS dangerous


def test_corridor_is_the_same_on_stock_road() -> None:
    for fast in (True, False):
        road = _road(fast=fast)
        ego = _ego(road, 2)
        front = _car(road, 1, 30.0)
        rear = _car(road, 1, -20.0)
        executor = _executor(road, ego)
        f, r = executor.neighbours(lane(1))
        assert f is not None and r is not None and f.vehicle is front and r.vehicle is rear
        assert road.neighbour_vehicles(ego, lane(1)) == (front, rear)


# ---------------------------------------------------------------------------------- fault
def _state(vehicle: object, s: float, y: float, v: float, lanes: set[int]) -> TrackedVehicle:
    return TrackedVehicle(vehicle, s, y, v, 0.0, 5.0, 2.0, frozenset(lanes), False)


def test_a_rear_end_of_a_stopped_ego_is_not_at_fault() -> None:
    corridor = Corridor(_road(), lane(2))
    ego, other = object(), object()
    collision = classify_collision(
        _state(ego, 0.0, 0.0, 0.0, {2}),
        _state(other, -4.9, 0.0, 15.0, {2}),
        {2: 0.0},
        {2: 0.0},
        corridor,
        12.0,
    )
    assert not collision.at_fault and collision.kind == "stopped_ego"


def test_fault_rules_by_hand() -> None:
    corridor = Corridor(_road(), lane(2))
    e, o = object(), object()
    ego_keeping = _state(e, 0.0, 0.0, 20.0, {2})  # y in the frame of lane 2 (lane 1 at -W)
    # rear-ended while keeping its lane (both in the lane from the start): not at fault
    c = classify_collision(ego_keeping, _state(o, -4.9, 0.0, 25.0, {2}), {2: 0.0}, {2: 0.0}, corridor, 5.0)
    assert (c.kind, c.at_fault) == ("rear", False)
    # hits the vehicle ahead, both in the lane from the start: at fault
    c = classify_collision(ego_keeping, _state(o, 4.9, 0.0, 15.0, {2}), {2: 0.0}, {2: 0.0}, corridor, 5.0)
    assert (c.kind, c.at_fault) == ("front", True)
    # a car that entered the ego's lane at 4.5 s hits it at 5 s: not at fault
    c = classify_collision(
        ego_keeping, _state(o, 1.0, -1.9, 20.0, {1, 2}), {2: 0.0}, {1: 0.0, 2: 4.5}, corridor, 5.0
    )
    assert (c.kind, c.at_fault) == ("lateral", False)
    # the ego moved into the lane of a car already there: at fault
    ego_changing = _state(e, 0.0, -0.6 * W, 20.0, {1, 2})
    c = classify_collision(
        ego_changing, _state(o, 2.0, -W, 20.0, {1}), {2: 0.0, 1: 3.0}, {1: 0.0}, corridor, 5.0
    )
    assert (c.lane, c.at_fault) == (1, True)
    # ... the ego rear-ends a car that cut in 4 s ago: it had time to respond, at fault
    c = classify_collision(ego_keeping, _state(o, 4.9, 0.0, 15.0, {2}), {2: 0.0}, {2: 1.0}, corridor, 5.0)
    assert c.at_fault and math.isclose(c.time, 5.0)


def test_env_attributes_a_rear_end_of_the_leader_to_the_ego() -> None:
    from highway_lc_hrl.envs import CarFollowingEnv

    config = {
        "initial_condition": {"ego_speed": 37.0, "leader_speed": 21.0, "leader_distance": 60.0},
        "vehicles_count": 3,
        "safety_guard": None,
    }
    env = CarFollowingEnv(config=config)
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, _, info = env.step(np.array([5.0], dtype=np.float32))
        if terminated:
            break
    assert info["crashed"] and info["at_fault_collision"]
    assert info["collision"]["role"] == "leader" and info["collision"]["kind"] == "front"


def test_rear_end_long_after_the_ego_entered_the_lane_is_the_followers_fault() -> None:
    corridor = Corridor(_road(), lane(2))
    e, o = object(), object()
    ego = _state(e, 0.0, -W, 20.0, {1})  # in lane 1 since its lane change started at 1 s
    follower = _state(o, -4.9, -W, 25.0, {1})
    # 1.5 s after the ego's entry: the follower had no time to respond, the ego cut in
    c = classify_collision(ego, follower, {1: 1.0}, {1: 0.0}, corridor, 2.5)
    assert (c.kind, c.at_fault) == ("rear", True)
    # 4 s after: the follower had time to respond and did not keep its distance
    c = classify_collision(ego, follower, {1: 1.0}, {1: 0.0}, corridor, 5.0)
    assert (c.kind, c.at_fault) == ("rear", False)


def test_hitting_a_fresh_wreck_is_not_at_fault_but_a_wreck_long_stopped_is() -> None:
    """A traffic car that crashed into a third one stops within about a second (harder than RSS
    lets a leader brake): hit within the response window of that crash, the ego is not at fault;
    later, the wreck is a stopped obstacle and the usual rules apply."""
    corridor = Corridor(_road(), lane(2))
    e, o = object(), object()
    ego = _state(e, 0.0, 0.0, 20.0, {2})
    wreck = _state(o, 4.9, 0.0, 0.0, {2})
    c = classify_collision(ego, wreck, {2: 0.0}, {2: 0.0}, corridor, 5.1, other_crashed_at=2.8)
    assert (c.kind, c.at_fault) == ("front", False) and "crashed into a third" in c.reason
    c = classify_collision(ego, wreck, {2: 0.0}, {2: 0.0}, corridor, 6.0, other_crashed_at=2.8)
    assert (c.kind, c.at_fault) == ("front", True)  # 3.2 s after: the ego had time to stop
    # the other crashing in the same step (into the ego) is not a wreck of an earlier crash
    c = classify_collision(ego, wreck, {2: 0.0}, {2: 0.0}, corridor, 5.1, other_crashed_at=5.1)
    assert c.at_fault


def test_executor_records_when_a_vehicle_was_first_seen_crashed() -> None:
    road = _road()
    ego = _ego(road, 1, 0.0)
    car = _car(road, 1, 40.0)
    executor = _executor(road, ego, 1, 2)
    assert executor.crash_time(car) is None
    car.crashed = True
    executor.refresh(1.5)
    executor.refresh(2.0)
    assert executor.crash_time(car) == 1.5


def test_required_deceleration_worked_by_hand() -> None:
    from highway_lc_hrl.safety.rss import required_deceleration

    # a stopped car 40 m ahead at 20 m/s: 400 / 80 = 5 m/s^2
    assert required_deceleration(40.0, 20.0, 0.0, 0.0) == pytest.approx(5.0)
    # a front car braking at 10 m/s^2 from 10 m/s stops in 5 m: 400 / (2 * 45) = 4.44
    assert required_deceleration(40.0, 20.0, 10.0, 10.0) == pytest.approx(max(400 / 90, 10 + 100 / 80))
    # a faster front car that does not brake needs nothing; touching and closing needs everything
    assert required_deceleration(10.0, 20.0, 25.0, 0.0) == 0.0
    assert required_deceleration(0.0, 20.0, 10.0, 0.0) == math.inf


def _full_ramp_keeps_distance(
    gap: float, v: float, v_f: float, a: float, rate: float, step: float, p: Any, d_f: float = 0.0
) -> bool:
    """The braking onset's prediction without its early end: every step of the ramp to rest."""
    from highway_lc_hrl.safety.rss import longitudinal_safe_distance

    if gap < longitudinal_safe_distance(v, v_f, p):
        return False
    while True:
        front = 0.5 * v_f * v_f / d_f if d_f > 0 and v_f <= d_f * step else v_f * step - 0.5 * d_f * step**2
        v_f = max(0.0, v_f - d_f * step)
        if v + a * step <= 0:
            travel = -v * v / (2 * a) if a < 0 else 0.0
            return gap - travel + front >= longitudinal_safe_distance(0.0, v_f, p)
        gap -= v * step + 0.5 * a * step**2 - front
        v += a * step
        if gap < longitudinal_safe_distance(v, v_f, p):
            return False
        a = max(a - rate * step, -p.min_braking)


@pytest.mark.parametrize(
    "params",
    [{}, {"response_time": 1.0, "max_acceleration": 3.0, "min_braking": 4.0, "max_braking": 8.0}],
)
def test_braking_onset_prediction_ends_early_only_where_the_full_ramp_agrees(params: dict) -> None:
    """The early ends (a curvature argument, rss.braking_onset_keeps_distance) against the whole
    ramp to rest, on 10,000 random situations behind steady and braking front cars (some braking
    harder than b_max, where nothing ends early)."""
    from highway_lc_hrl.safety.rss import RSSParameters, braking_onset_keeps_distance

    p = RSSParameters(**params)
    rng = np.random.default_rng(7)
    outcomes = []
    for _ in range(10000):
        gap, v, v_f = rng.uniform(0, 150), rng.uniform(0, 40), rng.uniform(0, 40)
        a, rate = rng.uniform(-p.min_braking, 5), rng.uniform(0.5, 5)
        d_f = rng.choice([0.0, rng.uniform(0, 9)])
        expected = _full_ramp_keeps_distance(gap, v, v_f, a, rate, 0.1, p, d_f)
        assert braking_onset_keeps_distance(gap, v, v_f, a, rate, 0.1, p, d_f) == expected, (gap, v, v_f, a)
        outcomes.append(expected)
    assert 0.2 < np.mean(outcomes) < 0.8  # both answers are exercised


def test_braking_onset_worked_by_hand() -> None:
    from highway_lc_hrl.safety.rss import (
        RSSParameters,
        braking_onset_keeps_distance,
        longitudinal_safe_distance,
    )

    p = RSSParameters()
    d = longitudinal_safe_distance(25.0, 25.0, p)  # 12.5 + 0.25 + 26^2 / 10 - 25^2 / 10 = 17.85
    assert d == pytest.approx(17.85)
    # same speeds, coasting: the distance never shrinks, so it holds iff it holds now (with the margin)
    assert braking_onset_keeps_distance(d + 0.01, 25.0, 25.0, 0.0, 2.0, 0.1, p)
    assert not braking_onset_keeps_distance(d - 0.01, 25.0, 25.0, 0.0, 2.0, 0.1, p)
    assert not braking_onset_keeps_distance(d + 0.5, 25.0, 25.0, 0.0, 2.0, 0.1, p, margin=1.0)
    # closing at 10 m/s, 30 m beyond RSS's distance: at full throttle the ramp at 2 m/s^3 cannot
    # make it, at 10 m/s^3 it can; braking at b_min now always can
    gap = longitudinal_safe_distance(30.0, 20.0, p) + 30.0
    assert not braking_onset_keeps_distance(gap, 30.0, 20.0, 4.0, 2.0, 0.1, p)
    assert braking_onset_keeps_distance(gap, 30.0, 20.0, 4.0, 10.0, 0.1, p)
    assert braking_onset_keeps_distance(gap, 30.0, 20.0, -5.0, 2.0, 0.1, p)


def test_braking_onset_bound_is_the_largest_command_that_keeps_the_distance() -> None:
    from highway_lc_hrl.safety.rss import (
        ONSET_RESOLUTION,
        RSSParameters,
        braking_onset_bound,
        braking_onset_keeps_distance,
        longitudinal_safe_distance,
    )

    p = RSSParameters()
    gap = longitudinal_safe_distance(30.0, 20.0, p) + 30.0
    bound = braking_onset_bound(gap, 30.0, 20.0, 4.0, -5.0, 2.0, 0.1, p)
    assert -5.0 < bound < 4.0
    assert braking_onset_keeps_distance(gap, 30.0, 20.0, bound, 2.0, 0.1, p)
    assert not braking_onset_keeps_distance(gap, 30.0, 20.0, bound + ONSET_RESOLUTION, 2.0, 0.1, p)
    # the interval's ends: a command that keeps it is returned as is, none keeping it gives low
    assert braking_onset_bound(gap, 30.0, 20.0, bound, -5.0, 2.0, 0.1, p) == bound
    assert braking_onset_bound(1.0, 30.0, 20.0, 4.0, 3.0, 2.0, 0.1, p) == 3.0
    with pytest.raises(ValueError, match="low"):
        braking_onset_bound(gap, 30.0, 20.0, -1.0, 1.0, 2.0, 0.1, p)


def test_emergency_brake_beyond_the_action_box_for_a_hard_braking_car_ahead() -> None:
    road = _road()
    ego = _ego(road, 2, speed=25.0)
    ahead = _car(road, 2, 30.0, speed=20.0)
    executor = _executor(road, ego)
    executor.phase = Phase.FOLLOWING
    assert executor.guard_bound() >= -5.0 and executor.emergency_brakes == 0
    ahead.action = {"steering": 0.0, "acceleration": -9.0}  # a crash ahead: it stops within 2.2 m
    assert executor.guard_bound() == pytest.approx(-8.0) and executor.emergency_brakes == 1


def test_guard_jerk_limit_eases_the_idm_bound_only() -> None:
    road = _road()
    ego = _ego(road, 2, speed=22.0)
    _car(road, 2, 30.0, speed=20.0)  # closer than the IDM bound's s*, farther than RSS's distance
    executor = _executor(road, ego, guard_jerk_limit=2.5)
    executor.phase = Phase.FOLLOWING
    idm, rest = executor.guard_bounds()
    assert -5.0 < idm < 0.0 and rest == 5.0 and executor.guard_bound() == idm
    # the IDM bound lowers the command by at most J / f = 0.25 m/s^2 below the previous one
    assert executor.command(1.0, previous=1.0) == pytest.approx(0.75) and executor.guard_active
    assert executor.command(1.0, previous=idm) == pytest.approx(idm)
    assert executor.command(1.0) == pytest.approx(idm)  # no previous command: at once
    assert executor.command(-5.0, previous=1.0) == -5.0  # a lower command passes unchanged
    # the queue bound behind a stopped car is not eased: it brakes evenly from where it sees it
    road = _road()
    ego = _ego(road, 2, speed=25.0)
    _stopped(road, 2, 120.0)
    executor = _executor(road, ego, guard_jerk_limit=2.5, stationary_queue_gap=40.0)
    executor.phase = Phase.FOLLOWING
    idm, rest = executor.guard_bounds()
    room = 120.0 - ego.LENGTH - 40.0
    assert rest == pytest.approx(-(25.0**2) / (2 * room)) and idm > rest
    assert executor.command(1.0, previous=1.0) == pytest.approx(rest)
    # a dangerous car ahead that brakes hard: the emergency brake acts at once, whatever the rate
    road = _road()
    ego = _ego(road, 2, speed=25.0)
    ahead = _car(road, 2, 30.0, speed=20.0)
    executor = _executor(road, ego, guard_jerk_limit=2.5)
    executor.phase = Phase.FOLLOWING
    ahead.action = {"steering": 0.0, "acceleration": -9.0}
    idm, rest = executor.guard_bounds()
    assert rest == pytest.approx(-8.0) and idm > -8.0
    assert executor.command(1.0, previous=1.0) == pytest.approx(-8.0)


def test_classify_ego_collision_finds_the_deepest_crashed_partner() -> None:
    from highway_lc_hrl.safety.fault import classify_ego_collision

    road = _road()
    ego = _ego(road, 1, 0.0, speed=20.0)
    leader = _car(road, 1, 4.0, speed=10.0)  # overlapping the ego's footprint
    wreck = _car(road, 1, 60.0, speed=0.0)  # an earlier crash far ahead
    executor = _executor(road, ego, 1, 2)
    assert classify_ego_collision(executor, {}, 1.0).reason == "no other vehicle found"
    ego.crashed = leader.crashed = wreck.crashed = True
    executor.refresh(1.0)
    c = classify_ego_collision(executor, {"leader": leader}, 1.0)
    assert (c.role, c.kind, c.at_fault) == ("leader", "front", True)


# ---------------------------------------------------------------------------------- a stopped car ahead
def _stopped(road: Road, k: int, x: float) -> IDMVehicle:
    car = _car(road, k, x, speed=0.0)
    car.target_speed = 0.0
    return car


def test_a_stopped_car_in_the_lane_the_ego_has_left_does_not_hold_it_back() -> None:
    road = _road()
    ego = _ego(road, 2, speed=5.0)
    _stopped(road, 2, 9.0)  # 4 m bumper gap ahead in the lane of origin
    executor = _executor(road, ego, far_lane_caution=False)
    ego.start_lane_change(lane(1))
    executor.phase = Phase.EXECUTING
    executor.refresh(0.0)
    # still in the lane of origin: the stopped car and the target lane both bound the ego
    assert executor.guarded_lanes() == frozenset({1, 2})
    assert executor.guard_bound() == pytest.approx(-5.0)
    # the footprint is now wholly in the target lane, the manoeuvre not settled yet: free to go
    ego.position = np.array([0.0, 1 * W - 0.2])
    executor.refresh(0.1)
    executor.proper_response = False  # as update() does at every control step
    assert executor.guarded_lanes() == frozenset({1})
    assert executor.guard_bound() == pytest.approx(5.0)
    # the other vehicles still see it claim both lanes
    assert executor.ego_state.lanes == frozenset({1, 2})
    # aborting back: the lane of origin counts again
    executor.phase = Phase.ABORTING
    assert executor.guarded_lanes() == frozenset({1, 2})
    assert executor.guard_bound() == pytest.approx(-5.0)


def test_a_stopped_car_the_ego_is_laterally_safe_from_does_not_hold_it_back_by_a_corner() -> None:
    """The deadlock of a slow lane change beside a stopped car: the ego's footprint still overlaps
    the lane of origin by centimetres, it is laterally safe from the car (RSS Definition 7), and the
    guard must not brake it to a standstill there (a stopped ego does not move on its path y(x))."""
    road = _road()
    ego = _ego(road, 2, speed=2.0)
    stopped = _stopped(road, 2, 7.0)  # 2 m bumper gap ahead, centred in the lane of origin
    executor = _executor(road, ego, far_lane_caution=False)
    ego.start_lane_change(lane(1))
    executor.phase = Phase.EXECUTING
    # lane boundary at 1.5 W; the ego (2 m wide) overlaps lane 2 by 0.1 m, 0.775 m beside the car
    ego.position = np.array([0.0, 1.5 * W - 1.0 + 0.1])
    executor.refresh(0.0)
    executor.proper_response = False
    assert executor.ego_footprint_lanes == frozenset({1, 2})
    assert executor.settings.rss is not None
    d_lat = lateral_safe_distance(0.0, 0.0, executor.settings.rss)
    assert 0.775 > d_lat  # 0.3875 with the default parameters
    front = next(t for t in executor.tracked if t.vehicle is stopped)
    assert executor.passed_beside(2, front)
    assert executor.guard_bound() == pytest.approx(5.0)
    # 0.3 m beside it: closer than the RSS lateral distance, the car still bounds the ego
    ego.position = np.array([0.0, 2 * W - 2.0 - 0.3])
    executor.refresh(0.1)
    executor.proper_response = False
    assert not executor.passed_beside(2, next(t for t in executor.tracked if t.vehicle is stopped))
    assert executor.guard_bound() < -4.0
    # the lane the manoeuvre heads for is never passed beside, nor a lane beyond it that the ego's
    # predicted footprint sweeps into, nor any lane when none runs
    assert not executor.passed_beside(1, front)
    far = TrackedVehicle(stopped, front.s, -2 * W, 0.0, 0.0, 5.0, 2.0, frozenset({0}), False)
    assert not executor.passed_beside(0, far)
    executor.phase = Phase.FOLLOWING
    assert not executor.passed_beside(2, front)
    # aborting, the lane of origin is the one it heads for; the target lane is passed beside
    executor.phase = Phase.ABORTING
    assert not executor.passed_beside(2, front)
    # (frame y, lane 2 at 0: the ego at -2 - 0.3 = -2.3; side gaps 1.6 m and 0.2 m)
    clear = TrackedVehicle(stopped, front.s, -5.9, 0.0, 0.0, 5.0, 2.0, frozenset({1}), False)
    touching = TrackedVehicle(stopped, front.s, -4.5, 0.0, 0.0, 5.0, 2.0, frozenset({1}), False)
    assert executor.ego_state.y == pytest.approx(-2.3)
    assert executor.passed_beside(1, clear) and not executor.passed_beside(1, touching)
    # a car moving towards the ego sweeps its lateral speed over the horizon: not laterally safe
    executor.phase = Phase.EXECUTING
    ego.position = np.array([0.0, 1.5 * W - 1.0 + 0.1])
    executor.refresh(0.2)
    drifting = TrackedVehicle(stopped, front.s, front.y, 1.0, -0.25, 5.0, 2.0, frozenset({2}), False)
    assert executor.passed_beside(2, front) and not executor.passed_beside(2, drifting)


def test_a_car_astride_the_lane_line_does_not_hide_the_car_squarely_ahead() -> None:
    """Falsification's case 1134: a stopped car astride the lane line (laterally clear of the ego by
    0.63 m) is the nearest claimer of the ego's lane; a stopped car squarely ahead, 1 m beyond it,
    is within the RSS distance. The RSS response must see the second one too."""
    road = _road()
    ego = _ego(road, 2, speed=4.0)
    astride = _stopped(road, 2, 8.5)  # bumper gap 3.5 m
    astride.position = np.array([8.5, 2 * W - 2.63])  # its right edge 0.245 m into lane 2
    squarely = _stopped(road, 2, 9.5)  # bumper gap 4.5 m < RSS 4 * 0.5 + 0.25 + 5^2 / 10 = 4.75 m
    executor = _executor(road, ego, far_lane_caution=False)
    executor.phase = Phase.FOLLOWING
    executor.refresh(0.0)
    near, far = (next(t for t in executor.tracked if t.vehicle is car) for car in (astride, squarely))
    assert 2 in near.lanes and executor.neighbours(lane(2))[0] is near
    assert [t.vehicle for t in executor.holding_back(2)] == [astride, squarely]
    assert not executor.dangerous(near) and executor.dangerous(far)
    assert executor.guard_bound() == pytest.approx(-5.0) and executor.proper_response
    # without the car squarely ahead nothing is dangerous: no proper response
    road.vehicles.remove(squarely)
    executor.refresh(0.1)
    executor.proper_response = False
    executor.guard_bound()
    assert not executor.proper_response


def test_queue_bound_worked_by_hand() -> None:
    road = _road()
    ego = _ego(road, 2, speed=25.0)
    stopped = _stopped(road, 2, 150.0)  # bumper gap 145 m
    executor = _executor(road, ego, stationary_queue_gap=40.0)
    # -v^2 / (2 (s - g_q)) = -625 / 210
    assert executor.queue_bound() == pytest.approx(-625.0 / 210.0)
    assert executor.guard_bound() == pytest.approx(-625.0 / 210.0)
    executor.phase = Phase.FOLLOWING
    assert executor.queue_bound() == pytest.approx(-625.0 / 210.0)
    executor.phase = Phase.EXECUTING  # a running manoeuvre: the rule does not apply
    assert executor.queue_bound() == 5.0
    executor.phase = Phase.ADJUSTING
    stopped.position = np.array([45.0, 2 * W])  # inside the queue gap: the box's floor
    executor.refresh(0.0)
    assert executor.queue_bound() == -5.0
    stopped.speed = 10.0  # a moving car: the IDM bound's business
    executor.refresh(0.0)
    assert executor.queue_bound() == 5.0
    off = _executor(road, ego)  # stationary_queue_gap None (the ExecutorSettings default)
    stopped.speed = 0.0
    off.refresh(0.0)
    assert off.queue_bound() == 5.0


def test_a_moving_car_astride_the_lane_line_does_not_hide_the_stopped_car_from_the_queue_bound() -> None:
    """The nearest claimer of the ego's lane is a moving car astride the lane line (passing a
    stopped car); the queue bound must brake for the stopped car behind it, as if it were alone."""
    road = _road()
    ego = _ego(road, 2, speed=25.0)
    stopped = _stopped(road, 2, 150.0)  # bumper gap 145 m: -625 / (2 (145 - 40))
    passing = _car(road, 1, 60.0, speed=20.0)
    passing.position = np.array([60.0, 2 * W - 2.63])  # its right edge 0.245 m into lane 2
    executor = _executor(road, ego, stationary_queue_gap=40.0)
    near = next(t for t in executor.tracked if t.vehicle is passing)
    assert 2 in near.lanes and executor.neighbours(lane(2))[0] is near
    assert executor.queue_bound() == pytest.approx(-625.0 / 210.0)
    road.vehicles.remove(stopped)  # the moving car alone: the IDM bound's business
    executor.refresh(0.1)
    assert executor.queue_bound() == 5.0


def test_queue_bound_brings_the_ego_to_rest_evenly_at_the_queue_gap() -> None:
    road = _road()
    ego = _ego(road, 2, speed=25.0)
    stopped = _stopped(road, 2, 160.0)
    executor = _executor(road, ego, stationary_queue_gap=40.0)
    executor.phase = Phase.FOLLOWING
    applied = []
    for step in range(1, 400):
        a = executor.command(0.0)  # a module that would coast on: the rule brakes it
        applied.append(a)
        ego.act({"acceleration": a})
        road.act()
        road.step(0.1)
        executor.refresh(step * 0.1)
        if ego.speed <= 5.0:
            break
    gap = stopped.position[0] - ego.position[0] - 0.5 * (ego.LENGTH + stopped.LENGTH)
    # released at 5 m/s, 5^2 / (2 b) short of the queue gap, having braked at an even ~2.7 m/s^2
    assert 40.0 < gap < 47.0
    assert min(applied) > -3.0 and max(applied[5:]) < -2.4
    assert not ego.crashed
    # below the release speed the rule lets go: the IDM bound alone, positive this far back
    assert executor.queue_bound() == 5.0 and executor.guard_bound() > 0.0


def test_queue_creep_speed_worked_by_hand() -> None:
    """With queue_creep_speed v_c: the larger of the even deceleration to v_c at the queue gap and
    the creep law K (v_c - v) outside it, the creep law inside; no let-go, no step to the floor."""
    from highway_lc_hrl.safety.settings import QUEUE_CREEP_GAIN

    road = _road()
    ego = _ego(road, 2, speed=25.0)
    stopped = _stopped(road, 2, 150.0)  # bumper gap 145 m, room 105 m
    executor = _executor(road, ego, stationary_queue_gap=40.0, queue_creep_speed=1.5)
    assert executor.queue_bound() == pytest.approx(-(625.0 - 2.25) / 210.0)
    stopped.position = np.array([45.0, 2 * W])  # bumper gap 40 m: room 0, the creep law alone
    executor.refresh(0.0)
    assert executor.queue_bound() == -5.0  # QUEUE_CREEP_GAIN (1.5 - 25), at the box's floor
    for speed in (0.0, 1.0, 1.5, 3.0):
        ego.speed = speed
        executor.refresh(0.0)
        assert executor.queue_bound() == pytest.approx(QUEUE_CREEP_GAIN * (1.5 - speed))
    # continuous across the queue gap's edge: just outside it, at the creep speed, the same 0
    stopped.position = np.array([45.01, 2 * W])
    ego.speed = 1.5
    executor.refresh(0.0)
    assert executor.queue_bound() == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="queue_creep_speed"):
        ExecutorSettings(queue_creep_speed=0.0)


def test_queue_creep_speed_keeps_a_pushing_ego_smooth_behind_a_stopped_car() -> None:
    """A module that asks for full throttle behind a stopped car: without the creep speed the bound
    lets go below 5 m/s and meets it at the box's floor above, over and over (17 m/s^3 over 0.5 s);
    with it the 0.5 s jerk stays below 2.5 m/s^3 and the ego creeps on at 1.5 m/s."""
    outcomes = {}
    for creep in (None, 1.5):
        road = _road()
        ego = _ego(road, 2, speed=10.0)
        stopped = _stopped(road, 2, 60.0)
        executor = _executor(road, ego, stationary_queue_gap=40.0, queue_creep_speed=creep)
        executor.phase = Phase.ADJUSTING
        applied, previous = [], 0.0
        for step in range(1, 150):
            a = executor.command(min(5.0, previous + 0.2), previous)  # the env's 2 m/s^3 rate limit
            applied.append(a)
            previous = a
            ego.act({"acceleration": a})
            road.act()
            road.step(0.1)
            executor.refresh(step * 0.1)
        gap = stopped.position[0] - ego.position[0] - 0.5 * (ego.LENGTH + stopped.LENGTH)
        jerk = max(abs(applied[i] - applied[i - 5]) / 0.5 for i in range(5, len(applied)))
        outcomes[creep] = (jerk, gap, ego.speed, ego.crashed)
    jerk, gap, speed, crashed = outcomes[None]
    assert jerk > 10.0 and not crashed  # the let-go and the step back to -5 m/s^2
    jerk, gap, speed, crashed = outcomes[1.5]
    assert jerk < 2.5 and not crashed and speed == pytest.approx(1.5, abs=0.1) and 15.0 < gap < 40.0


def test_can_plan_agrees_with_the_planner_on_the_slip_angle() -> None:
    road = _road()
    ego = _ego(road, 2, speed=1.1)
    executor = _executor(road, ego)
    ego.heading = 0.2  # v cos(h) = 1.078 >= min_lane_change_speed (1 m/s) ...
    ego.action = {"steering": 0.5, "acceleration": 0.0}  # ... but dx/dt = v cos(h + beta) = 0.93
    assert ego.speed * math.cos(ego.heading) > ego.min_lane_change_speed > ego.longitudinal_speed
    executor.refresh(0.0)
    assert not executor.can_plan()  # as the planner: it would refuse this start
    with pytest.raises(ValueError, match=r"cannot plan a lane change at longitudinal speed 0\.9"):
        ego.start_lane_change(lane(1))
    ego.action = {"steering": 0.0, "acceleration": 0.0}
    assert executor.can_plan() and ego.start_lane_change(lane(1)) is ego.reference


def _pulling_out(
    stopped_lane: int,
) -> tuple[PurePursuitEgo, IDMVehicle, LaneChangeExecutor, LaneChangeExecutor]:
    """An ego at 7 m/s executing its lane change from lane 2 to lane 1, a car stopped 12 m (bumper)
    ahead in ``stopped_lane``, and two executors on the scene: ``pull_out_gap`` 1 m, and off."""
    road = _road()
    ego = _ego(road, 2, speed=7.0)
    stopped = _stopped(road, stopped_lane, 17.0)
    on = _executor(road, ego, far_lane_caution=False, pull_out_gap=1.0)
    off = _executor(road, ego, far_lane_caution=False)
    ego.start_lane_change(lane(1))
    for executor in (on, off):
        executor.phase = Phase.EXECUTING
        executor.refresh(0.0)
    return ego, stopped, on, off


def test_pull_out_gap_keeps_the_ego_moving_past_a_stopped_car_in_the_lane_it_leaves() -> None:
    """``pull_out_gap``: while executing, towards a stopped car in the lane of origin, the IDM bound
    gives way to the envelope that stops the ego ``g`` behind it: ``(v_max - v)`` below
    ``v_max = sqrt(2 b (s - g))``, ``-v^2 / (2 (s - g))`` above, the box's floor inside ``g``; a
    moving car, another phase, the target lane and the key off keep the IDM bound."""
    from highway_lc_hrl.envs import LaneChangeEnv
    from highway_lc_hrl.safety.settings import GuardParameters

    ego, stopped, on, off = _pulling_out(2)  # stopped 12 m (bumper) ahead in the lane of origin
    road = ego.road
    idm = off.guard_bound()
    assert idm < 0.0  # IDM brakes the slow ego 12 m behind a stopped car
    b = GuardParameters().comfort_deceleration
    assert on.guard_bound() == pytest.approx(math.sqrt(2 * b * 11.0) - 7.0)  # free to move on
    ego.speed = 9.0  # faster than it could stop at g: the even deceleration that does
    plain = _executor(road, ego, far_lane_caution=False, pull_out_gap=1.0, rss=None)
    plain.phase = Phase.EXECUTING
    for executor in (on, off, plain):
        executor.refresh(0.1)
    assert plain.guard_bound() == pytest.approx(-81.0 / 22.0)
    assert on.guard_bound() == -5.0  # within RSS's safe distance: its proper response still acts
    stopped.position = np.array([5.9, 2 * W])  # 0.9 m bumper gap: inside g, the box's floor
    plain.refresh(0.2)
    assert plain.guard_bound() == -5.0
    stopped.position = np.array([17.0, 2 * W])
    ego.speed = 7.0
    stopped.speed = 10.0  # a moving car: the IDM bound
    for executor in (on, off):
        executor.refresh(0.3)
        executor.proper_response = False  # as update() does at every control step
    assert on.guard_bound() == pytest.approx(off.guard_bound())
    stopped.speed = 0.0
    for executor in (on, off):
        executor.phase = Phase.ADJUSTING  # no manoeuvre yet: the IDM bound
        executor.refresh(0.4)
        executor.proper_response = False
    assert on.guard_bound() == pytest.approx(off.guard_bound()) == pytest.approx(idm)
    with pytest.raises((ValueError, TypeError), match="pull_out_gap"):
        LaneChangeEnv(config={"pull_out_gap": 0.0})
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(ValueError, match="pull_out_gap must be > 0 m or None"):
            ExecutorSettings(pull_out_gap=bad)


def test_pull_out_gap_only_for_the_lane_being_left() -> None:
    _, _, on, off = _pulling_out(1)  # stopped in the target lane: the IDM bound still holds the ego back
    assert off.guard_bound() < 0.0 and on.guard_bound() == pytest.approx(off.guard_bound())


def _slow_start_behind_a_stopped_car(**kw: object) -> tuple[PurePursuitEgo, LaneChangeExecutor]:
    """An ego at 1.5 m/s, adjusting in lane 2, 15 m (bumper) behind a car stopped in its lane, the
    target lane 1 empty: the start of a lane change that has to pull out past the stopped car."""
    road = _road()
    ego = _ego(road, 2, speed=1.5)
    _stopped(road, 2, 20.0)
    executor = _executor(road, ego, far_lane_caution=False, **kw)
    executor.refresh(0.0)
    return ego, executor


def test_a_lane_change_pulling_out_past_a_stopped_car_follows_a_path_that_clears_it() -> None:
    """With ``pull_out_gap`` g, a lane change started behind a stopped car in the lane of origin
    follows the quintic fixed in x of length ``(gap - g) / tau_d`` (capped by the comfort plan or
    the design floor), which has moved the ego the two half widths plus the margin beside the car
    before its bumper reaches the car less g; re-timed only to a slower speed (compressed in x, never
    stretched); without the key, or with the stopped
    car in the target lane, the comfort policy's re-timed plan."""
    from highway_lc_hrl.control.quintic import rest_to_rest_progress_time
    from highway_lc_hrl.safety.settings import PULL_OUT_LATERAL_MARGIN

    ego, on = _slow_start_behind_a_stopped_car(pull_out_gap=1.0)
    needed = 2.0 + PULL_OUT_LATERAL_MARGIN  # two half widths of 2 m wide cars, side by side now
    length = on.pull_out_path_length()
    x_clear = 15.0 - 1.0  # the ego's centre travel when its bumper is g behind the car
    assert length == pytest.approx(x_clear / rest_to_rest_progress_time(needed / W))
    assert ego.fixed_path_speed(lane(1), length) > 1.5 and on.start_refusal() is None
    on.update(0)
    assert on.phase == Phase.EXECUTING and ego.path_fixed
    reference = ego.reference
    assert reference is not None and reference.end_x - reference.start_x == pytest.approx(length)
    assert abs(reference.y_at_x(ego.position[0] + x_clear) - 2 * W) == pytest.approx(needed, abs=1e-6)
    assert on.pull_out_floor() == pytest.approx(0.5)  # creeping on at 1.5 m/s: at least 0.5 m/s^2
    ego.speed = 1.8
    on.refresh(0.1)
    assert on.pull_out_floor() == pytest.approx(0.2)
    ego.speed = 2.5
    on.refresh(0.2)
    assert on.pull_out_floor() is None
    ego.speed = 3.0  # speeding up does not re-time a fixed path
    assert not ego.retime_reference() and ego.reference is reference
    ego.speed = 1.2  # slowing down does: the rest of the path, compressed in x, still fixed
    assert ego.retime_reference() and ego.path_fixed
    slower = ego.reference
    assert slower is not None and slower.end_x < reference.end_x
    assert slower.y_at_x(ego.position[0] + 0.5 * x_clear) <= reference.y_at_x(ego.position[0] + 0.5 * x_clear)
    ego, off = _slow_start_behind_a_stopped_car()
    assert off.pull_out_path_length() is None
    off.update(0)
    assert off.phase == Phase.EXECUTING and not ego.path_fixed and off.pull_out_floor() is None
    assert ego.manoeuvre_duration == pytest.approx(10.0)  # the design floor's long slow start
    road = _road()
    ego = _ego(road, 2, speed=1.5)
    _stopped(road, 1, 20.0)  # stopped in the target lane: not one to pull out past
    elsewhere = _executor(road, ego, far_lane_caution=False, pull_out_gap=1.0)
    elsewhere.refresh(0.0)
    assert elsewhere.pull_out_path_length() is None


def test_the_start_waits_while_the_ego_is_too_fast_for_the_path_past_a_stopped_car() -> None:
    """``stopped-car``: the start rule refuses while the path that clears the stopped car is too
    short for the ego's speed (``fixed_path_speed``), and admits it once the ego is slower; within
    ``g`` of the car the path has no room (the leader rule refuses first there)."""
    road = _road()
    ego = _ego(road, 2, speed=30.0)
    stopped = _stopped(road, 2, 80.0)  # 75 m (bumper) ahead: a path too short for 30 m/s
    executor = _executor(road, ego, far_lane_caution=False, pull_out_gap=1.0)
    executor.refresh(0.0)
    length = executor.pull_out_path_length()
    assert length is not None and ego.fixed_path_speed(lane(1), length) < 30.0
    assert executor.start_refusal() == "stopped-car"
    executor.update(0)
    assert executor.phase == Phase.ADJUSTING
    ego.speed = 10.0
    executor.refresh(0.1)
    slower = executor.pull_out_path_length()
    assert slower is not None and ego.fixed_path_speed(lane(1), slower) > 10.0
    assert executor.start_refusal() is None
    stopped.position = np.array([5.8, 2 * W])  # 0.8 m bumper gap: within g
    executor.refresh(0.2)
    assert executor.pull_out_path_length() == 0.0 and executor.start_refusal() is not None


def test_fixed_path_and_progress_time_check_their_input() -> None:
    from highway_lc_hrl.control.quintic import rest_to_rest_progress_time

    assert rest_to_rest_progress_time(0.5) == pytest.approx(0.5)
    tau = rest_to_rest_progress_time(0.2)
    assert tau**3 * (10 - 15 * tau + 6 * tau**2) == pytest.approx(0.2)
    for bad in (-0.1, 1.1, math.nan):
        with pytest.raises(ValueError, match="fraction must be in"):
            rest_to_rest_progress_time(bad)
    ego = _ego(_road(), 2, speed=5.0)
    for bad in (0.0, -3.0, math.inf):
        with pytest.raises(ValueError, match="path_length"):
            ego.start_lane_change(lane(1), path_length=bad)
    assert ego.lane_change_state == "idle" and not ego.path_fixed


@pytest.mark.parametrize("fixed_path", [True, False])
def test_a_slow_start_behind_a_stopped_car_completes_on_the_path_that_clears_it(
    fixed_path: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Driven with a module-like +2 m/s^2 command, the slow start 15 m behind a stopped car clears it
    and completes within 10 s on the fixed path (in 6.0 s); on the comfort policy's plan (the floor's
    10 s, re-timed as the ego speeds up) the ego reaches the car half out of its lane, the pull-out
    bound holds it there, and it creeps on at walking pace (26 s, longer than most episodes have)."""
    if not fixed_path:
        monkeypatch.setattr(LaneChangeExecutor, "pull_out_path_length", lambda self: None)
    ego, executor = _slow_start_behind_a_stopped_car(pull_out_gap=1.0)
    road = ego.road
    for step in range(1, 101):
        _step(road, executor, step, acceleration=2.0)
        if executor.phase == Phase.COMPLETED or ego.crashed:
            break
    assert not ego.crashed
    assert (executor.phase == Phase.COMPLETED) is fixed_path


@pytest.mark.parametrize("floor", [True, False])
def test_a_module_braking_for_the_stopped_car_does_not_stop_the_ego_on_its_path(
    floor: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """On the path past a stopped car the executor's command floor (``pull_out_floor``, applied as
    the env applies ``command_floor``) keeps the ego creeping on when its module brakes (-3 m/s^2
    once the lane change runs): it completes; without the floor it comes to rest beside the car,
    half out of its lane, and stays there."""
    if not floor:
        monkeypatch.setattr(LaneChangeExecutor, "pull_out_floor", lambda self: None)
    ego, executor = _slow_start_behind_a_stopped_car(pull_out_gap=1.0)
    road = ego.road
    for step in range(1, 301):
        command = 2.0 if executor.phase == Phase.ADJUSTING else -3.0
        lowest = executor.command_floor()
        _step(road, executor, step, acceleration=command if lowest is None else max(command, lowest))
        if executor.phase == Phase.COMPLETED or ego.crashed:
            break
    assert not ego.crashed
    assert (executor.phase == Phase.COMPLETED) is floor
