"""The training scripts run end to end on tiny budgets, log what Fig. 6 needs, and are deterministic."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
import torch as th
import yaml
from stable_baselines3 import DQN

import train.presets as presets
from highway_lc_hrl import QuadraticQ
from highway_lc_hrl.hierarchy import HierarchicalAgent
from train.common import (
    EnvFactory,
    LossLogCallback,
    TrainArgs,
    args_from,
    argument_parser,
    settings_for,
    stage_args,
)
from train.decision import train_decision
from train.flat_dqn import train_flat_dqn
from train.longitudinal import train_module
from train.pipeline import finished_stage
from train.presets import PRESETS, STAGES, dqn_exploration_fraction, dqn_kwargs, load_preset, stage_settings

ROOT = Path(__file__).resolve().parents[1]
TINY = 1200  # > the fast preset's learning_starts (1000), so that the losses are logged


def _args(tmp: Path, name: str, **kw: object) -> TrainArgs:
    return TrainArgs(seed=0, total_timesteps=TINY, out=str(tmp / name), verbose=0, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def modules(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("modules")
    return {
        "car_following": train_module("car_following", _args(tmp, "cf", eval_freq=150, eval_episodes=1)),
        "gap_adjustment": train_module("gap_adjustment", _args(tmp, "ga", checkpoint_freq=150)),
    }


@pytest.mark.slow
def test_module_scripts_write_model_logs_and_record(modules: dict[str, Path]) -> None:
    cf = modules["car_following"].parent
    assert QuadraticQ.load(modules["car_following"]).num_timesteps == TINY
    record = json.loads((cf / "run.json").read_text())
    assert record["total_timesteps"] == TINY and record["algorithm"] == "QuadraticQ"
    episodes = list(csv.DictReader((cf / "logs" / "episodes.csv").open()))
    losses = list(csv.DictReader((cf / "logs" / "losses.csv").open()))
    assert episodes and set(episodes[0]) == {"timesteps", "episode_return", "episode_length"}
    # Losses exist only once learning has started (learning_starts = 1000), every 100 steps.
    learning_starts = load_preset("fast")["car_following"]["algo"]["learning_starts"]
    assert losses and set(losses[0]) == {"timesteps", "loss"}
    assert all(int(r["timesteps"]) > learning_starts and int(r["timesteps"]) % 100 == 0 for r in losses)
    assert all(math.isfinite(float(r["loss"])) and float(r["loss"]) > 0 for r in losses)
    assert (cf / "best" / "best_model.zip").is_file()  # --eval-freq keeps the best model
    # --checkpoint-freq: the last checkpoint (learner and buffer) named in latest.json, older ones gone
    checkpoints = modules["gap_adjustment"].parent / "checkpoints"
    latest = json.loads((checkpoints / "latest.json").read_text())
    assert latest["steps"] == TINY and latest["identity"]["stage"] == "gap_adjustment"
    assert [p.name for p in checkpoints.glob("step-*")] == [f"step-{TINY}"]
    assert {p.name for p in (checkpoints / f"step-{TINY}").iterdir()} == {"model.zip", "replay_buffer.pkl"}


@pytest.mark.slow
def test_module_stage_trains_over_its_env_profiles(tmp_path: Path) -> None:
    """A module stage's ``env_profiles`` (the preset schema allows them in every stage) are trained
    over and recorded, as the decision stage's; before 2026-12-24 the module stages ignored them."""
    profiles = [{"weight": 1.0, "env": {"vehicles_count": 12}}]
    path = train_module(
        "gap_adjustment",
        TrainArgs(
            seed=0,
            total_timesteps=60,
            out=str(tmp_path / "ga"),
            verbose=0,
            overrides={"gap_adjustment.env_profiles": profiles},
        ),
    )
    record = json.loads((path.parent / "run.json").read_text())
    assert record["env_profiles"] == profiles and "vehicles_count" not in record["env_config"]
    env = EnvFactory(STAGES["gap_adjustment"].gym_id, record["env_config"], profiles=record["env_profiles"])()
    env.reset(seed=0)
    assert len(env.unwrapped.road.vehicles) == 12 + 1 and env.unwrapped.config["vehicles_count"] == 12
    env.close()
    plain = train_module(
        "gap_adjustment", TrainArgs(seed=0, total_timesteps=60, out=str(tmp_path / "plain"), verbose=0)
    )
    assert "env_profiles" not in json.loads((plain.parent / "run.json").read_text())


def test_stage_n_envs_comes_from_the_preset_unless_the_command_line_says() -> None:
    """``n_envs`` per stage: the preset's (1 where it sets none), ``--n-envs`` over every stage."""
    preset = {stage: stage_settings("fast", stage).n_envs for stage in ("car_following", "decision")}
    assert preset["car_following"] == 1
    args = TrainArgs(overrides={"decision.n_envs": 3})
    assert settings_for(args, "decision").n_envs == 3 and settings_for(args, "car_following").n_envs == 1
    assert stage_args(args, settings_for(args, "decision")).n_envs == 3
    pinned = TrainArgs(n_envs=1, overrides={"decision.n_envs": 3})
    assert settings_for(pinned, "decision").n_envs == 1
    with pytest.raises(ValueError, match="'n_envs' holds a number"):
        settings_for(TrainArgs(overrides={"decision.n_envs.x": 2}), "decision")
    with pytest.raises(ValueError, match="--n-envs must be >= 1"):
        args_from(argument_parser("x").parse_args(["--n-envs", "0"]), "runs/x")
    assert args_from(argument_parser("x").parse_args([]), "runs/x").n_envs is None


@pytest.mark.slow
def test_module_stage_runs_its_preset_n_envs_and_records_it(tmp_path: Path) -> None:
    """A stage section's ``n_envs`` builds that many training envs (subprocesses) and is recorded
    resolved in ``run.json``, the number a resumed run is matched on."""
    path = train_module(
        "car_following",
        TrainArgs(
            seed=0,
            total_timesteps=40,
            out=str(tmp_path / "cf"),
            verbose=0,
            overrides={"car_following.n_envs": 2},
        ),
    )
    record = json.loads((path.parent / "run.json").read_text())
    assert record["args"]["n_envs"] == 2
    assert {p.name for p in (path.parent / "monitor").iterdir()} == {"0.monitor.csv", "1.monitor.csv"}


@pytest.mark.slow
def test_decision_script_and_bundle(modules: dict[str, Path], tmp_path: Path) -> None:
    path = train_decision(
        TrainArgs(seed=0, total_timesteps=40, out=str(tmp_path / "decision"), verbose=0),
        str(modules["car_following"]),
        str(modules["gap_adjustment"]),
    )
    record = json.loads((path.parent / "run.json").read_text())
    assert record["algorithm"] == "DQN" and record["env_id"] == "lane-change-decision-v0"
    assert record["env_profiles"] == stage_settings("fast", "decision").env_profiles
    # per-episode traffic profiles (here other ones): trained over, recorded, not in the env config
    profiles = [{"weight": 1.0, "env": {}}, {"weight": 1.0, "env": {"vehicles_count": 12}}]
    profiled = train_decision(
        TrainArgs(
            seed=0,
            total_timesteps=40,
            out=str(tmp_path / "profiled"),
            verbose=0,
            overrides={"decision.env_profiles": profiles},
        ),
        str(modules["car_following"]),
        str(modules["gap_adjustment"]),
    )
    record = json.loads((profiled.parent / "run.json").read_text())
    assert record["env_profiles"] == profiles and "vehicles_count" not in record["env_config"]
    with pytest.raises(FileNotFoundError, match="--gap-adjustment"):
        train_decision(
            TrainArgs(out=str(tmp_path / "x"), verbose=0), str(modules["car_following"]), "nope.zip"
        )


def test_loss_log_writes_the_learners_last_loss_at_its_steps(tmp_path: Path) -> None:
    path = tmp_path / "losses.csv"
    callback = LossLogCallback(path, every=2)
    model = SimpleNamespace(num_timesteps=0, logger=SimpleNamespace(name_to_value={}))
    callback.init_callback(model)  # type: ignore[arg-type]
    callback.on_training_start({}, {})
    for step, loss in enumerate([None, None, 0.5, 0.25, 0.125, 2.0], start=1):
        model.num_timesteps = 10 * step
        model.logger.name_to_value = {} if loss is None else {"train/loss": loss, "train/n_updates": 7.0}
        callback.on_step()
    callback.on_training_end()
    rows = list(csv.DictReader(path.open()))
    # Every 2nd call, and only once a loss exists: steps 40 (0.25) and 60 (2.0).
    assert [(int(r["timesteps"]), float(r["loss"])) for r in rows] == [(40, 0.25), (60, 2.0)]


@pytest.mark.slow
def test_same_seed_same_weights(tmp_path: Path) -> None:
    a = train_module("car_following", _args(tmp_path, "a"))
    b = train_module("car_following", _args(tmp_path, "b"))
    c = train_module("car_following", replace(_args(tmp_path, "c"), seed=1, total_timesteps=100))
    pa, pb, pc = (QuadraticQ.load(p).policy.state_dict() for p in (a, b, c))
    assert all(th.equal(pa[k], pb[k]) for k in pa)
    assert not all(th.equal(pa[k], pc[k]) for k in pa)


@pytest.mark.slow
def test_same_seed_same_weights_dqn_stage(tmp_path: Path) -> None:
    # The DQN path (dqn_kwargs, the baseline env factory, run_stage) through the flat baseline.
    early = {"flat_dqn.algo.learning_starts": 100}  # the preset's 1000 would cost ~1000 env steps
    a, b = (train_flat_dqn(replace(_args(tmp_path, n), total_timesteps=300, overrides=early)) for n in "ab")
    model_a, model_b = DQN.load(a), DQN.load(b)
    pa, pb = model_a.policy.state_dict(), model_b.policy.state_dict()
    assert all(th.equal(pa[k], pb[k]) for k in pa)
    # the equal weights carry the ~200 updates after learning_starts (100), not the initial ones
    assert model_a._n_updates == model_b._n_updates >= 190
    assert model_a.learning_starts == 100


def test_dqn_epsilon_runs_over_absolute_steps() -> None:
    assert dqn_exploration_fraction(20_000, 120_000) == pytest.approx(1 / 6)
    assert dqn_exploration_fraction(300_000, 1200) == 250.0  # not clamped to 1
    algo = {"exploration_initial_eps": 1.0, "exploration_final_eps": 0.1, "exploration_steps": 300_000}
    model = DQN("MlpPolicy", "CartPole-v1", **dqn_kwargs(algo, 1200))
    # After the 1200 steps of the run, epsilon has decayed by 1200 / 300,000 of the way only.
    assert model.exploration_schedule(0.0) == pytest.approx(1.0 - 0.9 * 1200 / 300_000)
    assert model.exploration_schedule(0.5) == pytest.approx(1.0 - 0.9 * 600 / 300_000)
    long = DQN("MlpPolicy", "CartPole-v1", **dqn_kwargs(algo, 600_000))
    assert long.exploration_schedule(0.5) == pytest.approx(0.1)  # reached at step 300,000, then held


@pytest.mark.parametrize(
    ("algo", "match"),
    [
        ({}, "exploration_steps"),
        ({"exploration_steps": 0}, "'exploration_steps' must be an int >= 1"),
        ({"exploration_steps": 1.5}, "'exploration_steps' must be an int >= 1"),
        ({"exploration_steps": True}, "'exploration_steps' must be an int >= 1"),
        ({"exploration_steps": 10, "exploration_fraction": 0.5}, "exploration_fraction"),
    ],
)
def test_dqn_kwargs_reject_bad_exploration(algo: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        dqn_kwargs(algo, 1000)
    with pytest.raises(ValueError, match="'total_timesteps' must be an int >= 1"):
        dqn_exploration_fraction(10, 0)


def test_every_preset_has_every_stage_in_one_schema() -> None:
    for preset in PRESETS:
        data = load_preset(preset)
        assert set(data) == {"env", *STAGES}
        for stage in STAGES:
            settings = stage_settings(preset, stage)
            assert settings.total_timesteps >= 1 and settings.reward_scale > 0
            if stage in ("decision", "flat_dqn"):
                assert settings.algo["exploration_steps"] >= 1
    # The flat baseline's env sums its macro step undiscounted: its config keeps the env's gamma.
    assert "gamma" not in stage_settings("fast", "flat_dqn").env_config
    assert stage_settings("fast", "decision").env_config["gamma"] == 0.99


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.pop("flat_dqn"), "section 'flat_dqn' missing"),
        (lambda d: d.update(turbo={}), r"unknown sections \['turbo'\]"),
        (lambda d: d["decision"].update(epsilon=0.1), r"stage 'decision': unknown keys \['epsilon'\]"),
        (lambda d: d["decision"].update(total_timesteps=0), "'total_timesteps' must be an int >= 1"),
        (lambda d: d["decision"].pop("algo"), "'algo' must be a mapping"),
        (lambda d: d["decision"].update(reward_scale=-1.0), "'reward_scale' must be a finite number > 0"),
        (
            lambda d: d["decision"].update(
                env_profiles=[{"weight": 1, "env": {}}, {"weight": -1, "env": {}}]
            ),
            r"stage 'decision': env_profiles\[1\].weight must be a finite number > 0",
        ),
        (lambda d: d["decision"].update(n_envs=0), "stage 'decision': 'n_envs' must be an int >= 1, got 0"),
        (lambda d: d["decision"].update(n_envs=True), "'n_envs' must be an int >= 1, got True"),
        (lambda d: d["car_following"].update(n_envs=2.0), "stage 'car_following': 'n_envs' must be an int"),
        (lambda d: d["car_following"].update(keep_budget=5.0), "'keep_budget' belongs to a decision stage"),
        (
            lambda d: d["decision"].update(keep_budget=-1.0),
            "stage 'decision': keep_budget must be None or a finite",
        ),
        (
            lambda d: d["decision"].update(keep_budget="5 s"),
            "stage 'decision': keep_budget must be None or a number",
        ),
        (
            lambda d: d["gap_adjustment"].update(bundle_env={"gap_alignment": 1.0}),
            "stage 'gap_adjustment': 'bundle_env' belongs to a decision stage",
        ),
        (
            lambda d: d["decision"].update(bundle_env={"vehicles_count": 12}),
            r"'bundle_env' keys \['vehicles_count'\] are not executor settings",
        ),
        (
            lambda d: d["decision"].update(bundle_env={"gap_alignment": 9.0}),
            r"'bundle_env': config 'gap_alignment' must be in \[0.1, 5.0\]",
        ),
        (lambda d: d["decision"].update(bundle_env=[1]), "'bundle_env' must be a mapping"),
    ],
)
def test_presets_reject_bad_sections(
    edit: Callable[[dict[str, Any]], object], match: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    data = load_preset("fast")
    edit(data)
    (tmp_path / "fast.yml").write_text(yaml.safe_dump(data))
    monkeypatch.setattr(presets, "HYPERPARAMS", tmp_path)
    with pytest.raises(ValueError, match=match):
        load_preset("fast")


def test_bundle_env_is_the_agents_and_not_the_training_envs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A decision stage's ``bundle_env`` goes into the bundle's env config only: the stage's (and
    every module stage's) training env config does not hold it; ``--set`` reaches it."""
    data = load_preset("fast")
    del data["decision"]["env"]["gap_alignment"]
    data["decision"]["bundle_env"] = {"gap_alignment": 1.0}
    (tmp_path / "fast.yml").write_text(yaml.safe_dump(data))
    monkeypatch.setattr(presets, "HYPERPARAMS", tmp_path)
    decision = stage_settings("fast", "decision")
    assert decision.bundle_env == {"gap_alignment": 1.0}
    assert decision.agent_env_config["gap_alignment"] == 1.0 and "gap_alignment" not in decision.env_config
    for stage in ("car_following", "gap_adjustment"):
        assert stage_settings("fast", stage).bundle_env is None
    changed = stage_settings("fast", "decision", overrides={"decision.bundle_env.gap_alignment": 2.0})
    assert changed.agent_env_config["gap_alignment"] == 2.0
    assert {**decision.agent_env_config, "gap_alignment": 2.0} == changed.agent_env_config


def test_the_fast_decision_layer_learns_with_the_alignment_and_the_modules_without() -> None:
    """The fast preset's decision stage trains with gap alignment and commitment on, so its bundle
    runs with what the layer learned on; the module stages (the gap module learns the command the
    alignment replaces) never see them."""
    decision = stage_settings("fast", "decision")
    assert decision.env_config["gap_alignment"] == 1.5 and decision.env_config["gap_commitment"] is True
    assert decision.agent_env_config == decision.env_config
    for stage in ("car_following", "gap_adjustment"):
        config = stage_settings("fast", stage).env_config
        assert "gap_alignment" not in config and "gap_commitment" not in config


def test_presets_hold_the_paper_values() -> None:
    paper = load_preset("paper")
    for stage in ("car_following", "gap_adjustment", "decision"):
        algo = paper[stage]["algo"]
        assert algo["learning_rate"] == 5e-4 and algo["buffer_size"] == 5000 and algo["batch_size"] == 64
        assert algo["exploration_initial_eps"] == 1.0 and algo["exploration_final_eps"] == 0.1
        assert algo["exploration_steps"] == 300_000
    qq = paper["car_following"]["algo"]["policy_kwargs"]
    assert qq["net_arch"] == {"a": [150], "b": [200, 200], "c": [150]} and qq["initial_c"] == -60.0
    env_config = stage_settings("paper", "decision").env_config
    assert env_config["gamma"] == paper["decision"]["algo"]["gamma"]  # the SMDP sums with the learner's gamma
    with pytest.raises(ValueError, match="unknown preset"):
        load_preset("turbo")


@pytest.mark.slow
def test_pipeline_cli_writes_a_loadable_bundle_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "pipe"
    command = [sys.executable, "-m", "train.pipeline", "--total-timesteps", "150", "--out", str(out)]
    subprocess.run([*command, "--verbose", "0"], cwd=ROOT, check=True, capture_output=True, timeout=300)
    agent = HierarchicalAgent.load(out / "bundle")
    assert agent.metadata["training_steps"] == {"car_following": 150, "gap_adjustment": 150, "decision": 150}
    assert "python -m train.pipeline" in agent.metadata["command"]
    decision = stage_settings("fast", "decision")
    assert decision.keep_budget is not None and agent.keep_budget == decision.keep_budget
    # the decision stage's env config (gap alignment and commitment among it) is the bundle's
    assert all(agent.env_config[k] == v for k, v in decision.agent_env_config.items())
    assert agent.env_config["gap_alignment"] == 1.5 and agent.env_config["gap_commitment"] is True
    assert (out / "bundle" / "logs" / "decision" / "episodes.csv").is_file()
    for stage in ("car_following", "gap_adjustment", "decision"):  # each stage's record travels too
        record = json.loads((out / "bundle" / "logs" / stage / "run.json").read_text())
        assert record == json.loads((out / stage / "run.json").read_text())

    def resume() -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*command, "--verbose", "0", "--resume"],
            cwd=ROOT,
            check=True,
            capture_output=True,
            text=True,
            timeout=300,
        )

    # --resume reuses every finished stage with the same settings, and only those
    models = {
        stage: (out / stage / "model.zip").read_bytes()
        for stage in ("car_following", "gap_adjustment", "decision")
    }
    rerun = resume()
    for stage, data in models.items():
        assert f"{stage}: reusing" in rerun.stdout
        assert (out / stage / "model.zip").read_bytes() == data
    agent = HierarchicalAgent.load(out / "bundle")
    assert set(agent.metadata["training_seconds"]) == {"car_following", "gap_adjustment", "decision"}

    args = TrainArgs(seed=0, total_timesteps=150, out=str(out))
    assert finished_stage(out / "car_following", "car_following", args, "QuadraticQ") is not None
    assert finished_stage(out / "decision", "decision", args, "DQN") is not None
    # another seed, budget, algorithm or env config, or no model: the stage is trained again
    assert finished_stage(out / "car_following", "car_following", replace(args, seed=1), "QuadraticQ") is None
    assert (
        finished_stage(
            out / "car_following", "car_following", replace(args, total_timesteps=300), "QuadraticQ"
        )
        is None
    )
    assert finished_stage(out / "car_following", "car_following", args, "TD3") is None
    changed = replace(args, env_config={"jerk_limit": 1.0})
    assert finished_stage(out / "car_following", "car_following", changed, "QuadraticQ") is None
    overridden = replace(args, overrides={"car_following.algo.learning_rate": 1e-3})
    assert finished_stage(out / "car_following", "car_following", overridden, "QuadraticQ") is None
    nine = [{"weight": 1.0, "env": {"vehicles_count": 9}}]
    profiled = replace(args, overrides={"decision.env_profiles": nine})
    assert finished_stage(out / "decision", "decision", profiled, "DQN") is None
    (out / "gap_adjustment" / "model.zip").unlink()
    assert finished_stage(out / "gap_adjustment", "gap_adjustment", args, "QuadraticQ") is None
    # a retrained module: the decision layer over it is trained again too
    rerun = resume()
    assert "car_following: reusing" in rerun.stdout
    assert "gap_adjustment: reusing" not in rerun.stdout and "decision: reusing" not in rerun.stdout

    # --modules-from: the bundle's modules, untouched, under a decision layer trained with another
    # env config; the provenance is in the metadata; a bundle of another seed is refused
    held = tmp_path / "held"
    config = '{"gap_selection": "held"}'
    subprocess.run(
        [
            *command[:-1],
            str(held),
            "--verbose",
            "0",
            "--modules-from",
            str(out / "bundle"),
            "--env-config",
            config,
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
        timeout=300,
    )
    source, agent = HierarchicalAgent.load(out / "bundle"), HierarchicalAgent.load(held / "bundle")
    assert not (held / "car_following").exists() and not (held / "gap_adjustment").exists()
    for stage in ("car_following", "gap_adjustment"):
        ours = getattr(agent, f"{stage}_model").policy.state_dict()
        theirs = getattr(source, f"{stage}_model").policy.state_dict()
        assert ours.keys() == theirs.keys() and all(th.equal(ours[k], theirs[k]) for k in ours)
        assert agent.metadata["training_seconds"][stage] == source.metadata["training_seconds"][stage]
    assert agent.env_config["gap_selection"] == "held" and source.env_config["gap_selection"] != "held"
    assert agent.metadata["modules_from"]["bundle"] == str(out / "bundle")
    assert f"--modules-from {out / 'bundle'}" in agent.metadata["command"]
    assert (held / "bundle" / "logs" / "car_following" / "episodes.csv").is_file()
    # the modules' records come from the source bundle, the decision layer's from this run
    for stage in ("car_following", "gap_adjustment"):
        assert (held / "bundle" / "logs" / stage / "run.json").read_text() == (
            out / "bundle" / "logs" / stage / "run.json"
        ).read_text()
    assert (held / "bundle" / "logs" / "decision" / "run.json").read_text() == (
        held / "decision" / "run.json"
    ).read_text()
    refused = subprocess.run(
        [*command[:-1], str(tmp_path / "other"), "--seed", "1", "--modules-from", str(out / "bundle")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert refused.returncode == 2 and "trained with seed 0, not --seed 1" in refused.stderr


@pytest.mark.slow
def test_set_overrides_preset_keys_and_names_bad_ones(tmp_path: Path) -> None:
    base = stage_settings("fast", "gap_adjustment")
    settings = stage_settings(
        "fast",
        "gap_adjustment",
        overrides={
            "gap_adjustment.algo.learning_rate": 1e-3,
            "gap_adjustment.algo.policy_kwargs.initial_c": -10.0,
            "gap_adjustment.total_timesteps": 7,
            "env.vehicles_count": 5,
        },
    )
    assert settings.algo["learning_rate"] == 1e-3 and base.algo["learning_rate"] == 5e-4
    assert settings.algo["policy_kwargs"]["initial_c"] == -10.0
    assert settings.algo["policy_kwargs"]["net_arch"] == base.algo["policy_kwargs"]["net_arch"]
    assert settings.total_timesteps == 7 and settings.env_config["vehicles_count"] == 5
    for key, match in [
        ("learning_rate", "expected '<section>.<key>'"),
        ("gap.algo.learning_rate", "unknown section 'gap'"),
        ("gap_adjustment.algos.learning_rate", "unknown stage key 'algos'"),
        ("gap_adjustment.algo", "name a key inside 'algo'"),
        ("gap_adjustment.total_timesteps.x", "holds a number"),
    ]:
        with pytest.raises(ValueError, match=match):
            stage_settings("fast", "gap_adjustment", overrides={key: 1})
    with pytest.raises(ValueError, match="'total_timesteps' must be an int >= 1"):
        stage_settings("fast", "gap_adjustment", overrides={"gap_adjustment.total_timesteps": 0})
    # the command line: --set KEY=VALUE (YAML value), recorded in run.json
    out = tmp_path / "cf"
    command = [sys.executable, "-m", "train.car_following", "--total-timesteps", "50", "--out", str(out)]
    subprocess.run(
        [
            *command,
            "--verbose",
            "0",
            "--set",
            "car_following.algo.learning_starts=10",
            "--set",
            "env.vehicles_count=4",
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
        timeout=300,
    )
    run = json.loads((out / "run.json").read_text())
    assert run["args"]["overrides"] == {"car_following.algo.learning_starts": 10, "env.vehicles_count": 4}
    assert run["hyperparameters"]["learning_starts"] == 10 and run["env_config"]["vehicles_count"] == 4
    bad = subprocess.run([*command, "--set", "nokey"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "expected KEY=VALUE" in bad.stderr


def test_a_bundle_path_inside_the_checkout_is_recorded_relative_to_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--modules-from`` given as an absolute path inside the working directory goes into the
    manifest's command and provenance relative to it (manifests trained here once read
    ``/work/main/models/...``); a path outside it, or a relative one, is kept as given."""
    from train.pipeline import portable_path

    (tmp_path / "models" / "seed-2").mkdir(parents=True)
    monkeypatch.chdir(tmp_path)
    assert portable_path(tmp_path / "models" / "seed-2") == str(Path("models") / "seed-2")
    assert portable_path(Path("models/seed-2")) == str(Path("models") / "seed-2")
    outside = tmp_path.parent / "elsewhere"
    assert portable_path(outside) == str(outside)
