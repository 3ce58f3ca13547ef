"""Resumable checkpoints (train/checkpoints.py): a stage interrupted after a checkpoint continues
from it with its buffer and step counter, deterministically, and only with the same settings."""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from highway_lc_hrl import QuadraticQ
from train.common import TrainArgs
from train.longitudinal import train_module

TOTAL, EVERY, STOP = 300, 150, 250
EARLY = {"car_following.algo.learning_starts": 50}  # so that the 300 steps hold updates


class _StopAt(BaseCallback):
    """Raises at learner step ``at``: a kill in the middle of a stage."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


class _BufferAtStart(BaseCallback):
    """Records the learner's step and replay-buffer size when learning (re)starts."""

    def _on_training_start(self) -> None:
        self.start = (int(self.model.num_timesteps), int(self.model.replay_buffer.size()))  # type: ignore[attr-defined]

    def _on_step(self) -> bool:
        return True


def _args(out: Path, **kw: object) -> TrainArgs:
    base = TrainArgs(
        seed=0, total_timesteps=TOTAL, checkpoint_freq=EVERY, out=str(out), verbose=0, overrides=EARLY
    )
    return replace(base, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("interrupted") / "cf"
    with pytest.raises(KeyboardInterrupt):
        train_module("car_following", _args(out), callback=_StopAt(STOP))
    return out


def test_an_interrupted_stage_leaves_its_last_checkpoint(interrupted: Path) -> None:
    latest = json.loads((interrupted / "checkpoints" / "latest.json").read_text())
    assert latest["steps"] == 150 and latest["directory"] == "step-150"
    assert [p.name for p in (interrupted / "checkpoints").glob("step-*")] == ["step-150"]
    losses = [int(r["timesteps"]) for r in csv.DictReader((interrupted / "logs" / "losses.csv").open())]
    assert losses == [100, 200]  # a row written after the checkpoint
    assert not (interrupted / "model.zip").exists() and not (interrupted / "run.json").exists()


def test_resume_continues_from_the_checkpoint_with_its_buffer(interrupted: Path, tmp_path: Path) -> None:
    out = tmp_path / "cf"
    shutil.copytree(interrupted, out)
    probe = _BufferAtStart()
    path = train_module("car_following", _args(out, resume=True), callback=probe)
    # the step counter and the stored transitions came back: SB3 stores a step's transition after
    # that step's callbacks, so the checkpoint holds 149 of the 150 (one transition per resume lost)
    assert probe.start == (150, 149)
    assert QuadraticQ.load(path).num_timesteps == TOTAL
    record = json.loads((out / "run.json").read_text())
    assert record["resumed_from"] == 150 and record["total_timesteps"] == TOTAL
    # the logs keep their rows up to the checkpoint (not the interrupted run's row at 200) and go
    # on from it (a loss row every 100 learner calls of the resumed run)
    steps = [int(r["timesteps"]) for r in csv.DictReader((out / "logs" / "losses.csv").open())]
    assert steps == [100, 250]
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["steps"] == TOTAL  # 150 calls on


def test_resuming_is_deterministic(interrupted: Path, tmp_path: Path) -> None:
    weights = []
    for name in ("a", "b"):
        shutil.copytree(interrupted, tmp_path / name)
        path = train_module("car_following", _args(tmp_path / name, resume=True))
        weights.append(QuadraticQ.load(path).policy.state_dict())
    assert all(th.equal(weights[0][k], weights[1][k]) for k in weights[0])


def test_another_runs_checkpoint_is_not_resumed(interrupted: Path, tmp_path: Path) -> None:
    out = tmp_path / "cf"
    shutil.copytree(interrupted, out)
    probe = _BufferAtStart()
    train_module("car_following", _args(out, resume=True, seed=1), callback=probe)
    assert probe.start == (0, 0)  # another seed: trained from scratch
    assert json.loads((out / "run.json").read_text())["resumed_from"] is None
    # without --resume the checkpoint is not used either
    fresh = tmp_path / "fresh"
    shutil.copytree(interrupted, fresh)
    probe = _BufferAtStart()
    train_module("car_following", _args(fresh), callback=probe)
    assert probe.start == (0, 0)


@pytest.mark.parametrize("n_envs", [1, 2])
def test_the_decision_stage_resumes_with_its_smdp_buffer(tmp_path: Path, n_envs: int) -> None:
    """An interrupted decision stage resumes from its last checkpoint with its SMDP buffer, with
    one env and with the fast preset's two (``--checkpoint-freq`` counts vector steps)."""
    import gymnasium as gym

    from highway_lc_hrl.hierarchy import SMDPReplayBuffer
    from train.decision import train_decision

    env = gym.make("highway_lc_hrl:car-following-v0")
    for name in ("cf", "ga"):
        QuadraticQ("MlpPolicy", env, seed=0).save(tmp_path / f"{name}.zip")  # untrained modules
    modules = (str(tmp_path / "cf.zip"), str(tmp_path / "ga.zip"))
    args = TrainArgs(
        seed=0,
        total_timesteps=30 * n_envs,
        checkpoint_freq=10,
        out=str(tmp_path / "d"),
        verbose=0,
        n_envs=n_envs,
    )
    with pytest.raises(KeyboardInterrupt):
        train_decision(args, *modules, callback=_StopAt(15 * n_envs))
    probe = _BufferAtStart()
    train_decision(replace(args, resume=True), *modules, callback=probe)
    assert probe.start == (10 * n_envs, 9)
    assert isinstance(probe.model.replay_buffer, SMDPReplayBuffer)  # type: ignore[attr-defined]
    discounts = probe.model.replay_buffer.discounts[:9]  # type: ignore[attr-defined]
    assert ((discounts > 0) & (discounts < 1)).all()  # each macro step's gamma^k came back
    assert json.loads((tmp_path / "d" / "run.json").read_text())["resumed_from"] == 10 * n_envs
