"""The SUMO co-simulation (``sumo-lane-change-v0``): frames, scene, episode, crash, observation, events.

The frame and config tests need no SUMO; the others need the extra ``sumo`` (``make test`` installs
it) and are skipped, with the install command, where it is missing.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest

import highway_lc_hrl  # noqa: F401
from highway_lc_hrl.envs.scenarios import scenario_config
from highway_lc_hrl.sumo.bridge import sumo_available
from highway_lc_hrl.sumo.network import FrameMap, rounded_extent
from highway_lc_hrl.sumo.traffic import SUMO_DEFAULTS, validate_sumo_config

needs_sumo = pytest.mark.skipif(
    not sumo_available(), reason="SUMO not installed: pip install 'highway-lc-hrl[sumo]'"
)


# ---------------------------------------------------------------------- frames and config (no SUMO)
@pytest.mark.parametrize("heading", [0.0, 0.05, -0.2, 1.0])
def test_frame_map_round_trip_and_front_bumper(heading: float) -> None:
    frame = FrameMap(lanes_count=3, lane_width=3.75, x_start=-500.0)
    fx, fy, angle = frame.to_sumo(12.0, 3.75, heading, 5.0)
    assert fx == pytest.approx(12.0 + 2.5 * math.cos(heading))
    # our y points right (down), SUMO's up; lane 1 of 3 is SUMO's lane 1, centred at -w/2 - w
    assert fy == pytest.approx(-1.875 - 3.75 - 2.5 * math.sin(heading))
    assert angle == pytest.approx(90.0 + math.degrees(heading))
    x, y, back = frame.from_sumo(fx, fy, angle, 5.0)
    assert (x, y, back) == pytest.approx((12.0, 3.75, heading))


def test_frame_map_lanes_and_depart_position() -> None:
    frame = FrameMap(lanes_count=3, lane_width=3.5, x_start=-200.0)
    assert [frame.sumo_lane(k) for k in range(3)] == [2, 1, 0]  # our lane 0 is the leftmost
    assert [frame.our_lane(frame.sumo_lane(k)) for k in range(3)] == [0, 1, 2]
    assert frame.depart_position(0.0, 5.0) == pytest.approx(202.5)
    with pytest.raises(ValueError, match="lane 3 is not on a road of 3 lanes"):
        frame.sumo_lane(3)
    assert rounded_extent(-301.0, 2049.0) == (-500.0, 2500.0)


@pytest.mark.parametrize(
    ("update", "message"),
    [
        ({"car_following": "Wiedemann"}, r"sumo.car_following' must be one of \('IDM', 'Krauss'\)"),
        ({"lane_changing": "SL2015"}, r"sumo.lane_changing' must be one of \('keep', 'LC2013'\)"),
        ({"lane_change_duration": -1.0}, r"sumo.lane_change_duration' must be in \[0, 20\] s"),
        ({"lane_change_duration": True}, r"sumo.lane_change_duration"),
        ({"sigma": 0.5}, r"unknown key\(s\) \['sigma'\]"),
    ],
)
def test_sumo_config_errors_name_the_key(update: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        validate_sumo_config({**SUMO_DEFAULTS, **update})


# ---------------------------------------------------------------------- with SUMO
def _make(config: dict | None = None) -> gym.Env:
    return gym.make("highway_lc_hrl:sumo-lane-change-v0", config=config or {})


@pytest.fixture
def sumo_env() -> Iterator[gym.Env]:
    env = _make()
    try:
        yield env
    finally:
        env.close()


@needs_sumo
@pytest.mark.parametrize("scenario", ["nominal", "cut-in", "stalled-vehicle"])
def test_the_sumo_scene_is_the_highway_env_scene_for_a_seed(scenario: str) -> None:
    config = scenario_config(scenario)
    reference = gym.make("highway_lc_hrl:lane-change-v0", config=config)
    env = _make(config)
    try:
        for seed in (11, 12):
            reference.reset(seed=seed)
            env.reset(seed=seed)
            ours, theirs = reference.unwrapped.road, env.unwrapped.road
            assert len(ours.vehicles) == len(theirs.vehicles)
            # SUMO placed every vehicle where the shared sampler put it (positions read back from SUMO)
            for a, b in zip(ours.vehicles, theirs.vehicles, strict=True):
                assert np.allclose(a.position, b.position, atol=1e-6), (seed, a, b)
                assert float(a.speed) == pytest.approx(float(b.speed), abs=1e-9)
                assert a.lane_index == b.lane_index
            assert len(ours.objects) == len(theirs.objects)  # the stalled car
            assert env.unwrapped.session.states.keys() >= {"ego"}
    finally:
        env.close()
        reference.close()


@needs_sumo
def test_a_short_episode_runs_headless_and_is_deterministic() -> None:
    from highway_lc_hrl.hierarchy import HierarchicalAgent

    agent = HierarchicalAgent.pretrained()
    # the whole 6 s whatever the agent does (a lane change that completes would end it earlier)
    config = {
        **agent.env_config,
        "duration": 6.0,
        "terminate_on_lane_change": False,
        "sumo": {"car_following": "Krauss"},
    }
    env = _make(config)
    try:
        runs = []
        for _ in range(2):
            obs, _ = env.reset(seed=5)
            agent.reset()
            trace = []
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(agent.predict(obs, deterministic=True)[0])
                done = terminated or truncated
                trace.append([float(v) for p in env.unwrapped.road.vehicles for v in (*p.position, p.speed)])
            runs.append(np.array(trace))
            assert info["simulator"] == "sumo"
            assert info["sumo_collisions"] == []
        assert runs[0].shape == runs[1].shape and len(runs[0]) == 60
        assert np.array_equal(runs[0], runs[1])  # the same seed, the same SUMO episode (Krauss dawdles)
    finally:
        env.close()


@needs_sumo
def test_both_env_checkers_pass(sumo_env: gym.Env) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(sumo_env.unwrapped, skip_render_check=True)
    sb3_check_env(sumo_env.unwrapped, warn=False)


@needs_sumo
def test_a_scripted_crash_is_detected_by_both_checks() -> None:
    # the ego drives flat out into a slow leader with no guard and no RSS
    config = {
        "safety_guard": None,
        "rss": None,
        "initial_condition": {"ego_speed": 30.0, "leader_speed": 15.0, "leader_distance": 40.0},
        "vehicles_count": 3,
    }
    env = _make(config)
    try:
        env.reset(seed=3)
        info: dict = {}
        for _ in range(100):
            _, _, terminated, _, info = env.step(
                {"decision": 0, "acceleration": np.array([5.0], dtype=np.float32)}
            )
            if terminated:
                break
        assert info["crashed"]
        assert info["collision"]["role"] == "leader" and info["at_fault_collision"]
        ego_hits = [c for c in info["sumo_collisions"] if "ego" in (c["collider"], c["victim"])]
        assert ego_hits, info["sumo_collisions"]  # SUMO's own detection saw it too
    finally:
        env.close()


@needs_sumo
def test_the_observation_matches_a_hand_computation_from_sumo_states() -> None:
    config = {
        "observation": {"normalize": False},
        "vehicles_count": 3,
        "initial_condition": {
            "ego_speed": 25.0,
            "leader_speed": 22.0,
            "leader_distance": 60.0,
            "target_leader_speed": 27.0,
            "target_follower_speed": 24.0,
            "gap_length": 50.0,
            "gap_offset": 3.0,
        },
    }
    env = _make(config)
    try:
        env.reset(seed=1)
        for _ in range(7):
            obs, *_ = env.step({"decision": 0, "acceleration": np.array([0.5], dtype=np.float32)})
        u = env.unwrapped
        raw = u.session.sumo.vehicle
        ego_x, ego_v = float(u.vehicle.position[0]), float(u.vehicle.speed)
        by_role = {role: v.vehicle_id for role, v in u.roles.items()}

        def centre_x(vehicle_id: str) -> float:  # SUMO reports the front bumper
            return raw.getPosition(vehicle_id)[0] - 2.5

        features = dict(zip(u.observation_type.features, obs.tolist(), strict=True))
        assert features["dx_leader"] == pytest.approx(centre_x(by_role["leader"]) - ego_x, abs=1e-3)
        assert features["dx_target"] == pytest.approx(centre_x(by_role["target_leader"]) - ego_x, abs=1e-3)
        assert features["dx_follow"] == pytest.approx(ego_x - centre_x(by_role["target_follower"]), abs=1e-3)
        assert features["dv_leader"] == pytest.approx(raw.getSpeed(by_role["leader"]) - ego_v, abs=1e-4)
        assert features["dv_target"] == pytest.approx(
            raw.getSpeed(by_role["target_leader"]) - ego_v, abs=1e-4
        )
        assert features["v_ego"] == pytest.approx(ego_v, abs=1e-4)
        # SUMO infers the ego's speed from its moves: it sees the ego where highway-env drives it
        assert raw.getPosition("ego")[0] - 2.5 == pytest.approx(ego_x, abs=1e-6)
    finally:
        env.close()


@needs_sumo
def test_stress_events_script_sumo_vehicles() -> None:
    config = {
        **scenario_config("leader-hard-brake"),
        "leader_brake": {"deceleration": 6.0, "time_range": [1.0, 1.0], "duration": 4.0},
    }
    env = _make(config)
    try:
        env.reset(seed=2)
        u = env.unwrapped
        speeds = []
        for _ in range(30):
            env.step({"decision": 0, "acceleration": np.array([0.0], dtype=np.float32)})
            speeds.append(float(u.leader.speed))
        # braking at 6 m/s^2 from t = 1.1 s: 0.6 m/s per 0.1 s control step
        assert np.diff(speeds[12:25]) == pytest.approx(-0.6, abs=1e-6)
        assert u.events.summary()["leader_brake"] == "active"
    finally:
        env.close()
    env = _make(scenario_config("cut-in"))
    try:
        env.reset(seed=4)
        u = env.unwrapped
        cut_in = u.roles["cut_in"]
        lanes = set()
        for _ in range(250):  # the cut-in waits for a clear merge: at 16 s in this episode
            _, _, terminated, truncated, info = env.step(
                {"decision": 0, "acceleration": np.array([0.0], dtype=np.float32)}
            )
            lanes.add(int(cut_in.lane_index[2]))
            if terminated or truncated or len(lanes) == 2:
                break
        assert info["events"]["cut_in"] == "done"
        assert int(u.target_lane_index[2]) in lanes and len(lanes) == 2  # it moved into the target lane
    finally:
        env.close()


@needs_sumo
def test_lc2013_traffic_changes_lane() -> None:
    config = {
        **scenario_config("dense"),
        "lanes_count": 3,
        "sumo": {"lane_changing": "LC2013"},
        "duration": 20.0,
    }
    env = _make(config)
    try:
        env.reset(seed=7)
        u = env.unwrapped
        start = {v.vehicle_id: v.lane_index for v in u.road.proxies()}
        for _ in range(200):
            _, _, terminated, truncated, _ = env.step(
                {"decision": 0, "acceleration": np.array([0.0], dtype=np.float32)}
            )
            if terminated or truncated:
                break
        moved = [v for v in u.road.proxies() if v.lane_index != start[v.vehicle_id]]
        assert moved, "no SUMO vehicle changed lane under LC2013"
    finally:
        env.close()


@needs_sumo
def test_one_sumo_simulation_per_process_the_last_reset_drives_it(sumo_env: gym.Env) -> None:
    action = {"decision": 0, "acceleration": np.array([0.0], dtype=np.float32)}
    sumo_env.reset(seed=0)
    other = _make()
    try:
        other.reset(seed=1)  # takes libsumo over
        before = sumo_env.unwrapped.vehicle.position.copy()
        with pytest.raises(RuntimeError, match="one SUMO simulation per process"):
            sumo_env.step(action)
        assert np.array_equal(sumo_env.unwrapped.vehicle.position, before)  # refused before moving
        other.step(action)
        sumo_env.close()  # not the owner: the other's simulation runs on
        other.step(action)
    finally:
        other.close()
    again = _make()
    try:
        again.reset(seed=0)  # the closed owner freed libsumo
        again.step(action)
    finally:
        again.close()


@needs_sumo
def test_bad_config_is_refused_before_anything_changes(sumo_env: gym.Env) -> None:
    u = sumo_env.unwrapped
    with pytest.raises(ValueError, match=r"sumo.car_following"):
        u.configure({"sumo": {"car_following": "W99"}, "duration": 5.0})
    assert u.config["duration"] != 5.0
    with pytest.raises(ValueError, match="other_vehicles_type"):
        u.configure({"other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle"})
    with pytest.raises(ValueError, match="fast_simulation"):
        u.configure({"fast_simulation": False})
    with pytest.raises(ValueError, match="traffic_time_headway_range"):
        u.configure({"traffic_time_headway_range": [1.0, 1.5]})
    u.configure({"sumo": {"car_following": "Krauss"}})
    sumo_env.reset(seed=0)  # configure applies at the next reset, as in lane-change-v0
    assert u.config["sumo"] == {**SUMO_DEFAULTS, "car_following": "Krauss"}  # merged key by key
    assert u.config["duration"] != 5.0


@needs_sumo
def test_evaluate_cli_runs_in_sumo(tmp_path) -> None:
    from evaluate.__main__ import main

    data = main(
        ["--simulator", "sumo", "--agent", "hrl", "--episodes", "2", "--out", str(tmp_path), "--quiet"]
    )
    assert data["simulator"] == "sumo" and data["env_id"] == "highway_lc_hrl:sumo-lane-change-v0"
    assert data["summary"]["n_episodes"] == 2
    assert (tmp_path / "episodes.csv").is_file()
    with pytest.raises(SystemExit) as exit_info:
        main(["--simulator", "sumo", "--agent", "idm-mobil", "--episodes", "1", "--out", str(tmp_path / "x")])
    assert exit_info.value.code == 2


@needs_sumo
def test_simulators_comparison_writes_its_section_and_reuses_its_cells(tmp_path, capsys) -> None:
    from evaluate import simulators

    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nkept text\n")
    argv = [
        "--agents", "hrl", "--scenarios", "nominal", "--traffic", "highway-env", "sumo-idm",
        "--episodes", "2", "--cache", str(tmp_path / "cache"), "--doc", str(doc),
    ]  # fmt: skip
    first = simulators.main(argv)
    assert set(first) == {("highway-env", "hrl", "nominal"), ("sumo-idm", "hrl", "nominal")}
    assert first[("sumo-idm", "hrl", "nominal")]["simulator"] == "sumo"
    text = doc.read_text()
    assert text.startswith("# Results\n\nkept text\n")
    assert "## highway-env vs SUMO" in text and "| `hrl` | `sumo-idm` |" in text
    capsys.readouterr()
    simulators.main(argv)  # the same cells: read back from the cache, the section replaced in place
    assert "2 cells cached, 0 to run" in capsys.readouterr().err
    again = doc.read_text()
    assert again.count(simulators.SECTION_START) == 1
    assert simulators.existing_section(doc) is not None
    assert simulators.existing_section(doc).strip().endswith(simulators.SECTION_END)
