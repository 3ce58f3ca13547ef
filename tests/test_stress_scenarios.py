"""Stress scenarios: each is an env config whose scripted behaviour really happens, seeded."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from highway_lc_hrl.envs import SCENARIOS, GapAdjustmentEnv, LaneChangeEnv, scenario_config
from highway_lc_hrl.envs.scenario import CUT_IN

ZERO = np.array([0.0], dtype=np.float32)


#: The decision "the gap beside, now" of the default (gaps) decision space.
NOW = 2


def _act(decision: int, a: float = 0.0) -> dict:
    return {"decision": decision, "acceleration": np.array([a], dtype=np.float32)}


def test_every_named_scenario_builds_and_steps() -> None:
    for name in SCENARIOS:
        env = LaneChangeEnv(config=scenario_config(name))
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        env.step(_act(0))
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario_config("rainy")
    with pytest.raises(ValueError, match="sensor-noise"):
        scenario_config("dense", noise_std=0.1)


@pytest.mark.parametrize("fast", [True, False])
def test_a_scripted_brake_stops_at_a_standstill_and_never_reverses(fast: bool) -> None:
    """15 m/s^2 from about 21-38 m/s for up to 10 s: the stop check runs per control step, the
    brake itself ends at speed 0 within the frame (it went to -0.66 m/s at 20 m/s^2 before)."""
    config = {
        "leader_brake": {"deceleration": 15.0, "time_range": [0.0, 0.0], "duration": 10.0},
        "vehicles_count": 3,
        "simulation_frequency": 20,
        "fast_simulation": fast,
    }
    env = LaneChangeEnv(config=config)
    for seed in range(3):
        env.reset(seed=seed)
        leader = env.leader
        speeds = []
        for _ in range(40):
            env.step(_act(0, -5.0))
            speeds.append(float(leader.speed))
        assert min(speeds) >= 0.0 and min(speeds) < 1.0  # it stopped (then IDM drives it again)


def test_leader_hard_brake_decelerates_at_six() -> None:
    config = {
        "leader_brake": {"deceleration": 6.0, "time_range": [1.0, 1.0], "duration": 2.0},
        "vehicles_count": 3,
    }
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    leader = env.leader
    speeds = []
    for _ in range(40):
        env.step(_act(0, -5.0))
        speeds.append(float(leader.speed))
    accelerations = np.diff(speeds) / 0.1
    # braking from t = 1 s to t = 3 s at exactly -6 m/s^2 (one control step of latency), IDM afterwards
    assert np.allclose(accelerations[10:29], -6.0)
    assert accelerations[5] > -6.0 and accelerations[35] > -6.0
    assert env.events.state["leader_brake"]["state"] == "done"


#: A free, wide gap beside the ego, everyone at 25 m/s: the lane change starts at once.
FREE_WIDE_GAP: dict[str, Any] = {
    "vehicles_count": 3,
    "initial_condition": {
        "gap_length": 120.0,
        "gap_offset": 0.0,
        "ego_speed": 25.0,
        "target_leader_speed": 25.0,
        "target_follower_speed": 25.0,
        "leader_distance": 150.0,
        "leader_speed": 25.0,
    },
}


def test_gap_closing_follower_accelerates_during_execution() -> None:
    config = {**FREE_WIDE_GAP, "gap_closing": {"acceleration": 2.5}, "abort_unsafe_lane_change": False}
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    follower = env.target_follower
    env.step(_act(NOW))
    assert env.phase == "executing"
    env.step(_act(NOW))
    assert follower.acceleration_override == 2.5
    v0 = float(follower.speed)
    env.step(_act(NOW))
    assert float(follower.speed) - v0 == pytest.approx(0.25, abs=1e-6)
    for _ in range(80):
        _, _, terminated, _, _ = env.step(_act(NOW))
        if terminated:
            break
    assert follower.acceleration_override is None


def test_cut_in_vehicle_moves_into_the_target_lane() -> None:
    config = {**scenario_config("cut-in"), "cut_in": {"time_range": [1.0, 1.0], "offset_range": [0.0, 0.0]}}
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    intruder = env.roles[CUT_IN]
    assert intruder.lane_index[2] == 0
    for _ in range(60):
        env.step(_act(0))
    assert intruder.lane_index == env.target_lane_index


def test_cut_in_waits_until_its_merge_is_clear_of_the_target_lane() -> None:
    """The cut-in car merges only between target-lane cars it keeps the scripted merge headway to
    (0.5 s, plus 2 s of closing speed, ahead and behind); beside the target leader it waits."""
    from highway_lc_hrl.envs.events import merge_gap_is_clear
    from highway_lc_hrl.safety.corridor import TrackedVehicle

    def state(s: float, v: float = 20.0) -> TrackedVehicle:
        return TrackedVehicle(object(), s, 0.0, v, 0.0, 5.0, 2.0, frozenset({1}), False)

    candidate = state(0.0)
    assert merge_gap_is_clear(candidate, [])
    assert merge_gap_is_clear(candidate, [state(15.0), state(-15.0)])  # 10 m bumper gaps = 0.5 s
    assert not merge_gap_is_clear(candidate, [state(14.9)])
    assert not merge_gap_is_clear(candidate, [state(-14.9)])
    assert not merge_gap_is_clear(candidate, [state(2.0)])  # alongside
    assert not merge_gap_is_clear(state(0.0, 25.0), [state(25.0)])  # closing at 5 m/s: 22.5 m needed
    assert merge_gap_is_clear(state(0.0, 25.0), [state(27.5)])
    assert not merge_gap_is_clear(candidate, [state(-25.0, 25.0)])  # the car behind closes in

    # in the env, the cut-in car beside the target leader: it has not moved after its time
    gap = 40.0
    config = {
        **scenario_config("cut-in"),
        "cut_in": {"time_range": [1.0, 1.0], "offset_range": [gap / 2, gap / 2]},
    }
    config["initial_condition"] = {"gap_length": gap}
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    intruder = env.roles[CUT_IN]
    far_lane = intruder.lane_index
    for _ in range(15):
        env.step(_act(0))
    assert env.events.state["cut_in"]["state"] == "pending"
    assert intruder.target_lane_index == far_lane


def test_sensor_noise_is_seeded_and_only_in_the_observation() -> None:
    def run(seed: int) -> tuple[np.ndarray, float]:
        env = LaneChangeEnv(config=scenario_config("sensor-noise"))
        obs, _ = env.reset(seed=seed)
        clean = env.observation_type.values(env.measurements)
        return obs, clean[0]

    a, clean_a = run(3)
    b, _ = run(3)
    c, _ = run(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    env = LaneChangeEnv(config=scenario_config("sensor-noise"))
    obs, _ = env.reset(seed=3)
    p = env.config["observation"]["perception_distance"]
    assert obs[0] * p != pytest.approx(clean_a, abs=1e-3)  # noisy
    assert env.measurements.dx_leader == pytest.approx(clean_a)  # the truth is untouched


def _executing(**config: object) -> LaneChangeEnv:
    env = LaneChangeEnv(config={**FREE_WIDE_GAP, **config})
    env.reset(seed=0)
    env.step(_act(NOW))
    env.step(_act(NOW))
    assert env.phase == "executing"
    return env


def test_decision_zero_withdraws_a_lane_change_before_the_lane_line() -> None:
    env = _executing(withdraw_on_decision=True)
    _, _, _, _, info = env.step(_act(0))
    assert info["lane_change_phase"] == "aborting" and info["lane_change_abort_reasons"] == ["withdrawn"]
    for _ in range(80):
        _, _, _, _, info = env.step(_act(0))
    assert info["lane_change_phase"] == "following" and info["lane_index"] == env.ego_lane_index

    # once across the lane line the manoeuvre is committed
    env.reset(seed=0)
    for _ in range(60):
        _, _, terminated, _, info = env.step(
            _act(NOW if env.phase != "executing" or not env.executor.crossed_into_target_lane() else 0)
        )
        if terminated:
            break
    assert info["lane_change_completed"] and info["lane_change_aborts"] == 0


def test_decision_zero_does_not_withdraw_by_default() -> None:
    """Without withdraw_on_decision only the safety rules abort: a 0 while executing changes nothing."""
    env = _executing()
    for _ in range(80):
        _, _, terminated, _, info = env.step(_act(0))
        if terminated:
            break
    assert info["lane_change_completed"] and info["lane_change_aborts"] == 0


def test_no_lane_change_planned_at_standstill() -> None:
    env = GapAdjustmentEnv(
        config={
            "vehicles_count": 3,
            "initial_condition": {
                "ego_speed": 10.0,
                "leader_speed": 10.0,
                "leader_distance": 150.0,
                "target_leader_speed": 10.0,
                "target_follower_speed": 10.0,
                "gap_length": 50.0,
                "gap_offset": -40.0,
            },
        }
    )
    env.reset(seed=0)
    for _ in range(40):  # brake to a stop: the ego must not reverse, and nothing may raise
        *_, info = env.step(np.array([-5.0], dtype=np.float32))
        assert env.vehicle.speed >= -0.5
    assert not info["lane_change_started"]


#: The free, wide gap with the leader 80 m ahead, the ego adjusting to the gap beside.
SAFE_GAP = {
    **FREE_WIDE_GAP,
    "initial_gap": "beside",
    "initial_condition": {**FREE_WIDE_GAP["initial_condition"], "leader_distance": 80.0},
}


def test_cut_in_comes_from_either_side_with_mirrored_lanes() -> None:
    env = LaneChangeEnv(config=scenario_config("cut-in"))
    sides = set()
    for seed in range(20):
        env.reset(seed=seed)
        ego_lane = env.ego_lane_index[2]
        intruder = env.roles[CUT_IN]
        assert env.target_lane_index[2] == 1 and ego_lane in (0, 2)
        assert intruder.lane_index[2] == 2 - ego_lane  # the lane beyond the target lane
        sides.add(ego_lane)
    assert sides == {0, 2}
    with pytest.raises(ValueError, match="mirror_lanes"):
        LaneChangeEnv(config={"mirror_lanes": True})  # two lanes: no other side


def test_stalled_vehicle_is_a_stopped_car_ahead_that_the_ego_sees_as_its_leader() -> None:
    env = LaneChangeEnv(config={"stalled_vehicle": {"distance_range": [200.0, 200.0]}, "vehicles_count": 3})
    env.reset(seed=0)
    stalled = env.roles["stalled"]
    assert stalled in env.road.objects and stalled.speed == 0.0
    assert env.measurements.dx_leader == pytest.approx(200.0) and env.measurements.v_leader == 0.0
    for _ in range(20):
        env.step(_act(0, 0.0))
    assert stalled.speed == 0.0 and stalled.position[0] == pytest.approx(200.0)


def test_execution_brake_starts_after_the_lane_change_starts() -> None:
    config = {
        **SAFE_GAP,
        "execution_brake": {"deceleration": 6.0, "duration": 2.0, "delay_range": [0.5, 0.5]},
    }
    env = GapAdjustmentEnv(config=config)
    env.reset(seed=0)
    leader = env.leader
    env.step(ZERO)
    assert env.phase == "executing" and env.lane_change_start_step == 1
    assert env.events.state["execution_brake"]["time"] == pytest.approx(0.6)
    states = []
    for _ in range(8):
        env.step(ZERO)
        states.append((round(env.time, 1), leader.acceleration_override))
    assert states[3] == (0.5, None) and states[4] == (0.6, -6.0)


def test_aggressive_follower_closes_in_once_the_ego_adjusts() -> None:
    config = {**SAFE_GAP, "aggressive_follower": {"acceleration": 2.0, "time_headway": 0.5}}
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    follower = env.target_follower
    env.step(_act(0))
    assert follower.acceleration_override is None  # not adjusting yet
    env.step(_act(NOW))
    assert follower.acceleration_override == 2.0 and follower.TIME_WANTED == 0.5
    assert type(follower).TIME_WANTED == 1.5  # the class is untouched


def test_cut_in_front_moves_a_target_lane_car_into_the_ego_lane_ahead() -> None:
    config = {**SAFE_GAP, "cut_in_front": {"time_range": [0.0, 0.0], "distance_range": [10.0, 80.0]}}
    env = LaneChangeEnv(config=config)
    env.reset(seed=0)
    leader = env.target_leader  # 60 m ahead in the target lane
    assert env.roles.get("cut_in_front") is leader
    assert leader.target_lane_index == env.ego_lane_index
    for _ in range(40):
        env.step(_act(0))
    assert leader.lane_index == env.ego_lane_index
    assert env.measurements.dx_leader == pytest.approx(leader.position[0] - env.vehicle.position[0])


def test_cut_in_front_merges_only_where_the_ego_lane_is_clear() -> None:
    """The event never sends a target-lane car into the ego's leader (report seed 1000169 of
    ``mixed`` did before): a car with an ego-lane vehicle between it and the ego, or one too close
    ahead of it, is not a candidate."""
    from highway_lc_hrl.envs.events import merge_is_clear
    from highway_lc_hrl.safety.corridor import TrackedVehicle

    def state(s: float, v: float = 20.0) -> TrackedVehicle:
        return TrackedVehicle(object(), s, 0.0, v, 0.0, 5.0, 2.0, frozenset({1}), False)

    candidate = state(30.0)
    assert merge_is_clear(candidate, [], 0.0)
    assert merge_is_clear(candidate, [state(30.0 + 5.0 + 10.0)], 0.0)  # bumper gap 10 m = 0.5 s
    assert not merge_is_clear(candidate, [state(30.0 + 5.0 + 9.9)], 0.0)
    # closing at 5 m/s on the car ahead: 10 m + 2 s x 5 m/s
    assert merge_is_clear(candidate, [state(30.0 + 5.0 + 20.0, 15.0)], 0.0)
    assert not merge_is_clear(candidate, [state(30.0 + 5.0 + 19.9, 15.0)], 0.0)
    assert not merge_is_clear(candidate, [state(17.0)], 0.0)  # the ego's leader is in between
    assert merge_is_clear(candidate, [state(-20.0)], 0.0)  # behind the ego: not in the way

    # in the env: the ego's leader 20 m ahead, the target leader 30 m ahead: no cut-in behind the
    # leader; with the leader 80 m ahead the same car cuts in
    for leader_distance, expected in ((20.0, False), (80.0, True)):
        config = {
            **SAFE_GAP,
            "cut_in_front": {"time_range": [0.0, 0.0], "distance_range": [10.0, 80.0]},
            "initial_condition": {
                **SAFE_GAP["initial_condition"],
                "gap_length": 60.0,
                "leader_distance": leader_distance,
            },
        }
        env = LaneChangeEnv(config=config)
        env.reset(seed=0)
        target_leader = env.target_leader
        assert target_leader.position[0] - env.vehicle.position[0] == pytest.approx(30.0, abs=1.0)
        for _ in range(3):
            env.step(_act(0))
        assert (env.roles.get("cut_in_front") is target_leader) is expected


def test_mixed_draws_one_or_two_events_per_episode() -> None:
    env = LaneChangeEnv(config=scenario_config("mixed"))
    drawn = []
    for seed in range(30):
        env.reset(seed=seed)
        drawn.append(tuple(sorted(env.events.state)))
    assert {len(d) for d in drawn} == {1, 2}
    assert len(set(drawn)) >= 6  # many different combinations
    env.reset(seed=3)
    first = tuple(sorted(env.events.state))
    env.reset(seed=3)
    assert tuple(sorted(env.events.state)) == first  # seeded


def _traffic_lane_changes(config: dict, seeds: int = 3, steps: int = 150) -> int:
    """How many times a traffic vehicle's lane changed over ``steps`` control steps of ``seeds``
    episodes, the ego keeping its lane."""
    env = LaneChangeEnv(config=config)
    changes = 0
    for seed in range(seeds):
        env.reset(seed=seed)
        lanes = {id(v): v.lane_index[2] for v in env.road.vehicles if v is not env.vehicle}
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(_act(0))
            for v in env.road.vehicles:
                if id(v) in lanes and v.lane_index[2] != lanes[id(v)]:
                    changes += 1
                    lanes[id(v)] = v.lane_index[2]
            if terminated or truncated:
                break
    return changes


def test_lane_changing_traffic_changes_lanes_and_the_key_needs_a_class_that_can() -> None:
    """``lane-changing-traffic``: highway-env's IDMVehicle with ``traffic_lane_changes`` moves
    between lanes by MOBIL; the same class
    without the key keeps its lane, as every vehicle of the other scenarios; a lane-keeping class
    with the key, or a key that is not a bool, is refused naming it."""
    config = scenario_config("lane-changing-traffic")
    assert config["traffic_lane_changes"] is True
    assert _traffic_lane_changes(config) > 0
    assert _traffic_lane_changes({**config, "traffic_lane_changes": False}) == 0
    with pytest.raises(ValueError, match="traffic_lane_changes"):
        LaneChangeEnv(config={"traffic_lane_changes": True})  # LaneKeepingIDMVehicle, the default
    with pytest.raises((ValueError, TypeError), match="traffic_lane_changes"):
        LaneChangeEnv(config={**config, "traffic_lane_changes": "yes"})
