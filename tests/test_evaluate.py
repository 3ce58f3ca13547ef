"""The evaluation suite: baselines (mechanics, not scores), the CLI end to end, figures, the report.

Models are untrained (built in a session fixture): these tests check that everything runs and
records what it should, never how well an agent drives.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch as th

import highway_lc_hrl  # noqa: F401  (registers the envs)
from highway_lc_hrl.baselines import (
    FlatLaneChangeEnv,
    GapAcceptancePolicy,
    IDMMobilLaneChangeEnv,
    critical_lag_gap,
    critical_lead_gap,
)
from highway_lc_hrl.envs.scenarios import SCENARIOS, scenario_config
from highway_lc_hrl.hierarchy.bundle import FLAT_FORMAT, write_manifest
from highway_lc_hrl.metrics import CSV_FIELDS, EpisodeRecorder, run_episode

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # the evaluate/ scripts live at the repository root
    sys.path.insert(0, str(REPO))
#: A clear road: the target gap is wide and beside the ego, the leader far ahead.
CLEAR = {
    "vehicles_count": 3,
    "initial_condition": {
        "ego_speed": 25.0,
        "leader_speed": 25.0,
        "leader_distance": 150.0,
        "target_leader_speed": 25.0,
        "target_follower_speed": 25.0,
        "gap_length": 200.0,
        "gap_offset": 0.0,
    },
    "record_trajectory": True,
}


@pytest.fixture(scope="session")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Untrained hrl and td3 bundles and a flat-DQN zip (tiny networks, no learning)."""
    from stable_baselines3 import DQN, TD3

    from highway_lc_hrl import HierarchicalAgent, QuadraticQ
    from highway_lc_hrl.hierarchy import LaneChangeDecisionEnv

    th.set_num_threads(1)
    root = tmp_path_factory.mktemp("models")
    cf_env = gym.make("highway_lc_hrl:car-following-v0")
    decision = DQN("MlpPolicy", LaneChangeDecisionEnv(), policy_kwargs={"net_arch": [8]}, seed=0)
    qq = QuadraticQ("MlpPolicy", cf_env, seed=0)
    td3 = TD3("MlpPolicy", cf_env, policy_kwargs={"net_arch": [8]}, seed=0)
    if not hasattr(td3.policy, "optimizer"):
        # HierarchicalAgent.save reads model.policy.optimizer; SB3's TD3 keeps its optimisers on
        # model.actor / model.critic (reported to the bundle's owner). Not what these tests check.
        td3.policy.optimizer = td3.actor.optimizer
    HierarchicalAgent(decision, qq, qq, metadata={"command": "test fixture"}).save(root / "hrl")
    HierarchicalAgent(decision, td3, td3, metadata={"command": "test fixture"}).save(root / "td3")
    flat = DQN("MlpPolicy", FlatLaneChangeEnv(), policy_kwargs={"net_arch": [8]}, seed=0)
    flat.save(root / "flat.zip")
    # the flat model as shipped: a bundle of one part (the layout of every shipped model)
    (root / "flat").mkdir()
    flat.save(root / "flat" / "policy.zip")
    write_manifest(
        root / "flat", {"policy": (root / "flat" / "policy.zip", "DQN")}, {}, {"command": "test"}, FLAT_FORMAT
    )
    return {"hrl": root / "hrl", "hrl-now": root / "hrl", "td3": root / "td3", "flat-dqn": root / "flat"}


def _model_args(agent: str, models: dict[str, Path]) -> list[str]:
    return ["--bundle", str(models[agent])] if agent in models else []


# ============================================================================ gap acceptance


def test_critical_gaps_hand_values() -> None:
    # 2 + 1.0 * 20 + (20 - 15)^2 / (2 * 4) = 25.125; no closing term when the leader is faster.
    assert critical_lead_gap(20.0, 15.0, 1.0, 2.0, 4.0) == pytest.approx(25.125)
    assert critical_lead_gap(20.0, 25.0, 1.0, 2.0, 4.0) == pytest.approx(22.0)
    # 2 + 1.5 * 24 + (24 - 20)^2 / 8 = 40; the slower follower: 2 + 1.5 * 18 = 29.
    assert critical_lag_gap(20.0, 24.0, 1.5, 2.0, 4.0) == pytest.approx(40.0)
    assert critical_lag_gap(20.0, 18.0, 1.5, 2.0, 4.0) == pytest.approx(29.0)


def test_gap_acceptance_accepts_exactly_above_the_critical_gaps() -> None:
    env = gym.make("highway_lc_hrl:lane-change-v0", config={"observation": {"observe_follower_speed": True}})
    env.reset(seed=0)
    policy = GapAcceptancePolicy(env)
    length, far = 5.0, 300.0
    features = {"v_ego": 20.0, "dv_target": -5.0, "dv_follow": -4.0, "dx_follow": far, "dx_leader": far}
    assert policy.accepts({**features, "dx_target": length + 25.125 + 1e-6})
    assert not policy.accepts({**features, "dx_target": length + 25.125 - 1e-6})
    lag = {**features, "dx_target": far}  # the follower drives at 24 m/s (dv_follow = 20 - 24)
    assert policy.accepts({**lag, "dx_follow": length + 40.0 + 1e-6})
    assert not policy.accepts({**lag, "dx_follow": length + 40.0 - 1e-6})
    assert policy.accepts({**features, "dx_target": far})  # nobody perceived: accepted
    env.close()


def test_gap_acceptance_needs_the_follower_speed() -> None:
    env = gym.make("highway_lc_hrl:lane-change-v0")
    with pytest.raises(ValueError, match="observe_follower_speed"):
        GapAcceptancePolicy(env)
    env.close()


def test_gap_acceptance_changes_lane_on_a_clear_road_with_our_executor() -> None:
    config = {**CLEAR, "observation": {"observe_follower_speed": True}}
    env = gym.make("highway_lc_hrl:lane-change-v0", config=config)
    metrics = run_episode(env, GapAcceptancePolicy(env), seed=0)
    assert metrics.lane_change_success
    assert metrics.lane_change_start_time == 0.1  # accepted at once, started by the env's start rule
    assert metrics.comfort_source == "telemetry"
    env.close()


# ============================================================================ the external egos


def test_same_seed_gives_the_same_initial_scene_in_every_env() -> None:
    scenes = []
    for env_id in (
        "highway_lc_hrl:lane-change-v0",
        "highway_lc_hrl.baselines:idm-mobil-lane-change-v0",
        "highway_lc_hrl.baselines:flat-lane-change-v0",
    ):
        env = gym.make(env_id, config=scenario_config("cut-in"))
        obs, _ = env.reset(seed=1_000_003)
        scenes.append(
            (obs, [(*v.position, v.speed) for v in env.unwrapped.road.vehicles], env.unwrapped.events.state)
        )
        env.close()
    for obs, vehicles, events in scenes[1:]:
        # eq. (1)'s features; lane-change-v0 appends the candidate gaps (its action has a decision)
        np.testing.assert_array_equal(obs, scenes[0][0][: len(obs)])
        assert vehicles == scenes[0][1]
        assert events == scenes[0][2]


def test_idm_mobil_lane_change_is_tracked_like_our_ego() -> None:
    env = IDMMobilLaneChangeEnv(config=CLEAR)
    recorder = EpisodeRecorder(env, per_frame=True)
    obs, info = env.reset(seed=0)
    recorder.reset(obs, info)
    phases = [env.phase]
    while not recorder.done:
        obs, reward, terminated, truncated, info = env.step(0)
        recorder.step(obs, reward, terminated, truncated, info)
        phases.append(env.phase)
    metrics = recorder.metrics()
    ego = env.vehicle
    assert [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]] == [
        "following",
        "executing",
        "completed",
    ]
    assert metrics.lane_change_success and metrics.terminated
    # The start is frame-exact and on the control-step grid (10 Hz / 10 Hz).
    assert env.lane_change_start_step / 10 == pytest.approx(ego.lane_change_start_time)
    assert metrics.lane_change_duration == pytest.approx(
        ego.lane_change_end_time - ego.lane_change_start_time
    )
    # Settled by the rule of our ego: 0.05 m and 0.01 rad.
    lane = env.road.network.get_lane(env.target_lane_index)
    assert abs(lane.local_coordinates(ego.position)[1]) <= 0.05
    assert abs(ego.heading) <= 0.01
    assert ego.lane_index[2] == 0 and info["lane_change_completed"]
    assert len(ego.telemetry) == env.control_steps  # one record per frame
    assert metrics.comfort_source == "telemetry"
    # highway-env's controller changes lanes much faster than the 4.5 s quintic.
    assert metrics.lane_change_duration < 4.0


def test_mobil_ego_saturates_its_acceleration() -> None:
    config = {**CLEAR, "acceleration_range": [-1.0, 1.0], "rss": {"min_braking": 1.0}}
    config["initial_condition"] = {**CLEAR["initial_condition"], "ego_speed": 21.0, "leader_distance": 300.0}
    env = IDMMobilLaneChangeEnv(config=config)
    env.reset(seed=0)
    for _ in range(5):
        env.step(0)
        assert abs(env.vehicle.action["acceleration"]) <= 1.0
        assert abs(env.vehicle.acceleration_command) <= 1.0


def test_flat_env_meta_actions_macro_step_and_reward() -> None:
    env = FlatLaneChangeEnv(config=CLEAR)
    env.reset(seed=0)
    assert env.action_space == gym.spaces.Discrete(5)
    with pytest.raises(ValueError, match="action must be one of"):
        env.step(5)
    _, reward, terminated, truncated, info = env.step(1)  # IDLE for one second
    assert info["macro_steps"] == 10 and env.control_steps == 10
    assert reward == pytest.approx(-0.2 * 10 / 10)  # -time_penalty per second
    assert env.phase == "following"
    rewards = []
    _, reward, terminated, truncated, info = env.step(0)  # LANE_LEFT
    rewards.append(reward)
    assert env.phase in ("executing", "completed")
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(1)
        rewards.append(reward)
    assert env.lane_change_completed and terminated and not env.vehicle.crashed
    assert rewards[-1] == pytest.approx(10.0 - 0.02 * info["macro_steps"])


def test_flat_env_rejects_bad_extra_keys() -> None:
    with pytest.raises(ValueError, match="target_speeds"):
        FlatLaneChangeEnv(config={"target_speeds": [30.0, 20.0]})
    with pytest.raises(ValueError, match="time_penalty"):
        FlatLaneChangeEnv(config={"time_penalty": "x"})


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_baselines_run_an_episode_on_every_scenario(scenario: str) -> None:
    """Each rule-based / flat baseline runs one episode and yields metrics (not scored)."""
    from evaluate.agents import build_agent
    from evaluate.core import run_episodes

    for name in ("gap-acceptance", "idm-mobil"):
        (metrics,) = run_episodes(build_agent(name), scenario, 1, seed=1_000_000)
        assert metrics.control_steps > 0 and metrics.comfort_source == "telemetry"
    env = gym.make("highway_lc_hrl.baselines:flat-lane-change-v0", config=scenario_config(scenario))
    rng = np.random.default_rng(0)
    metrics = run_episode(env, lambda obs: int(rng.integers(5)), seed=1_000_000, per_frame=True)
    assert metrics.control_steps > 0 and metrics.safety_interval == pytest.approx(0.1)
    env.close()


# ============================================================================ the CLI


@pytest.mark.parametrize("agent", ["hrl", "hrl-now", "td3", "gap-acceptance", "idm-mobil", "flat-dqn"])
def test_cli_end_to_end(
    agent: str, models: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from evaluate.__main__ import main

    out = tmp_path / agent
    args = ["--agent", agent, "--episodes", "2", "--scenario", "sensor-noise", "--noise-std", "0.05"]
    data = main([*args, "--out", str(out), "--quiet", *_model_args(agent, models)])
    printed = capsys.readouterr().out
    assert "| lane_change_success_rate |" in printed and "| collision_rate |" in printed
    saved = json.loads((out / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(data))
    assert saved["agent"] == agent and saved["episodes"] == 2
    assert saved["seeds"] == {
        "first": 1_000_000,
        "last": 1_000_001,
        "rule": "episode i is reset with seed + i",
    }
    assert saved["env_config"]["observation"]["noise_std"] == 0.05
    assert saved["env_config"]["record_trajectory"] is True
    assert saved["summary"]["n_episodes"] == 2
    rows = (out / "episodes.csv").read_text().splitlines()
    assert rows[0].split(",") == list(CSV_FIELDS) and len(rows) == 3
    assert [int(r.split(",")[0]) for r in rows[1:]] == [1_000_000, 1_000_001]


def test_cli_keep_budget_overrides_the_bundles_and_is_recorded(
    models: dict[str, Path], tmp_path: Path
) -> None:
    from evaluate.__main__ import main

    base = ["--agent", "hrl", "--bundle", str(models["hrl"]), "--episodes", "1", "--quiet"]
    base += ["--env-config", '{"duration": 2}']
    default = main([*base, "--out", str(tmp_path / "default")])
    assert default["agent_info"]["keep_budget"] is None  # the test bundle has none
    budget = main([*base, "--out", str(tmp_path / "budget"), "--keep-budget", "1.5"])
    assert budget["agent_info"]["keep_budget"] == 1.5
    saved = json.loads((tmp_path / "budget" / "metrics.json").read_text())
    assert saved["agent_info"]["keep_budget"] == 1.5 and "--keep-budget 1.5" in saved["command"]


@pytest.mark.slow
def test_cli_as_a_module_with_videos(models: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "run"
    command = [sys.executable, "-m", "evaluate", "--agent", "hrl", "--bundle", str(models["hrl"])]
    command += ["--episodes", "1", "--record", "1", "--out", str(out), "--env-config", '{"duration": 2}']
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "## hrl on nominal: 1 episodes, seeds 1000000-1000000" in result.stdout
    videos = sorted((out / "videos").glob("*.mp4"))
    assert [v.name for v in videos] == ["hrl-nominal-episode-0.mp4"] and videos[0].stat().st_size > 0
    assert json.loads((out / "metrics.json").read_text())["env_config"]["duration"] == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--agent", "nobody"], "invalid choice: 'nobody'"),
        (["--agent", "idm-mobil", "--scenario", "fog"], "invalid choice: 'fog'"),
        (["--agent", "idm-mobil", "--episodes", "0"], "--episodes must be >= 1"),
        (["--agent", "idm-mobil", "--noise-std", "0.1"], "--noise-std applies to --scenario sensor-noise"),
        (["--agent", "hrl", "--bundle", "/nonexistent/bundle"], "no agent bundle at '/nonexistent/bundle'"),
        (
            ["--agent", "flat-dqn", "--bundle", "/nonexistent.zip"],
            "no model bundle or file at '/nonexistent.zip'",
        ),
        (["--agent", "idm-mobil", "--bundle", "x"], "rule-based and takes no --bundle"),
        (["--agent", "idm-mobil", "--env-config", '{"fog": 1}'], "unknown config key 'fog'"),
        (["--agent", "idm-mobil", "--record", "3", "--episodes", "2"], "--record 3 exceeds --episodes 2"),
        (["--agent", "hrl", "--keep-budget", "-1"], "expected seconds >= 0 or 'none', got '-1'"),
        (["--agent", "hrl", "--keep-budget", "soon"], "expected seconds >= 0 or 'none', got 'soon'"),
        (
            ["--agent", "idm-mobil", "--keep-budget", "5"],
            "--keep-budget applies to the agents with a learned",
        ),
    ],
)
def test_cli_bad_arguments(args: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    from evaluate.__main__ import main

    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_missing_shipped_model_names_the_command(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from evaluate import agents

    monkeypatch.setattr(agents, "pretrained_dir", lambda: tmp_path)
    with pytest.raises(agents.ModelNotFoundError, match=r"python -m train\.flat_dqn"):
        agents.build_agent("flat-dqn")
    with pytest.raises(agents.ModelNotFoundError, match="--module-algorithm TD3 --install"):
        agents.build_agent("td3")


def test_evaluation_takes_only_the_agent_keys_from_the_training_config(
    models: dict[str, Path], tmp_path: Path
) -> None:
    from evaluate.agents import build_agent
    from highway_lc_hrl import HierarchicalAgent

    trained = HierarchicalAgent.load(models["hrl"])
    other = HierarchicalAgent(
        trained.decision_model,
        trained.car_following_model,
        trained.gap_adjustment_model,
        env_config={"decision_period": 5, "duration": 20.0, "observation": {"noise_std": 0.1}},
    )
    agent = build_agent("hrl", other.save(tmp_path / "bundle"))
    config = agent.env_config("nominal")
    assert config["decision_period"] == 5  # the agent's
    assert config["duration"] == 40.0  # the scene's: the package default
    assert config["observation"]["noise_std"] == 0.0  # the scenario's, not the training's
    assert agent.training_differences() == {"duration": [20.0, 40.0]}
    assert build_agent("idm-mobil").training_differences() == {}


# ============================================================================ figures


def _write_logs(root: Path) -> None:
    rng = np.random.default_rng(0)
    for stage in ("car_following", "gap_adjustment", "decision"):
        logs = root / stage / "logs"
        logs.mkdir(parents=True)
        steps = np.arange(1, 41) * 100
        lines = ["timesteps,episode_return,episode_length"]
        lines += [f"{s},{-100 + s / 50 + rng.normal():.3f},100" for s in steps]
        (logs / "episodes.csv").write_text("\n".join(lines) + "\n")
        lines = ["timesteps,loss"] + [f"{s},{10.0 / (1 + s / 1000):.4f}" for s in steps]
        (logs / "losses.csv").write_text("\n".join(lines) + "\n")


def _is_png(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


@pytest.mark.slow
def test_figures_from_training_logs_and_the_agents(models: dict[str, Path], tmp_path: Path) -> None:
    from evaluate import figures

    _write_logs(tmp_path / "run")
    found = figures.find_training_logs(tmp_path / "run")
    assert sorted(found) == ["car_following", "decision", "gap_adjustment"]
    out = tmp_path / "figures"
    results = figures.main(
        [
            *("--bundle", str(models["hrl"]), "--logs", str(tmp_path / "run"), "--out", str(out)),
            *("--figures", "fig6", "fig7", "fig8", "--lane-change-agent", "gap-acceptance"),
        ]
    )
    for name, file in (
        ("fig6", "fig6_training.png"),
        ("fig7", "fig7_adjustment.png"),
        ("fig8", "fig8_lane_change.png"),
    ):
        assert results[name] == str(out / file) and _is_png(out / file)
    # The bundle has no logs: Fig. 6 says so instead of failing.
    assert figures.generate(out, bundle=models["hrl"], figures=["fig6"])["fig6"].startswith("not made")


def test_adjustment_summary_on_a_known_trace() -> None:
    """Speed difference 10 m/s shrinking by 1 m/s per second: below 1 m/s from t = 9.5 s."""
    from evaluate.figures import adjustment_summary

    t = np.arange(0.0, 12.01, 0.5)
    v_leader = np.full_like(t, 30.0)
    v_ego = np.minimum(20.0 + t, 30.4)  # reaches the leader's speed at t = 10 s, overshoots by 0.4 m/s
    distance = np.full_like(t, 70.0)
    distance[3] = 55.0
    trace = {
        "t": t,
        "v_ego": v_ego,
        "v_leader": v_leader,
        "distance": distance,
        "desired_distance": np.full_like(t, 80.0),
        "acceleration": np.ones_like(t),
    }
    text = adjustment_summary(trace)
    assert "from t = 9.5 s" in text and "+0.40 m/s" in text and "55.0 m at least" in text
    assert "never within" in adjustment_summary({**trace, "v_ego": v_leader - 5.0})


def test_lane_change_trace_of_the_idm_mobil_ego() -> None:
    from evaluate.agents import build_agent
    from evaluate.figures import lane_change_trace

    trace = lane_change_trace(build_agent("idm-mobil"), seed=1_000_000, max_episodes=10)
    assert trace is not None and trace["reference"] is None  # highway-env plans no reference
    assert trace["end"] > trace["start"] and trace["telemetry"]["t"].size > 0
    assert trace["target_y"] == 0.0 and trace["origin_y"] == 3.75


# ============================================================================ the report


@pytest.mark.slow
def test_report_writes_the_document_and_reuses_its_cache(tmp_path: Path) -> None:
    from evaluate import report, report_document

    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{report_document.README_START}\nold\n{report_document.README_END}\nrest\n")
    args = ["--agents", "gap-acceptance", "idm-mobil", "--scenarios", "nominal", "gap-closing"]
    args += ["--episodes", "2", "--hrl-nominal-episodes", "3", "--workers", "1", "--skip-figures"]
    args += ["--cache", str(tmp_path / "cache"), "--doc", str(tmp_path / "results.md")]
    args += ["--readme", str(readme)]
    args += ["--falsify-agents", "gap-acceptance", "--falsify-scenarios", "cut-in", "--falsify-budget", "4"]
    args += ["--falsify-cache", str(tmp_path / "falsify")]
    args += ["--seed-bundles"]  # none, whatever models/seeds/ holds here
    results = report.main(args)
    assert sorted(results) == [
        ("gap-acceptance", "gap-closing"),
        ("gap-acceptance", "nominal"),
        ("idm-mobil", "gap-closing"),
        ("idm-mobil", "nominal"),
    ]
    text = (tmp_path / "results.md").read_text()
    for needle in ("## Headline: the nominal scenario", "`gap-acceptance`", "`idm-mobil`", "`gap-closing`"):
        assert needle in text
    assert "seed 1000000 + i" in text and "python -m evaluate.report" in text
    assert (
        "## Safety targets" in text
        and "## Falsification" in text
        and "| `gap-acceptance` | `cut-in` | 4 |" in text
    )
    falsified = tmp_path / "falsify" / "gap-acceptance-cut-in" / "falsification.json"
    assert json.loads(falsified.read_text())["evaluations"] == 4
    assert (tmp_path / "cache" / "idm-mobil" / "nominal" / "metrics.json").is_file()
    updated = readme.read_text()
    assert "old" not in updated and "| `idm-mobil` | 2 |" in updated and updated.endswith("rest\n")
    # Second run: every cell comes from the cache (same files, untouched).
    stamp = (tmp_path / "cache" / "idm-mobil" / "nominal" / "metrics.json").stat().st_mtime_ns
    falsified_stamp = falsified.stat().st_mtime_ns
    report.main(args)
    assert (tmp_path / "cache" / "idm-mobil" / "nominal" / "metrics.json").stat().st_mtime_ns == stamp
    assert falsified.stat().st_mtime_ns == falsified_stamp


def test_report_formatting_helpers() -> None:
    from evaluate import report_document, report_tables

    rate = {"estimate": 0.25, "ci_low": 0.1, "ci_high": 0.5}
    assert report_tables.cell_text(rate, "rate") == "25.0 [10.0, 50.0]"
    assert report_tables.cell_text({"estimate": None}, "rate") == "n/a"
    mean = {"estimate": 4.6, "ci_low": 4.5, "ci_high": 4.7, "max": 5.0, "median": 4.6}
    assert report_tables.cell_text(mean, "mean") == "4.6 [4.5, 4.7]"
    assert report_tables.cell_text(mean, "mean_max") == "4.6 (5)"
    assert report_document.config_differences(
        {"a": 1, "b": 2, "observation": {"x": 1, "y": 3}}, {"a": 1, "b": 3, "observation": {"x": 1, "y": 2}}
    ) == {"b": 2, "observation.y": 3}
    assert math.isclose(float(report_tables.num_text(1 / 3)), 0.333)


def test_hrl_now_ablation_always_decides_now(models: dict[str, Path]) -> None:
    """The ablation keeps the bundle's gap-adjustment module and replaces only the decision."""
    from evaluate.agents import build_agent

    ablation = build_agent("hrl-now", models["hrl-now"])
    env = ablation.make_env("nominal")
    policy = ablation.make_policy(env)
    obs, _ = env.reset(seed=1_000_000)
    policy.reset()
    for _ in range(15):
        action = policy(obs)
        assert action["decision"] == (1 if ablation.agent.env_config["decision_space"] == "paper" else 2)  # type: ignore[attr-defined]
        assert action["acceleration"][0] == pytest.approx(ablation.agent.gap_adjustment(obs))  # type: ignore[attr-defined]
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    env.close()


def test_train_missing_runs_a_shared_command_once(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """hrl and hrl-now share one bundle: a missing one is trained once, not once per agent."""
    from evaluate import report

    calls: list[list[str]] = []
    monkeypatch.setattr(report, "default_model_path", lambda agent: tmp_path / agent)
    monkeypatch.setattr(report.subprocess, "run", lambda argv, check: calls.append(argv))
    report._ensure_models(["hrl", "hrl-now", "td3"], {}, train_missing=True)
    assert [argv[1:4] for argv in calls] == [["-m", "train.pipeline", "--seed"]] * 2
    assert sum("TD3" in argv for argv in calls) == 1
    with pytest.raises(report.ModelNotFoundError, match="hrl-now"):
        report._ensure_models(["hrl", "hrl-now"], {}, train_missing=False)


def _broken_copy(source: Path, target: Path) -> Path:
    """A copy of a bundle whose decision zip is garbage with a matching SHA-256 in the manifest."""
    import hashlib
    import shutil

    shutil.copytree(source, target)
    (target / "decision.zip").write_bytes(b"not a zip")
    manifest = json.loads((target / "manifest.json").read_text())
    manifest["parts"]["decision"]["sha256"] = hashlib.sha256(b"not a zip").hexdigest()
    (target / "manifest.json").write_text(json.dumps(manifest))
    return target


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("negative-seed", "--seed must be >= 0 (episode i is reset with seed + i), got -5"),
        ("out-is-a-file", "--out: out_dir '{tmp}/file' exists and is not a directory"),
        ("out-unwritable", "--out: out_dir '/proc/highway_lc_hrl_eval' cannot be written to"),
        ("out-empty", "--out: out_dir must be a non-empty directory path"),
        ("broken-bundle", "part 'decision' (decision.zip) cannot be loaded as DQN"),
        ("broken-flat-zip", "agent 'flat-dqn': model '{tmp}/flat.zip' cannot be loaded as DQN"),
        ("flat-zip-is-qq", "is declared DQN but holds a QuadraticQPolicy, not a DQNPolicy"),
        ("flat-bundle-is-hrl", "is not a highway_lc_hrl.flat_agent manifest (format 'highway_lc_hrl.hierar"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line_before_any_episode(
    case: str,
    message: str,
    models: dict[str, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from evaluate import core
    from evaluate.__main__ import main

    episodes: list[int] = []
    monkeypatch.setattr(core, "run_episodes", lambda *a, **k: episodes.append(1))  # must not be reached
    (tmp_path / "file").write_text("x")
    args = ["--agent", "hrl", "--bundle", str(models["hrl"]), "--episodes", "1", "--out", str(tmp_path / "o")]
    if case == "negative-seed":
        args += ["--seed", "-5"]
    elif case.startswith("out-"):
        out = {"out-is-a-file": str(tmp_path / "file"), "out-unwritable": "/proc/highway_lc_hrl_eval"}
        args += ["--out", out.get(case, "")]
    elif case == "broken-bundle":
        args[3] = str(_broken_copy(models["hrl"], tmp_path / "broken"))
    elif case == "flat-bundle-is-hrl":
        args = ["--agent", "flat-dqn", "--bundle", str(models["hrl"]), "--out", str(tmp_path / "o")]
    else:
        (tmp_path / "flat.zip").write_bytes(b"garbage")
        source = models["hrl"] / "car_following.zip" if case == "flat-zip-is-qq" else tmp_path / "flat.zip"
        args = ["--agent", "flat-dqn", "--bundle", str(source), "--out", str(tmp_path / "o")]
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert episodes == []


@pytest.mark.slow
def test_cli_bad_bundle_as_a_module_prints_no_traceback(models: dict[str, Path], tmp_path: Path) -> None:
    broken = _broken_copy(models["hrl"], tmp_path / "broken")
    command = [sys.executable, "-m", "evaluate", "--agent", "hrl", "--bundle", str(broken), "--quiet"]
    result = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert lines[0].startswith(
        f"python -m evaluate: error: bundle {str(broken)!r}: part 'decision' (decision.zip) cannot be loaded "
        "as DQN: "
    )


def test_the_shipped_flat_model_is_a_bundle_and_a_bare_zip_still_loads(models: dict[str, Path]) -> None:
    from evaluate import agents
    from highway_lc_hrl.files import sha256
    from highway_lc_hrl.hierarchy.bundle import read_manifest

    shipped = agents.default_model_path("flat-dqn")
    assert shipped is not None and shipped.is_dir()
    manifest = read_manifest(shipped, FLAT_FORMAT)
    agent = agents.build_agent("flat-dqn")
    assert agent.info["sha256"] == manifest["parts"]["policy"]["sha256"] == sha256(shipped / "policy.zip")
    assert agent.env_config("nominal")["decision_period"] == manifest["env_config"]["decision_period"]
    bare = agents.build_agent("flat-dqn", models["flat-dqn"].parent / "flat.zip")
    assert bare.info["sha256"] == sha256(models["flat-dqn"].parent / "flat.zip")


def test_write_manifest_refuses_a_bundle_it_could_not_read_back(tmp_path: Path) -> None:
    from highway_lc_hrl.hierarchy.bundle import BundleError

    (tmp_path / "policy.zip").write_bytes(b"x")
    outside = tmp_path.parent / "outside.zip"
    outside.write_bytes(b"x")
    cases = [
        ({}, "has the parts ['policy'], got []"),
        ({"policy": (outside, "DQN")}, "is not inside the bundle"),
        ({"policy": (tmp_path / "policy.zip", "PPO")}, "unknown algorithm 'PPO'"),
    ]
    for files, message in cases:
        with pytest.raises(BundleError, match=re.escape(message)):
            write_manifest(tmp_path, files, {}, {}, FLAT_FORMAT)
    with pytest.raises(BundleError, match="unknown bundle format 'zip'"):
        write_manifest(tmp_path, {"policy": (tmp_path / "policy.zip", "DQN")}, {}, {}, "zip")
    assert not (tmp_path / "manifest.json").exists()


# ---------------------------------------------------------------------------------- episode hashes
def test_episode_hashes_repeat_and_see_a_change_of_behaviour() -> None:
    from evaluate.episode_hashes import episode_hashes
    from highway_lc_hrl.hierarchy import HierarchicalAgent

    th.set_num_threads(1)
    agent = HierarchicalAgent.pretrained()
    first = episode_hashes(agent, ["nominal"], episodes=1, seed=500)
    assert first == episode_hashes(agent, ["nominal"], episodes=1, seed=500)
    assert set(first) == {"nominal"} and re.fullmatch(r"[0-9a-f]{16}", first["nominal"])
    assert episode_hashes(agent, ["nominal"], episodes=1, seed=501) != first  # another episode
    agent.gap_adjustment = agent.car_following  # the car-following module adjusts to the gap: another command
    assert episode_hashes(agent, ["nominal"], episodes=1, seed=500) != first
    with pytest.raises(ValueError, match="unknown scenarios"):
        episode_hashes(agent, ["motorway"], episodes=1, seed=500)
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        episode_hashes(agent, ["nominal"], episodes=0, seed=500)


def test_every_named_scenario_changes_what_happens(monkeypatch: pytest.MonkeyPatch) -> None:
    """A scenario must change the episodes: over the same four seeds, the shipped agent's episodes
    on every named scenario hash otherwise than on ``nominal``. A scenario whose keys change
    nothing hashes the same: ``IDMVehicle`` traffic with its lane changes off, which is what
    ``lane-changing-traffic`` was before ``traffic_lane_changes``."""
    from evaluate.episode_hashes import episode_hashes
    from highway_lc_hrl.envs.scenarios import SCENARIOS
    from highway_lc_hrl.hierarchy import HierarchicalAgent

    th.set_num_threads(1)
    agent = HierarchicalAgent.pretrained()
    monkeypatch.setitem(
        SCENARIOS, "lane-keeping-idm", {"other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle"}
    )
    hashes = episode_hashes(agent, sorted(SCENARIOS), episodes=4, seed=500)
    assert hashes["lane-keeping-idm"] == hashes["nominal"]
    same = [
        s for s in SCENARIOS if s not in ("nominal", "lane-keeping-idm") and hashes[s] == hashes["nominal"]
    ]
    assert not same, f"scenarios that change nothing over these seeds: {same}"


@pytest.mark.parametrize("agent", ["hrl", "hrl-now", "td3", "flat-dqn"])
def test_make_commands_name_the_seed_and_learner_of_the_shipped_models(agent: str) -> None:
    """The command printed for a missing model makes the model that ships: its training seed, its
    module learner and its preset, as its manifest records them."""
    from evaluate.agents import default_model_path
    from evaluate.make_commands import MAKE_COMMANDS

    metadata = json.loads((Path(default_model_path(agent)) / "manifest.json").read_text())["metadata"]
    command = MAKE_COMMANDS[agent]
    assert f"--seed {metadata['seed']} " in command + " "
    assert f"--preset {metadata['preset']}" in command
    assert ("--module-algorithm TD3" in command) == (metadata.get("module_algorithm") == "TD3")


def test_trace_has_a_row_per_control_step_that_agrees_with_the_env(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``evaluate.trace``: one row per control step of the episode, its phases the env's, the
    refusal named exactly while adjusting (and one of the start rule's parts), the CSV the rows, the
    printed table every ``--every`` steps; the traced episode is the evaluated one (same outcome and
    length as ``run_episodes``, for ``hrl`` and ``hrl-now``); a bad ``--every``, scenario, agent or
    ``--env-config`` is an error."""
    from evaluate import trace
    from evaluate.agents import build_agent
    from evaluate.core import run_episodes
    from highway_lc_hrl.safety.rules import START_REFUSALS

    agent = build_agent("hrl")
    rows, info = trace.trace_episode(agent, "nominal", 3_000_001)
    for name in ("hrl", "hrl-now"):
        traced_rows, traced = trace.trace_episode(build_agent(name), "dense", 3_000_002)
        (evaluated,) = run_episodes(build_agent(name), "dense", 1, seed=3_000_002)
        assert len(traced_rows) == evaluated.control_steps
        assert traced["time"] == pytest.approx(evaluated.episode_length)
        assert traced["lane_change_completed"] == evaluated.lane_change_completed
        assert traced["crashed"] == evaluated.collision
    assert [r["step"] for r in rows] == list(range(1, len(rows) + 1)) and len(rows) == info["control_step"]
    assert all(set(r) == set(trace.COLUMNS) for r in rows)
    phases = [r["phase"] for r in rows]
    assert phases[-1] == info["lane_change_phase"]
    for r in rows:
        if r["phase"] == "adjusting":
            assert r["start refused by"] in ("", *START_REFUSALS) and isinstance(r["in gap"], bool)
        else:
            assert r["start refused by"] == "" and r["in gap"] == ""
    if info["lane_change_started"]:
        first = phases.index("executing")
        assert first > 0 and phases[first - 1] == "adjusting"
    csv_path = tmp_path / "trace.csv"
    trace.main(["--scenario", "nominal", "--seed", "3000001", "--every", "20", "--csv", str(csv_path)])
    printed = capsys.readouterr().out
    table = [line for line in printed.splitlines() if line.startswith("| ") and not line.startswith("| step")]
    assert len(table) == len([r for r in rows if r["step"] % 20 == 0 or r is rows[-1]])
    with csv_path.open() as f:
        assert sum(1 for _ in f) == len(rows) + 1
    with pytest.raises(SystemExit):
        trace.main(["--every", "0"])
    with pytest.raises(ValueError, match="unknown scenario"):
        trace.trace_episode(agent, "rush-hour", 0)
    with pytest.raises(ValueError, match="a trace reads lane-change-v0's executor"):
        trace.trace_episode(build_agent("idm-mobil"), "nominal", 0)
    with pytest.raises(SystemExit):
        trace.main(["--agent", "flat-dqn"])
    with pytest.raises(SystemExit):
        trace.main(["--env-config", "[1]"])


def test_every_executor_setting_of_a_bundle_reaches_the_evaluated_env() -> None:
    """The keys a bundle may be amended with (executor settings) are agent keys: an evaluation
    runs the bundle with them, not with the package defaults (the shipped bundle's gap alignment
    and commitment among them)."""
    from evaluate.agents import AGENT_KEYS, build_agent
    from highway_lc_hrl.hierarchy import HierarchicalAgent
    from highway_lc_hrl.hierarchy.bundle import AMENDABLE_KEYS

    assert set(AMENDABLE_KEYS) <= set(AGENT_KEYS)
    bundle = HierarchicalAgent.pretrained().env_config
    config = build_agent("hrl").env_config("dense")
    for key in AMENDABLE_KEYS:
        assert config[key] == bundle[key], key
    assert config["gap_alignment"] == 1.5 and config["gap_commitment"] is True


def test_the_shipped_agent_pulls_out_past_the_stalled_car_of_the_traced_episode() -> None:
    """Development seed 3,000,004 of ``stalled-vehicle`` (traced in ``docs/paper-mapping.md``,
    "Stopped cars"): the shipped agent, run as ``python -m evaluate`` runs it (its manifest amended to
    ``pull_out_gap`` 1.0), completes its lane change past the stalled car without a collision; with
    the key off, under the queue bound of the trace's time (``queue_creep_speed`` off: since the
    creep speed the ego reaches the car later and slower, and this episode completes either way), it
    stops half out of its lane behind the car and the episode ends without it."""
    from evaluate.agents import build_agent
    from evaluate.core import run_episodes

    (on,) = run_episodes(build_agent("hrl"), "stalled-vehicle", 1, seed=3_000_004)
    (off,) = run_episodes(
        build_agent("hrl"),
        "stalled-vehicle",
        1,
        seed=3_000_004,
        overrides={"pull_out_gap": None, "queue_creep_speed": None},
    )
    assert on.lane_change_success and not on.collision
    assert off.lane_change_started and not off.lane_change_completed and not off.collision


def test_gap_acceptance_runs_with_the_learned_agents_comfort_floor() -> None:
    """The baseline's commands are floored where the shipped bundles' are (the fast preset's
    ``env.deceleration_limit``), so that both drive the same actuator."""
    from evaluate.agents import GAP_ACCEPTANCE_CONFIG, build_agent
    from highway_lc_hrl import HierarchicalAgent
    from train.presets import load_preset

    floor = load_preset("fast")["env"]["deceleration_limit"]
    assert GAP_ACCEPTANCE_CONFIG["deceleration_limit"] == floor
    assert HierarchicalAgent.pretrained().env_config["deceleration_limit"] == floor
    config = build_agent("gap-acceptance").env_config("dense")
    assert config["deceleration_limit"] == floor and config["observation"]["observe_follower_speed"]


@pytest.mark.parametrize("seed", [3_000_033, 3_000_017])
def test_gap_acceptance_changes_lane_in_the_episodes_the_old_rule_lost(seed: int) -> None:
    """Development seeds of ``nominal`` traced in ``docs/paper-mapping.md`` ("The gap-acceptance
    baseline's adjustment"): the old rule stood still beside an empty lane from 16 s on (3,000,033,
    mean speed 6.2 m/s) or adjusted to a gap ahead of its own leader's reach to the time limit
    (3,000,017); the rule now changes lane in both, at traffic speed."""
    from evaluate.agents import build_agent
    from evaluate.core import run_episodes

    (episode,) = run_episodes(build_agent("gap-acceptance"), "nominal", 1, seed=seed)
    assert episode.lane_change_success and not episode.collision
    assert episode.mean_speed > 15.0 and episode.time_to_complete < 20.0
