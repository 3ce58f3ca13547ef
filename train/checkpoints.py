"""Resumable checkpoints of a training stage: the learner, its replay buffer and what made them.

With ``--checkpoint-freq N`` a stage writes, every ``N`` learner calls (per env), a checkpoint
directory ``<out>/checkpoints/step-<k>/`` (``model.zip``; ``replay_buffer.pkl`` for off-policy
learners) and then, atomically, ``<out>/checkpoints/latest.json`` naming it, with the learner step
``k``, the wall time spent so far and the stage's identity (:func:`stage_identity`: stage,
algorithm, seed, preset, budget, envs, preset overrides, env config, the SHA-256 of the frozen
modules of a decision stage). Older checkpoint directories are removed once the new one is named, so a kill at
any moment leaves the last complete checkpoint.

With ``--resume`` (or the pipeline's and the sweep's resume) a stage whose ``latest.json`` has this
run's identity continues from that checkpoint instead of from scratch: the learner and its buffer
are loaded, the training envs and every generator are reseeded with ``1000 seed + k``, and learning
runs the remaining ``total - k`` steps with SB3's step counter and schedules (epsilon, learning
rate) continuing where they were. An interruption therefore loses at most the steps since the last
checkpoint. A resumed run is a deterministic function of (seed, checkpoint), but it is not the same
run as an uninterrupted one: the envs restart their episodes at the checkpoint.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from highway_lc_hrl.files import sha256

CHECKPOINT_DIR = "checkpoints"
LATEST = "latest.json"
MODEL = "model.zip"
REPLAY_BUFFER = "replay_buffer.pkl"


def stage_identity(args: Any, stage: str, total_timesteps: int, record: Mapping[str, Any]) -> dict[str, Any]:
    """What a checkpoint must have been made with to be resumed by this run.

    :param args: the run's :class:`~train.common.TrainArgs`.
    :param stage: the stage's name.
    :param total_timesteps: the stage's learner steps.
    :param record: the stage's ``run.json`` record (its ``algorithm``, ``env_config``,
        ``env_profiles``, ``modules``);
        the frozen modules of a decision stage count by their files' SHA-256, not their paths, so
        that a run moved to another directory still resumes.
    """
    modules = record.get("modules")
    # Profiles count only when a stage has them: the identity of a run without stays as it was.
    profiles = {"env_profiles": record["env_profiles"]} if record.get("env_profiles") else {}
    if isinstance(modules, Mapping):
        modules = {name: sha256(path) for name, path in sorted(modules.items())}
    return json.loads(
        json.dumps(
            {
                "stage": stage,
                "algorithm": record.get("algorithm"),
                "seed": args.seed,
                "preset": args.preset,
                "total_timesteps": total_timesteps,
                "n_envs": args.n_envs,
                "overrides": args.overrides,
                "env_config": record.get("env_config"),
                "modules": modules,
                **profiles,
            },
            default=str,
        )
    )


class ResumableCheckpoint(BaseCallback):
    """Writes a resumable checkpoint every ``every`` calls (see the module docstring).

    :param directory: the checkpoints' directory (``<out>/checkpoints``).
    :param every: learner calls (vectorised steps) between two checkpoints, >= 1.
    :param identity: the stage's :func:`stage_identity`, stored with each checkpoint.
    :param seconds_before: wall time [s] spent before this learning run (a resumed stage's).
    """

    def __init__(
        self, directory: Path, every: int, identity: Mapping[str, Any], seconds_before: float = 0.0
    ) -> None:
        super().__init__()
        if every < 1:
            raise ValueError(f"checkpoint every must be >= 1 learner calls, got {every!r}")
        self.directory = Path(directory)
        self.every = int(every)
        self.identity = dict(identity)
        self.seconds_before = float(seconds_before)

    def _on_training_start(self) -> None:
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            self.save()
        return True

    def save(self) -> Path:
        """Write the checkpoint of the learner's current step and name it in ``latest.json``."""
        steps = int(self.model.num_timesteps)
        self.directory.mkdir(parents=True, exist_ok=True)
        target = self.directory / f"step-{steps}"
        staging = self.directory / f".step-{steps}.partial"
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir()
        self.model.save(staging / MODEL)
        if isinstance(self.model, OffPolicyAlgorithm) and self.model.replay_buffer is not None:
            self.model.save_replay_buffer(staging / REPLAY_BUFFER)
        shutil.rmtree(target, ignore_errors=True)
        os.replace(staging, target)
        state = {
            "steps": steps,
            "directory": target.name,
            "seconds": round(self.seconds_before + time.perf_counter() - self.start, 1),
            "identity": self.identity,
        }
        partial = self.directory / f".{LATEST}.partial"
        partial.write_text(json.dumps(state, indent=2) + "\n")
        os.replace(partial, self.directory / LATEST)
        for old in self.directory.glob("step-*"):
            if old != target:
                shutil.rmtree(old, ignore_errors=True)
        return target


def latest_checkpoint(directory: Path, identity: Mapping[str, Any]) -> dict[str, Any] | None:
    """The state of the last complete checkpoint in ``directory`` if it was made with ``identity``.

    :return: ``latest.json``'s content (``steps``, ``directory``, ``seconds``, ``identity``), or
        ``None`` when there is none, it is unreadable, or another run's.
    """
    path = Path(directory) / LATEST
    try:
        state = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if not isinstance(state, dict) or state.get("identity") != dict(identity):
        return None
    if not (Path(directory) / str(state.get("directory")) / MODEL).is_file():
        return None
    return state


def resume_learner(
    model: BaseAlgorithm, directory: Path, state: Mapping[str, Any], seed: int
) -> BaseAlgorithm:
    """The learner of a checkpoint, on ``model``'s training env, its buffer loaded and reseeded.

    :param model: the freshly built learner (its class, env and device are the checkpoint's).
    :param directory: the checkpoints' directory.
    :param state: the checkpoint's state (:func:`latest_checkpoint`).
    :param seed: the run's seed; generators and envs are reseeded with ``1000 seed + steps``.
    """
    folder = Path(directory) / str(state["directory"])
    loaded = type(model).load(folder / MODEL, env=model.get_env(), device=model.device)
    buffer = folder / REPLAY_BUFFER
    if isinstance(loaded, OffPolicyAlgorithm) and buffer.is_file():
        loaded.load_replay_buffer(buffer)
    loaded.set_random_seed(1000 * seed + int(state["steps"]))
    return loaded
