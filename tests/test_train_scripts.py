"""The training scripts run end to end on tiny budgets, log what Fig. 6 needs, and are deterministic."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
import torch as th

from highway_lc_hrl import QuadraticQ
from highway_lc_hrl.hierarchy import HierarchicalAgent
from train.common import TrainArgs, load_preset, stage_settings
from train.decision import train_decision
from train.longitudinal import train_module

ROOT = Path(__file__).resolve().parents[1]
TINY = 1200  # > the fast preset's learning_starts (1000), so that the losses are logged


def _args(tmp: Path, name: str, **kw: object) -> TrainArgs:
    return TrainArgs(seed=0, total_timesteps=TINY, out=str(tmp / name), verbose=0, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def modules(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("modules")
    return {
        "car_following": train_module(
            "car_following", "car-following-v0", _args(tmp, "cf", eval_freq=150, eval_episodes=1)
        ),
        "gap_adjustment": train_module(
            "gap_adjustment", "gap-adjustment-v0", _args(tmp, "ga", checkpoint_freq=150)
        ),
    }


def test_module_scripts_write_model_logs_and_record(modules: dict[str, Path]) -> None:
    cf = modules["car_following"].parent
    assert QuadraticQ.load(modules["car_following"]).num_timesteps == TINY
    record = json.loads((cf / "run.json").read_text())
    assert record["total_timesteps"] == TINY and record["algorithm"] == "QuadraticQ"
    episodes = list(csv.DictReader((cf / "logs" / "episodes.csv").open()))
    losses = list(csv.DictReader((cf / "logs" / "losses.csv").open()))
    assert episodes and set(episodes[0]) == {"timesteps", "episode_return", "episode_length"}
    assert losses and float(losses[-1]["loss"]) >= 0
    assert (cf / "best" / "best_model.zip").is_file()  # --eval-freq keeps the best model
    assert list((modules["gap_adjustment"].parent / "checkpoints").glob("*.zip"))  # --checkpoint-freq


def test_decision_script_and_bundle(modules: dict[str, Path], tmp_path: Path) -> None:
    path = train_decision(
        TrainArgs(seed=0, total_timesteps=40, out=str(tmp_path / "decision"), verbose=0),
        str(modules["car_following"]),
        str(modules["gap_adjustment"]),
    )
    record = json.loads((path.parent / "run.json").read_text())
    assert record["algorithm"] == "DQN" and record["env_id"] == "lane-change-decision-v0"
    with pytest.raises(FileNotFoundError, match="--gap-adjustment"):
        train_decision(
            TrainArgs(out=str(tmp_path / "x"), verbose=0), str(modules["car_following"]), "nope.zip"
        )


def test_same_seed_same_weights(tmp_path: Path) -> None:
    a = train_module("car_following", "car-following-v0", _args(tmp_path, "a"))
    b = train_module("car_following", "car-following-v0", _args(tmp_path, "b"))
    c = train_module(
        "car_following", "car-following-v0", replace(_args(tmp_path, "c"), seed=1, total_timesteps=100)
    )
    pa, pb, pc = (QuadraticQ.load(p).policy.state_dict() for p in (a, b, c))
    assert all(th.equal(pa[k], pb[k]) for k in pa)
    assert not all(th.equal(pa[k], pc[k]) for k in pa)


def test_presets_hold_the_paper_values() -> None:
    paper = load_preset("paper")
    for stage in ("car_following", "gap_adjustment", "decision"):
        algo = paper[stage]["algo"]
        assert algo["learning_rate"] == 5e-4 and algo["buffer_size"] == 5000 and algo["batch_size"] == 64
        assert algo["exploration_initial_eps"] == 1.0 and algo["exploration_final_eps"] == 0.1
        assert algo["exploration_steps"] == 300_000
    qq = paper["car_following"]["algo"]["policy_kwargs"]
    assert qq["net_arch"] == {"a": [150], "b": [200, 200], "c": [150]} and qq["initial_c"] == -60.0
    env_config, _, _ = stage_settings("paper", "decision")
    assert env_config["gamma"] == paper["decision"]["algo"]["gamma"]  # the SMDP sums with the learner's gamma
    with pytest.raises(ValueError, match="unknown preset"):
        load_preset("turbo")


def test_pipeline_cli_writes_a_loadable_bundle(tmp_path: Path) -> None:
    out = tmp_path / "pipe"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "train.pipeline",
            "--total-timesteps",
            "150",
            "--out",
            str(out),
            "--verbose",
            "0",
        ],
        cwd=ROOT,
        check=True,
        capture_output=True,
        timeout=300,
    )
    agent = HierarchicalAgent.load(out / "bundle")
    assert agent.metadata["training_steps"] == {"car_following": 150, "gap_adjustment": 150, "decision": 150}
    assert "python -m train.pipeline" in agent.metadata["command"]
    assert (out / "bundle" / "logs" / "decision" / "episodes.csv").is_file()
