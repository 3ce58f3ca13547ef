"""The whole training of the paper, in its order: the two modules, then the decision layer over them.

    python -m train.pipeline --seed 0 --preset fast --out runs/pipeline [--install]

Section IV.B: "We first train the longitudinal adjustment module under car-following and
lane-changing situations, and then train the decision-making layer while holding the parameter in
the controller layer fixed." Writes ``<out>/car_following``, ``<out>/gap_adjustment``,
``<out>/decision`` (each with its logs) and the agent bundle ``<out>/bundle`` (with a copy of the
logs under ``logs/<stage>/``); ``--resume`` reuses a stage already finished in ``<out>`` (its
``model.zip`` and a ``run.json`` with the same seed, preset, algorithm, budget and env config; the
decision layer only if both modules were reused too) and continues an unfinished stage from its
last checkpoint (with ``--checkpoint-freq``, :mod:`train.checkpoints`), so an interrupted pipeline
loses at most the steps since the last checkpoint; ``--modules-from BUNDLE`` takes the two modules
of an existing bundle (trained with the same seed and module algorithm) and trains only the
decision layer over them, for a decision-layer setting that the modules' tasks do not read;
``--install`` copies the bundle into the package (``highway_lc_hrl/pretrained/hrl-v0``), which is
how the shipped pretrained agent is made. ``--total-timesteps`` scales every stage's preset budget
to that many steps each (for quick runs).
"""

from __future__ import annotations

import json
import multiprocessing
import shlex
import shutil
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from highway_lc_hrl.files import pretrained_path
from highway_lc_hrl.hierarchy import HierarchicalAgent
from highway_lc_hrl.hierarchy.bundle import ALGORITHMS, BundleError, part_file
from train.checkpoints import stage_identity
from train.common import Timer, TrainArgs, args_from, argument_parser, settings_for, stage_args
from train.decision import train_decision
from train.longitudinal import MODULE_STAGES, train_module


def finished_stage(
    out: Path, stage: str, args: TrainArgs, algorithm: str, modules: Mapping[str, str] | None = None
) -> tuple[Path, float] | None:
    """The model and training time of ``stage`` if ``out`` holds a finished run of it with these settings.

    A stage counts as finished when ``out/model.zip`` and ``out/run.json`` exist and the run's
    :func:`~train.checkpoints.stage_identity` (the rule a checkpoint is resumed by: seed, preset,
    learner steps, ``--n-envs``, overrides, algorithm, env config and profiles, and for the decision
    layer the frozen modules by content) is this run's.

    :param out: the stage's directory (``<pipeline out>/<stage>``).
    :param stage: ``car_following``, ``gap_adjustment`` or ``decision``.
    :param args: this run's arguments.
    :param algorithm: the stage's learner (``QuadraticQ``, ``TD3``, ``DQN``).
    :param modules: the decision layer's module files by stage (None: not compared).
    :returns: (model path, seconds it took) or None when the stage must be trained.
    """
    model, record = out / "model.zip", out / "run.json"
    if not (model.is_file() and record.is_file()):
        return None
    run = json.loads(record.read_text())
    settings = settings_for(args, stage, algorithm)
    expected = {
        "algorithm": algorithm,
        "env_config": settings.env_config,
        "env_profiles": settings.env_profiles,
        "modules": dict(modules) if modules is not None else run.get("modules"),
    }
    try:
        recorded = stage_identity(
            TrainArgs(**{k: v for k, v in run.get("args", {}).items() if k != "extra"}),
            str(run.get("stage")),
            int(run.get("total_timesteps", -1)),
            run,
        )
    except (TypeError, ValueError, OSError):  # another format, or a module file gone since
        return None
    steps = args.total_timesteps or settings.total_timesteps
    same = recorded == stage_identity(stage_args(args, settings), stage, steps, expected)
    return (model, round(float(run.get("seconds", 0.0)), 1)) if same else None


def portable_path(path: Path) -> str:
    """``path`` as a manifest records it: relative to the working directory when it lies inside it
    (so that a bundle's command and provenance read the same on another checkout), else as given."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def bundle_modules(bundle: Path, args: TrainArgs, algorithm: str) -> tuple[dict[str, Path], dict[str, Any]]:
    """The two modules of an existing bundle, for a pipeline that trains only the decision layer.

    :param bundle: the bundle directory (``manifest.json`` and its parts).
    :param args: this run's arguments; the bundle's modules must have been trained with its seed.
    :param algorithm: this run's ``--module-algorithm``; the bundle's must be the same.
    :returns: (module file by stage, the bundle's provenance: path, command, parts' SHA-256, the
        modules' training steps and seconds).
    :raises BundleError: when the bundle or a module's file is missing or broken
        (:func:`~highway_lc_hrl.hierarchy.bundle.part_file`).
    :raises ValueError: when its seed or module algorithm is not this run's.
    """
    manifest = HierarchicalAgent.read_manifest(bundle)
    metadata = manifest.get("metadata", {})
    if metadata.get("module_algorithm") != algorithm:
        raise ValueError(
            f"--modules-from {str(bundle)!r}: its modules are {metadata.get('module_algorithm')!r}, "
            f"not --module-algorithm {algorithm!r}"
        )
    if metadata.get("seed") != args.seed:
        raise ValueError(
            f"--modules-from {str(bundle)!r}: its modules were trained with seed {metadata.get('seed')!r}, "
            f"not --seed {args.seed}"
        )
    parts = manifest["parts"]
    paths = {stage: part_file(bundle, manifest, stage) for stage in MODULE_STAGES}
    provenance = {
        "bundle": portable_path(bundle),
        "command": metadata.get("command"),
        "sha256": {stage: parts[stage]["sha256"] for stage in MODULE_STAGES},
        "training_steps": {stage: metadata.get("training_steps", {}).get(stage) for stage in MODULE_STAGES},
        "training_seconds": {
            stage: metadata.get("training_seconds", {}).get(stage) for stage in MODULE_STAGES
        },
    }
    return paths, provenance


def _timed_module(
    stage: str, args: TrainArgs, algorithm: str, callback: BaseCallback | None = None
) -> tuple[Path, float]:
    with Timer() as timer:
        path = train_module(stage, args, algorithm, callback=callback)
    return path, round(timer.seconds, 1)


def run_pipeline(
    args: TrainArgs,
    *,
    module_algorithm: str = "QuadraticQ",
    parallel: bool = False,
    resume: bool = False,
    modules_from: str | None = None,
    install_name: str | None = None,
    callback: BaseCallback | None = None,
) -> Path:
    """The whole pipeline (the command line's work): both modules, the decision layer, the bundle.

    :param args: the run's arguments (``out`` is the pipeline's directory).
    :param module_algorithm: the modules' learner, ``QuadraticQ`` or ``TD3``.
    :param parallel: train the two modules at once, in two processes.
    :param resume: reuse the stages already finished in ``out`` with the same settings, and continue
        an unfinished one from its last checkpoint (``--checkpoint-freq``; :mod:`train.checkpoints`);
        ``args.resume`` does the same.
    :param modules_from: a bundle whose two modules to reuse (train only the decision layer).
    :param install_name: copy the bundle into the package under this name (``""``: ``hrl-v0`` or
        ``td3-v0``); ``None``: not installed.
    :param callback: an SB3 callback added to every stage trained in this process (not to the
        modules trained in worker processes with ``parallel``), e.g. a sweep's reporter.
    :return: the bundle's directory (``<out>/bundle``).
    :raises BundleError: when ``modules_from`` is not a usable bundle (naming why).
    """
    resume = resume or args.resume
    args = replace(args, resume=resume)
    out = Path(args.out)
    seconds: dict[str, float] = {}
    steps: dict[str, int] = {}
    extra: dict[str, Any] = {}

    # 1-2. The adjustment modules, independent of each other: in two processes with --parallel
    # (or those of --modules-from).
    paths: dict[str, Path] = {}
    jobs = []
    if modules_from is not None:
        try:
            paths, provenance = bundle_modules(Path(modules_from), args, module_algorithm)
        except BundleError:
            raise
        except ValueError as exc:
            raise BundleError(str(exc)) from exc
        extra["modules_from"] = provenance
        for stage in MODULE_STAGES:
            print(f"{stage}: reusing {paths[stage]} (--modules-from)")
            seconds[stage] = provenance["training_seconds"][stage]
            steps[stage] = provenance["training_steps"][stage]
    else:
        for stage in MODULE_STAGES:
            done = finished_stage(out / stage, stage, args, module_algorithm) if resume else None
            if done is not None:
                paths[stage], seconds[stage] = done
                print(f"{stage}: reusing {done[0]} (--resume)")
            else:
                jobs.append((stage, replace(args, out=str(out / stage)), module_algorithm))
            steps[stage] = args.total_timesteps or settings_for(args, stage).total_timesteps
    if parallel and len(jobs) > 1:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=2, mp_context=context) as pool:
            futures = {job[0]: pool.submit(_timed_module, *job) for job in jobs}
            for stage, future in futures.items():
                paths[stage], seconds[stage] = future.result()
    else:
        for job in jobs:
            paths[job[0]], seconds[job[0]] = _timed_module(*job, callback=callback)

    # 3. The decision layer over the frozen modules (reused only over the same, reused, modules).
    module_files = {stage: str(paths[stage]) for stage in MODULE_STAGES}
    done = (
        finished_stage(out / "decision", "decision", args, "DQN", module_files)
        if resume and not jobs
        else None
    )
    if done is not None:
        decision_path, seconds["decision"] = done
        print(f"decision: reusing {decision_path} (--resume)")
    else:
        with Timer() as timer:
            decision_path = train_decision(
                replace(args, out=str(out / "decision")),
                str(paths["car_following"]),
                str(paths["gap_adjustment"]),
                module_algorithm,
                callback=callback,
            )
        seconds["decision"] = round(timer.seconds, 1)
    decision = settings_for(args, "decision")
    steps["decision"] = args.total_timesteps or decision.total_timesteps

    # 4. The bundle.
    module_class = ALGORITHMS[module_algorithm]
    agent = HierarchicalAgent(
        DQN.load(decision_path, device="cpu"),
        module_class.load(paths["car_following"], device="cpu"),
        module_class.load(paths["gap_adjustment"], device="cpu"),
        env_config=decision.agent_env_config,
        keep_budget=decision.keep_budget,
        metadata={
            "command": f"python -m train.pipeline --seed {args.seed} --preset {args.preset}"
            + (f" --total-timesteps {args.total_timesteps}" if args.total_timesteps else "")
            + (f" --n-envs {args.n_envs}" if args.n_envs is not None else "")
            + (f" --module-algorithm {module_algorithm}" if module_algorithm != "QuadraticQ" else "")
            + (" --parallel" if parallel else "")
            + (f" --env-config {shlex.quote(json.dumps(args.env_config))}" if args.env_config else "")
            + "".join(
                f" --set {shlex.quote(f'{key}={json.dumps(value)}')}" for key, value in args.overrides.items()
            )
            + (f" --modules-from {shlex.quote(portable_path(Path(modules_from)))}" if modules_from else ""),
            "module_algorithm": module_algorithm,
            "seed": args.seed,
            "preset": args.preset,
            "training_steps": steps,
            "training_seconds": seconds,
            **extra,
        },
    )
    bundle = agent.save(out / "bundle")
    # The training logs travel with the bundle, so that Fig. 6 can be drawn from a shipped agent,
    # and so does each stage's run.json (its command, settings and time).
    for stage in (*MODULE_STAGES, "decision"):
        from_bundle = modules_from is not None and stage in MODULE_STAGES
        logs = Path(modules_from) / "logs" / stage if from_bundle else out / stage / "logs"
        sources = {name: logs / name for name in ("episodes.csv", "losses.csv", "progress.csv")}
        sources["run.json"] = logs / "run.json" if from_bundle else out / stage / "run.json"
        for name, source in sources.items():
            if source.is_file():
                (bundle / "logs" / stage).mkdir(parents=True, exist_ok=True)
                shutil.copy2(source, bundle / "logs" / stage / name)
    print(f"bundle written to {bundle}; stage times [s]: {seconds}")
    if install_name is not None:
        default_name = "hrl-v0" if module_algorithm == "QuadraticQ" else "td3-v0"
        target = pretrained_path(install_name or default_name)
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(bundle, target)
        print(f"installed as {target}")
    return bundle


def main() -> None:
    """Command line: ``python -m train.pipeline --seed 0 --preset fast [--parallel] [--install]``."""
    parser = argument_parser(__doc__ or "")
    parser.add_argument(
        "--install", action="store_true", help="copy the bundle into highway_lc_hrl/pretrained"
    )
    parser.add_argument(
        "--module-algorithm",
        choices=("QuadraticQ", "TD3"),
        default="QuadraticQ",
        help="learner of the two modules (TD3: the baseline agent)",
    )
    parser.add_argument(
        "--install-name", default=None, help="name of the installed bundle (default hrl-v0, td3-v0)"
    )
    parser.add_argument(
        "--parallel", action="store_true", help="train the two modules at once, in two processes (2 cores)"
    )
    parser.add_argument(
        "--modules-from",
        default=None,
        help="bundle whose two modules (same seed, module algorithm) to reuse: train only the decision layer",
    )
    ns = parser.parse_args()
    args = args_from(ns, default_out="runs/pipeline")
    try:
        run_pipeline(
            args,
            module_algorithm=ns.module_algorithm,
            parallel=ns.parallel,
            resume=args.resume,
            modules_from=ns.modules_from,
            install_name=(ns.install_name or "") if ns.install else None,
        )
    except BundleError as exc:
        parser.error(str(exc))


if __name__ == "__main__":
    main()
