"""The baselines in their layers: the egos' manoeuvre state, the action types, the registration of
the new and the legacy ids, the config table, the critical gaps by hand. (Episodes, metrics and the
CLI of the baselines are in test_evaluate.py.)"""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from highway_env.road.road import Road

import highway_lc_hrl
from highway_lc_hrl import baselines as legacy
from highway_lc_hrl.envs.action import MetaAction, NoAction, parse_acceleration, parse_decision
from highway_lc_hrl.envs.baselines import FlatLaneChangeEnv, IDMMobilLaneChangeEnv
from highway_lc_hrl.envs.config import FLAT_LANE_CHANGE_KEYS, default_config, flat_lane_change_config
from highway_lc_hrl.envs.gap_acceptance import (
    GapAcceptancePolicy,
    critical_gap,
    critical_lag_gap,
    critical_lead_gap,
)
from highway_lc_hrl.road import straight_road_network
from highway_lc_hrl.vehicle import LaneChangeState, ManoeuvreState, MetaActionEgo, PurePursuitEgo, TrackedEgo

LANE_1 = ("0", "1", 1)  # the ego's lane (lane 0 is the leftmost)
LANE_0 = ("0", "1", 0)


def _meta_ego(**kwargs: object) -> MetaActionEgo:
    road = Road(straight_road_network(2, 3.75, 1000.0, speed_limit=40.0))
    lane = road.network.get_lane(LANE_1)
    ego = MetaActionEgo(
        road,
        lane.position(50.0, 0.0),
        speed=25.0,
        target_lane_index=LANE_1,
        target_speeds=[20.0, 25.0, 30.0],
        **kwargs,  # type: ignore[arg-type]
    )
    road.vehicles.append(ego)
    return ego


def _drive(ego: MetaActionEgo, frames: int, dt: float = 0.1) -> list[str]:
    states = []
    for _ in range(frames):
        ego.act()
        ego.step(dt)
        states.append(ego.lane_change_state)
    return states


# ============================================================================ manoeuvre state


def test_both_egos_share_one_manoeuvre_state() -> None:
    assert issubclass(PurePursuitEgo, ManoeuvreState) and issubclass(TrackedEgo, ManoeuvreState)
    for name in ("lane_change_state", "lane_change_active", "begin_manoeuvre", "settle_manoeuvre"):
        assert getattr(PurePursuitEgo, name) is getattr(ManoeuvreState, name)
        assert getattr(MetaActionEgo, name) is getattr(ManoeuvreState, name)


def test_manoeuvre_state_transitions() -> None:
    state = ManoeuvreState()
    state.init_manoeuvre_state()
    assert state.lane_change_state == "idle" and not state.lane_change_active
    state.time = 1.5
    state.begin_manoeuvre(LANE_1, LANE_0)
    assert state.lane_change_state == LaneChangeState.ACTIVE and state.lane_change_active
    assert (state.origin_lane_index, state.requested_lane_index) == (LANE_1, LANE_0)
    assert (state.lane_change_start_time, state.lane_change_end_time) == (1.5, None)
    state.begin_abort()
    assert state.lane_change_state == "aborting" and state.lane_change_active
    state.time = 3.0
    state.settle_manoeuvre()
    assert state.lane_change_aborted and not state.lane_change_completed
    assert state.lane_change_end_time == 3.0
    state.begin_manoeuvre(LANE_1, LANE_0)
    state.time = 5.0
    state.settle_manoeuvre()
    assert state.lane_change_completed and (state.lane_change_start_time, state.lane_change_end_time) == (
        3.0,
        5.0,
    )


def test_meta_action_ego_tracks_a_lane_change_to_settle() -> None:
    ego = _meta_ego(telemetry=True)
    assert ego.lane_change_state == "idle" and ego.kept_lane_index == LANE_1
    _drive(ego, 3)
    ego.act("LANE_LEFT")
    ego.step(0.1)
    assert ego.lane_change_state == "active"
    assert (ego.origin_lane_index, ego.requested_lane_index) == (LANE_1, LANE_0)
    assert ego.lane_change_start_time == pytest.approx(0.3)
    states = _drive(ego, 60)
    assert "completed" in states and ego.lane_change_completed
    assert ego.kept_lane_index == LANE_0 and ego.aborts == 0
    lane = ego.road.network.get_lane(LANE_0)
    assert abs(lane.local_coordinates(ego.position)[1]) <= 0.05  # the settle rule
    assert ego.lane_change_end_time is not None and ego.lane_change_end_time > ego.lane_change_start_time
    assert ego.telemetry is not None and len(ego.telemetry) == 64  # one record per frame


def test_meta_action_ego_counts_a_withdrawn_lane_change_as_an_abort() -> None:
    ego = _meta_ego()
    ego.act("LANE_LEFT")
    _drive(ego, 3)
    assert ego.lane_change_state == "active"
    ego.act("LANE_RIGHT")  # back to the lane of origin before settling
    ego.step(0.1)
    assert ego.lane_change_state == "aborting" and ego.aborts == 1
    states = _drive(ego, 60)
    assert states[-1] == "aborted" and ego.kept_lane_index == LANE_1


def test_tracked_ego_saturates_the_command() -> None:
    ego = _meta_ego(acceleration_range=[-1.0, 0.5])
    ego.act("FASTER")  # 25 -> 30 m/s: highway-env's controller asks for more than 0.5 m/s^2
    assert ego.action["acceleration"] == 0.5 and ego.acceleration_command == 0.5


# ============================================================================ action types


def test_parse_functions() -> None:
    assert parse_decision(np.int64(1)) == 1 and parse_decision(np.array([0])) == 0
    for bad in (2, 0.5, "1", np.array([0, 1])):
        with pytest.raises(ValueError):
            parse_decision(bad)
    assert parse_acceleration(np.array([0.25], dtype=np.float32), -5.0, 5.0) == 0.25
    assert parse_acceleration(np.float32(5.0000001), -5.0, 5.0) == 5.0  # float32 rounding of the bound
    with pytest.raises(ValueError, match="outside acceleration_range"):
        parse_acceleration(5.1, -5.0, 5.0)


def test_baseline_action_types() -> None:
    flat = FlatLaneChangeEnv()
    flat.reset(seed=0)
    assert isinstance(flat.action_type, MetaAction) and flat.action_space == gym.spaces.Discrete(5)
    assert [flat.action_type.meta_action(i) for i in range(5)] == [
        "LANE_LEFT",
        "IDLE",
        "LANE_RIGHT",
        "FASTER",
        "SLOWER",
    ]
    with pytest.raises(ValueError):
        flat.action_type.meta_action(5)
    mobil = IDMMobilLaneChangeEnv()
    mobil.reset(seed=0)
    assert isinstance(mobil.action_type, NoAction)
    assert mobil.action_type.parse(0) == (None, None)
    with pytest.raises(ValueError, match="only action is 0"):
        mobil.step(1)


# ============================================================================ registration and config


@pytest.mark.parametrize(
    ("env_id", "cls"),
    [("idm-mobil-lane-change-v0", IDMMobilLaneChangeEnv), ("flat-lane-change-v0", FlatLaneChangeEnv)],
)
def test_new_and_legacy_ids_make_the_same_env(env_id: str, cls: type) -> None:
    assert env_id in highway_lc_hrl.BASELINE_ENV_IDS and env_id not in highway_lc_hrl.ENV_IDS
    for prefix in ("highway_lc_hrl", "highway_lc_hrl.baselines"):
        env = gym.make(f"{prefix}:{env_id}")
        assert type(env.unwrapped) is cls
        env.close()
    before = gym.spec(env_id)
    legacy.register_baseline_envs()
    highway_lc_hrl.register_envs()
    assert gym.spec(env_id) == before


def test_legacy_module_reexports_the_moved_names() -> None:
    assert legacy.FlatLaneChangeEnv is FlatLaneChangeEnv and legacy.GapAcceptancePolicy is GapAcceptancePolicy
    assert legacy.critical_lead_gap is critical_lead_gap and legacy.FLAT_KEYS is FLAT_LANE_CHANGE_KEYS
    assert legacy.MetaActionEgo is MetaActionEgo


def test_legacy_id_in_a_fresh_interpreter() -> None:
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('highway_lc_hrl.baselines:flat-lane-change-v0')\n"
        "env.reset(seed=0)\n"
        "print(type(env.unwrapped).__module__)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "highway_lc_hrl.envs.baselines"


def test_flat_keys_are_in_the_config_table_and_only_in_the_flat_env() -> None:
    assert set(FLAT_LANE_CHANGE_KEYS) == {"target_lane_reward", "time_penalty", "target_speeds"}
    assert not set(FLAT_LANE_CHANGE_KEYS) & set(default_config())
    config = flat_lane_change_config()
    assert config["target_speeds"] == FLAT_LANE_CHANGE_KEYS["target_speeds"]
    assert config["target_speeds"] is not FLAT_LANE_CHANGE_KEYS["target_speeds"]  # a fresh copy
    assert FlatLaneChangeEnv().config["time_penalty"] == 0.2
    with pytest.raises(ValueError, match="unknown config key 'time_penalty'"):
        gym.make("highway_lc_hrl:lane-change-v0", config={"time_penalty": 1.0})
    with pytest.raises(ValueError, match="target_lane_reward"):
        FlatLaneChangeEnv(config={"target_lane_reward": float("nan")})
    env = FlatLaneChangeEnv()
    before = {k: env.config[k] for k in ("duration", "target_speeds")}
    with pytest.raises(ValueError, match="target_speeds"):
        env.configure({"duration": 5.0, "target_speeds": [30.0, 20.0]})
    assert {k: env.config[k] for k in before} == before and env.pending_config is None  # nothing changed


# ============================================================================ critical gaps by hand


def test_critical_gaps_by_hand() -> None:
    # s0 + T v_ego + (v_ego - v_lead)^2 / (2 b) = 2 + 30 + 10^2 / 8 = 44.5
    assert critical_lead_gap(30.0, 20.0, 1.0, 2.0, 4.0) == pytest.approx(44.5)
    assert critical_lead_gap(30.0, 35.0, 1.0, 2.0, 4.0) == pytest.approx(32.0)  # leader pulls away
    # s0 + T v_lag + (v_lag - v_ego)^2 / (2 b) = 2 + 1.5 * 28 + 8^2 / 8 = 52
    assert critical_lag_gap(20.0, 28.0, 1.5, 2.0, 4.0) == pytest.approx(52.0)
    assert critical_lag_gap(30.0, 20.0, 1.5, 2.0, 4.0) == pytest.approx(32.0)  # follower drops back
    # No time gap, no jam distance: the braking term alone, 6^2 / (2 * 3) = 6.
    assert critical_lead_gap(26.0, 20.0, 0.0, 0.0, 3.0) == pytest.approx(6.0)
    # Lead and lag are the one rule with the roles swapped (rear vehicle first).
    assert critical_gap(28.0, 20.0, 1.5, 2.0, 4.0) == critical_lag_gap(20.0, 28.0, 1.5, 2.0, 4.0)
    assert critical_gap(30.0, 20.0, 1.0, 2.0, 4.0) == critical_lead_gap(30.0, 20.0, 1.0, 2.0, 4.0)
