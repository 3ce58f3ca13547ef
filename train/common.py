"""Shared plumbing of the training scripts: arguments, vectorised envs, callbacks, logs, run_stage.

Each stage script reads top to bottom: parse :class:`TrainArgs`, load the stage's section of the
preset (``train/hyperparams/<preset>.yml``, one schema for every stage: :mod:`train.presets`), build
the vectorised env (:class:`EnvFactory`, :func:`make_vec_env`), the learner, then
:func:`run_stage` learns, saves ``model.zip`` and writes ``run.json``. Seeds: training env ``i`` of
a run with ``--seed s`` is seeded ``1000 s + i``, its evaluation env ``1000 s + 999``;
``python -m evaluate`` uses seeds from 10^6 on, disjoint from both.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from train.checkpoints import (
    CHECKPOINT_DIR,
    ResumableCheckpoint,
    latest_checkpoint,
    resume_learner,
    stage_identity,
)
from train.presets import PRESETS, StageSettings, stage_settings

EVAL_SEED_OFFSET = 999


@dataclass
class TrainArgs:
    """Command-line arguments shared by every stage.

    :param seed: master seed of the run.
    :param preset: hyperparameter preset, a file ``train/hyperparams/<preset>.yml``.
    :param total_timesteps: learner steps; ``None`` takes the preset's.
    :param n_envs: parallel training envs of every stage (``SubprocVecEnv`` when > 1); ``None``
        takes each stage's preset ``n_envs`` (1 where it sets none). A stage function replaces it by
        the resolved number (:func:`stage_args`), which ``run.json`` and the checkpoints record.
    :param tensorboard_log: tensorboard directory, or ``None``.
    :param progress_bar: show SB3's progress bar.
    :param eval_freq: evaluate every this many learner steps (per env) and keep the best model; 0 off.
    :param eval_episodes: episodes per evaluation.
    :param checkpoint_freq: save a resumable checkpoint every this many learner steps (per env);
        0 off (:mod:`train.checkpoints`).
    :param resume: continue from the stage's last checkpoint in ``<out>/checkpoints`` when it was
        made with this run's settings (else train from scratch).
    :param out: output directory of the stage.
    :param device: torch device.
    :param verbose: SB3 verbosity.
    :param env_config: env config keys merged over every stage's preset ``env`` (``--env-config``),
        e.g. ``{"decision_space": "paper"}`` for the paper's binary decision.
    :param overrides: preset keys set over the preset file (``--set KEY=VALUE``), dotted:
        ``gap_adjustment.algo.learning_rate``, ``decision.total_timesteps``, ``env.vehicles_count``
        (:func:`train.presets.apply_overrides`).
    """

    seed: int = 0
    preset: str = "fast"
    total_timesteps: int | None = None
    n_envs: int | None = None
    tensorboard_log: str | None = None
    progress_bar: bool = False
    eval_freq: int = 0
    eval_episodes: int = 10
    checkpoint_freq: int = 0
    resume: bool = False
    out: str = "runs/default"
    device: str = "cpu"
    verbose: int = 1
    env_config: dict[str, Any] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)


def argument_parser(description: str) -> argparse.ArgumentParser:
    """The parser of :class:`TrainArgs`' options."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--preset", choices=PRESETS, default="fast")
    p.add_argument("--total-timesteps", type=int, default=None)
    p.add_argument(
        "--n-envs",
        type=int,
        default=None,
        help="training envs of every stage (default: each stage's preset n_envs, 1 where it sets none)",
    )
    p.add_argument("--tensorboard-log", default=None)
    p.add_argument("--progress-bar", action="store_true")
    p.add_argument("--eval-freq", type=int, default=0)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument(
        "--checkpoint-freq", type=int, default=0, help="learner steps between two resumable checkpoints"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="reuse finished stages in --out and continue an unfinished one from its last checkpoint",
    )
    p.add_argument("--out", default=None)
    p.add_argument("--device", default="cpu")
    p.add_argument("--verbose", type=int, default=1)
    p.add_argument(
        "--env-config",
        type=_json_object,
        default={},
        help='JSON object of env config keys over the preset\'s, e.g. \'{"decision_space": "paper"}\'',
    )
    p.add_argument(
        "--set",
        dest="overrides",
        type=_override,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a preset key over the preset file (YAML value), e.g. gap_adjustment.algo.learning_rate=1e-3",
    )
    return p


def _override(text: str) -> tuple[str, Any]:
    """``--set KEY=VALUE``: a dotted preset key and a YAML value."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise argparse.ArgumentTypeError(f"{key}: value {value!r} is not YAML: {exc}") from exc


def _json_object(text: str) -> dict[str, Any]:
    """``--env-config``: a JSON object (``argparse`` reports the error, exit code 2)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON: {exc}") from exc
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object of config keys, got {text!r}")
    return value


def settings_for(args: TrainArgs, stage: str, algorithm: str = "QuadraticQ") -> StageSettings:
    """:func:`train.presets.stage_settings` with ``args.env_config`` merged over the env config.

    The stage's env validates the merged config when it is built, before any learning: a bad key or
    value raises ``ValueError`` naming it.

    :raises ValueError: for an unknown stage.
    """
    settings = stage_settings(args.preset, stage, algorithm, args.overrides)
    return settings._replace(
        env_config=merge_env_keys(settings.env_config, args.env_config),
        n_envs=args.n_envs if args.n_envs is not None else settings.n_envs,
    )


def stage_args(args: TrainArgs, settings: StageSettings) -> TrainArgs:
    """``args`` with ``n_envs`` resolved to the stage's (:func:`settings_for`): what the stage runs
    with and records."""
    return replace(args, n_envs=settings.n_envs)


def merge_env_keys(config: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of the env keys ``config`` with ``update``'s over them; a nested mapping (``observation``,
    ``rss``, ...) present in both is merged key by key, as the env's own ``configure`` does.

    :param config: env config keys (not changed).
    :param update: keys to set over them (not changed).
    """
    merged = copy.deepcopy(dict(config))
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = {**merged[key], **copy.deepcopy(dict(value))}
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def args_from(namespace: argparse.Namespace, default_out: str) -> TrainArgs:
    """:class:`TrainArgs` from parsed options (unknown extras go to ``extra``)."""
    known = {f for f in TrainArgs.__dataclass_fields__ if f != "extra"}
    values = {k: v for k, v in vars(namespace).items() if k in known}
    if "overrides" in values:
        values["overrides"] = dict(values["overrides"])
    extra = {k: v for k, v in vars(namespace).items() if k not in known}
    if values.get("out") is None:
        values["out"] = default_out
    args = TrainArgs(**values, extra=extra)
    if args.n_envs is not None and args.n_envs < 1:
        raise ValueError(f"--n-envs must be >= 1, got {args.n_envs}")
    if args.total_timesteps is not None and args.total_timesteps < 1:
        raise ValueError(f"--total-timesteps must be >= 1, got {args.total_timesteps}")
    return args


class EnvFactory:
    """Picklable ``index -> env`` (for ``SubprocVecEnv``): one registered env with a fixed config.

    :param env_id: gym id with its module, e.g. ``highway_lc_hrl:car-following-v0`` (:attr:`Stage.gym_id`).
    :param config: the env config (``config=`` of ``gym.make``).
    :param modules: for ``lane-change-decision-v0``: the frozen longitudinal modules, paths of the
        ``car_following`` and ``gap_adjustment`` models (loaded in the process that builds the env).
    :param module_algorithm: the modules' class, a key of ``highway_lc_hrl.hierarchy.bundle.ALGORITHMS``.
    :param profiles: per-episode config profiles of the env (:class:`train.env_profiles.EnvProfiles`);
        None or empty: every episode under ``config``.
    """

    def __init__(
        self,
        env_id: str,
        config: Mapping[str, Any],
        modules: Mapping[str, str] | None = None,
        module_algorithm: str = "QuadraticQ",
        profiles: Sequence[Mapping[str, Any]] | None = None,
    ) -> None:
        if modules is not None and set(modules) != {"car_following", "gap_adjustment"}:
            raise ValueError(f"modules must name 'car_following' and 'gap_adjustment', got {sorted(modules)}")
        self.env_id = env_id
        self.config = dict(config)
        self.modules = dict(modules) if modules is not None else None
        self.module_algorithm = module_algorithm
        self.profiles = [dict(p) for p in profiles] if profiles else []

    def __call__(self, index: int = 0) -> gym.Env:
        kwargs: dict[str, Any] = {}
        if self.modules is not None:
            from highway_lc_hrl.hierarchy import LongitudinalModule
            from highway_lc_hrl.hierarchy.bundle import ALGORITHMS

            cls = ALGORITHMS[self.module_algorithm]
            for name, path in self.modules.items():
                kwargs[f"{name}_policy"] = LongitudinalModule(cls.load(path, device="cpu"))
        env = gym.make(self.env_id, config=self.config, **kwargs)
        if self.profiles:
            from train.env_profiles import EnvProfiles

            env = EnvProfiles(env, self.profiles)
        return env


def setup_torch(seed: int) -> None:
    """One torch thread (2-core machines: more made small runs erratic) and all seeds set."""
    th.set_num_threads(1)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    set_random_seed(seed)


def learner_kwargs(args: TrainArgs) -> dict[str, Any]:
    """The learner arguments every stage takes from the command line: seed, device, verbosity."""
    return {"seed": args.seed, "device": args.device, "verbose": args.verbose}


def make_vec_env(
    env_fn: Callable[[int], gym.Env],
    n_envs: int,
    seed: int,
    monitor_dir: Path | None,
    reward_scale: float = 1.0,
) -> VecEnv:
    """``n_envs`` monitored envs seeded ``1000 seed + i`` (``SubprocVecEnv`` when ``n_envs`` > 1).

    :param env_fn: builds one env given its index (must be picklable for subprocesses).
    :param monitor_dir: where the Monitor CSVs go (``None``: not written).
    :param reward_scale: multiplies the rewards the learner sees; the Monitor (and so the logs of
        Fig. 6) records the unscaled ones.
    """
    if monitor_dir is not None:
        monitor_dir.mkdir(parents=True, exist_ok=True)
    if not (math.isfinite(reward_scale) and reward_scale > 0):
        raise ValueError(f"reward_scale must be > 0, got {reward_scale!r}")

    def thunk(i: int) -> Callable[[], gym.Env]:
        def make() -> gym.Env:
            th.set_num_threads(1)
            env = env_fn(i)
            env = Monitor(env, str(monitor_dir / str(i)) if monitor_dir is not None else None)
            if reward_scale != 1.0:
                env = gym.wrappers.TransformReward(env, lambda r: reward_scale * float(r))
            env.reset(seed=1000 * seed + i)
            env.action_space.seed(1000 * seed + i)
            return env

        return make

    fns = [thunk(i) for i in range(n_envs)]
    vec: VecEnv = SubprocVecEnv(fns, start_method="spawn") if n_envs > 1 else DummyVecEnv(fns)
    vec.seed(1000 * seed)
    return vec


class CsvLogCallback(BaseCallback):
    """Base of the Fig. 6 logs: a CSV file opened at the start of training, closed at its end.

    :param path: the CSV file (its directory is made).
    :param header: the CSV header line, without newline.
    :param resumed_from: the learner step a resumed run continues from: the file keeps its rows up
        to that step (the first column) and goes on after them; ``None``: a new file.
    """

    def __init__(self, path: Path, header: str, resumed_from: int | None = None) -> None:
        super().__init__()
        self.path = path
        self.header = header
        self.resumed_from = resumed_from

    def _on_training_start(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        kept: list[str] = []
        if self.resumed_from is not None and self.path.is_file():
            rows = self.path.read_text().splitlines()[1:]
            kept = [row for row in rows if int(row.split(",", 1)[0]) <= self.resumed_from]
        self._file = self.path.open("w", buffering=1)
        self._file.write("\n".join([self.header, *kept]) + "\n")

    def _on_training_end(self) -> None:
        self._file.close()


class EpisodeLogCallback(CsvLogCallback):
    """Writes ``episodes.csv``: learner step, episode return and length, for Fig. 6.

    :param path: the CSV file.
    """

    def __init__(self, path: Path, resumed_from: int | None = None) -> None:
        super().__init__(path, "timesteps,episode_return,episode_length", resumed_from)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            episode = info.get("episode")
            if episode is not None:
                self._file.write(f"{self.num_timesteps},{episode['r']:.6g},{episode['l']}\n")
        return True


class LossLogCallback(CsvLogCallback):
    """Writes ``losses.csv``: learner step and the last ``train/loss``, for Fig. 6.

    :param path: the CSV file.
    :param every: write a row every this many callback calls (vectorised steps), when a loss exists.
    """

    def __init__(self, path: Path, every: int = 100, resumed_from: int | None = None) -> None:
        super().__init__(path, "timesteps,loss", resumed_from)
        self.every = every

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            loss = self.model.logger.name_to_value.get("train/loss")
            if loss is not None:
                self._file.write(f"{self.num_timesteps},{loss:.6g}\n")
        return True


def callbacks(
    args: TrainArgs,
    out: Path,
    eval_env_fn: Callable[[], gym.Env] | None,
    extra: BaseCallback | None = None,
    checkpoint: ResumableCheckpoint | None = None,
    resumed_from: int | None = None,
) -> CallbackList:
    """Fig. 6 logs, plus evaluation (best model kept) and ``checkpoint`` when asked for, and ``extra``.

    :param resumed_from: the learner step a resumed run continues from (the logs keep their rows
        up to it).
    """
    items: list[BaseCallback] = [
        EpisodeLogCallback(out / "logs" / "episodes.csv", resumed_from=resumed_from),
        LossLogCallback(out / "logs" / "losses.csv", resumed_from=resumed_from),
    ]
    if args.eval_freq > 0 and eval_env_fn is not None:
        eval_env = Monitor(eval_env_fn())
        eval_env.reset(seed=1000 * args.seed + EVAL_SEED_OFFSET)
        items.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=args.eval_episodes,
                eval_freq=args.eval_freq,
                best_model_save_path=str(out / "best"),
                log_path=str(out / "eval"),
                deterministic=True,
                verbose=0,
            )
        )
    if checkpoint is not None:
        items.append(checkpoint)
    if extra is not None:
        items.append(extra)
    return CallbackList(items)


def configure_logger(model: BaseAlgorithm, args: TrainArgs, out: Path, name: str) -> None:
    """stdout + ``progress.csv`` (+ tensorboard) for the model."""
    formats = ["csv"] + (["stdout"] if args.verbose > 0 else [])
    folder = out / "logs"
    if args.tensorboard_log:
        formats.append("tensorboard")
        folder_tb = Path(args.tensorboard_log) / name
        folder_tb.mkdir(parents=True, exist_ok=True)
        logger = configure(str(folder), formats[:-1])
        tb = configure(str(folder_tb), ["tensorboard"])
        logger.output_formats.extend(tb.output_formats)
    else:
        logger = configure(str(folder), formats)
    model.set_logger(logger)


def run_stage(
    model: BaseAlgorithm,
    args: TrainArgs,
    stage: str,
    total_timesteps: int,
    eval_env_fn: Callable[[], gym.Env] | None,
    record: Mapping[str, Any],
    callback: BaseCallback | None = None,
) -> Path:
    """Learn, save ``<out>/model.zip`` and write ``<out>/run.json``: the tail every stage shares.

    Logs to ``<out>/logs`` (``progress.csv``, ``episodes.csv``, ``losses.csv``; tensorboard under
    ``<tensorboard_log>/<stage>``), keeps the best model when ``args`` asks, writes resumable
    checkpoints every ``args.checkpoint_freq`` steps and, with ``args.resume``, continues from the
    last one this run's settings made (:mod:`train.checkpoints`); closes the model's training env
    once learning is over.

    :param model: the learner, built on its training env.
    :param args: the run's arguments (``out`` is the stage's directory).
    :param stage: the stage's name (logger and tensorboard run name, ``run.json``'s ``stage``).
    :param total_timesteps: learner steps.
    :param eval_env_fn: builds the evaluation env (``--eval-freq``), or ``None``.
    :param record: what else ``run.json`` holds (env id and config, algorithm, hyperparameters, ...).
    :param callback: one more SB3 callback (a sweep's reporter, ...), called after the others.
    :returns: the saved model's path.
    """
    out = Path(args.out)
    identity = stage_identity(args, stage, total_timesteps, record)
    state = latest_checkpoint(out / CHECKPOINT_DIR, identity) if args.resume else None
    if state is not None:
        model = resume_learner(model, out / CHECKPOINT_DIR, state, args.seed)
        print(f"{stage}: resuming from {out / CHECKPOINT_DIR / state['directory']} (step {state['steps']})")
    resumed_from = None if state is None else int(state["steps"])
    seconds_before = 0.0 if state is None else float(state["seconds"])
    checkpoint = None
    if args.checkpoint_freq > 0:
        checkpoint = ResumableCheckpoint(out / CHECKPOINT_DIR, args.checkpoint_freq, identity, seconds_before)
    configure_logger(model, args, out, stage)
    with Timer() as timer:
        remaining = total_timesteps - int(model.num_timesteps)
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=callbacks(args, out, eval_env_fn, callback, checkpoint, resumed_from),
                progress_bar=args.progress_bar,
                tb_log_name=stage,
                reset_num_timesteps=state is None,
            )
    env = model.get_env()
    if env is not None:
        env.close()
    path = out / "model.zip"
    model.save(path)
    write_run_record(
        out,
        args,
        {
            "stage": stage,
            **record,
            "total_timesteps": total_timesteps,
            "seconds": seconds_before + timer.seconds,
            "resumed_from": resumed_from,
            "model": str(path),
        },
    )
    return path


def write_run_record(out: Path, args: TrainArgs, record: dict[str, Any]) -> None:
    """``run.json``: the arguments and what the stage produced."""
    out.mkdir(parents=True, exist_ok=True)
    data = {"args": asdict(args), **record}
    (out / "run.json").write_text(json.dumps(data, indent=2, default=str) + "\n")


class Timer:
    """Wall-clock seconds of a block."""

    def __enter__(self) -> Timer:
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.seconds = time.perf_counter() - self.start
