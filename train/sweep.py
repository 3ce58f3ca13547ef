"""Sweeps on Ray Tune: seeds x presets x hyperparameters, resumable, one results table.

    python -m train.sweep train/sweeps/seeds.yml                 # a local Ray on this machine
    python -m train.sweep train/sweeps/seeds.yml --resume        # continue an interrupted sweep
    python -m train.sweep train/sweeps/seeds.yml --address auto  # an existing cluster

A spec (YAML, :data:`train.sweep_spec.SPEC_KEYS`, checked by :func:`train.sweep_spec.load_spec`)
names what one trial trains (``target``: a module stage, the decision layer over an existing
bundle's modules (``modules_from``; ``{seed}`` in it stands for the trial's seed), or the whole
``pipeline``), the ``preset``, the
``seeds`` and an optional search ``space`` over the preset's keys (the dotted keys of
``--set``, :func:`train.presets.apply_overrides`), each ``{grid: [...]}``, ``{choice: [...]}``,
``{uniform: [lo, hi]}``, ``{loguniform: [lo, hi]}`` or ``{randint: [lo, hi]}``. The ``searcher``
is ``grid`` (every combination, every seed), ``random`` (``num_samples`` draws, every seed) or
``optuna`` (Optuna's TPE through Ray Tune, one seed); ``scheduler: {type: asha, ...}`` stops poor
trials early on ``metric``.

Each trial is one training run through the same code as ``train.pipeline`` / ``train.<stage>``
(:func:`train.pipeline.run_pipeline`, :func:`train.longitudinal.train_module`,
:func:`train.decision.train_decision`), in ``<out>/<name>/trials/<trial id>/``. It reports, every
``report_every`` learner steps, the training episodes finished since the last report
(``episode_return``, ``success_rate``, ``collision_rate``: what ASHA ranks on), then once at the
end the greedy evaluation of what it made: the bundle of a pipeline or decision trial with the
project's evaluation (``evaluate.core.run_episodes``, scenario ``nominal``), a module on its own
stage env; ``eval_episodes`` episodes seeded :data:`SWEEP_EVAL_SEED` + i, disjoint from the
training seeds (< 10^6), the report's (10^6 + i), development (3 * 10^6 + i) and falsification
(5 * 10^6 + i) seeds.

Resuming (``--resume``) restores Tune's experiment state: finished trials are not run again; an
unfinished trial restarts in its own directory, where the stages it had finished are reused (the
pipeline's ``--resume`` rule, :func:`train.pipeline.finished_stage`) and the stage that was running
continues from its last checkpoint (every ``report_every`` learner steps, :mod:`train.checkpoints`):
an interruption loses at most ``report_every`` steps of each unfinished trial.

Results: ``<out>/<name>/results.csv`` (one row per trial) and ``results.md`` (the trials, then per
configuration the mean, standard deviation, min and max over seeds).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.callbacks import BaseCallback

from train.presets import STAGES
from train.sweep_spec import METRICS, SWEEP_EVAL_SEED, SweepSpec, load_spec

REPO = Path(__file__).resolve().parents[1]


class TuneReporter(BaseCallback):
    """Reports the training episodes finished since the last report, every ``every`` learner steps.

    :param every: learner steps between two reports (per stage: the count restarts with each).
    :param report: ``report(metrics)``: ``ray.tune.report`` in a trial.
    :param target: the trial's target (``car_following`` counts an episode without collision as a
        success; the other stages a completed lane change without collision).
    """

    def __init__(self, every: int, report: Any, target: str) -> None:
        super().__init__()
        self.every = every
        self.report_fn = report
        self.target = target
        self.returns: list[float] = []
        self.successes: list[bool] = []
        self.collisions: list[bool] = []
        self.stage = ""

    def _on_training_start(self) -> None:
        self.stage = type(self.model).__name__

    def _on_step(self) -> bool:
        for done, info in zip(self.locals.get("dones", []), self.locals.get("infos", []), strict=False):
            if done and "episode" in info:
                crashed = bool(info.get("crashed", False))
                self.returns.append(float(info["episode"]["r"]))
                self.collisions.append(crashed)
                completed = bool(info.get("lane_change_completed", False))
                self.successes.append(
                    not crashed if self.target == "car_following" else completed and not crashed
                )
        if self.n_calls % self.every == 0 and self.returns:
            self.report_fn(
                {
                    "final": False,
                    "learner": self.stage,
                    "timesteps": int(self.num_timesteps),
                    "episodes": len(self.returns),
                    "episode_return": statistics.fmean(self.returns),
                    "success_rate": statistics.fmean(self.successes),
                    "collision_rate": statistics.fmean(self.collisions),
                }
            )
            self.returns, self.successes, self.collisions = [], [], []
        return True


def evaluate_module(
    stage: str, model_path: Path, env_config: Mapping[str, Any], episodes: int, algorithm: str
) -> dict[str, float]:
    """Greedy episodes of a module on its stage env, seeded :data:`SWEEP_EVAL_SEED` + i.

    :return: ``episode_return`` (mean), ``success_rate`` and ``collision_rate`` (fractions).
    """
    import gymnasium as gym

    from highway_lc_hrl.hierarchy.bundle import ALGORITHMS

    model = ALGORITHMS[algorithm].load(model_path, device="cpu")
    env = gym.make(STAGES[stage].gym_id, config=dict(env_config))
    returns, successes, collisions = [], [], []
    for i in range(episodes):
        obs, info = env.reset(seed=SWEEP_EVAL_SEED + i)
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        crashed = bool(info.get("crashed", False))
        completed = bool(info.get("lane_change_completed", False))
        returns.append(total)
        collisions.append(crashed)
        successes.append(not crashed if stage == "car_following" else completed and not crashed)
    env.close()
    return {
        "episode_return": statistics.fmean(returns),
        "success_rate": statistics.fmean(successes),
        "collision_rate": statistics.fmean(collisions),
    }


def evaluate_bundle(bundle: Path, episodes: int) -> dict[str, float]:
    """The project's evaluation of a bundle (agent ``hrl``, scenario ``nominal``), seeds
    :data:`SWEEP_EVAL_SEED` + i."""
    from evaluate.agents import build_agent
    from evaluate.core import run_episodes

    results = run_episodes(build_agent("hrl", bundle), "nominal", episodes, SWEEP_EVAL_SEED)
    return {
        "episode_return": statistics.fmean(r.episode_return for r in results),
        "success_rate": statistics.fmean(r.lane_change_success for r in results),
        "collision_rate": statistics.fmean(r.collision for r in results),
    }


def run_trial(config: Mapping[str, Any], report: Any, trial_dir: Path) -> dict[str, Any]:
    """One trial: train ``config["target"]`` with ``config["seed"]`` and ``config["params"]``,
    report along the way, evaluate, return (and report) the final metrics.

    :param config: ``seed``, ``params`` (dotted preset key -> value) and the spec's fields
        (``spec``, a mapping).
    :param report: ``report(metrics)``.
    :param trial_dir: the trial's directory (kept across a resume).
    """
    from train.common import TrainArgs, setup_torch
    from train.longitudinal import train_module
    from train.pipeline import finished_stage, run_pipeline

    spec = load_spec(config["spec"])
    args = TrainArgs(
        seed=int(config["seed"]),
        preset=spec.preset,
        total_timesteps=spec.total_timesteps,
        out=str(trial_dir / "run"),
        checkpoint_freq=spec.report_every,
        resume=True,
        verbose=0,
        env_config=dict(spec.env_config),
        overrides=dict(config.get("params") or {}),
    )
    setup_torch(args.seed)
    reporter = TuneReporter(spec.report_every, report, spec.target)
    start = time.perf_counter()
    if spec.target in ("pipeline", "decision"):
        # a decision trial is the pipeline over its bundle's modules (``train.pipeline
        # --modules-from``): the same decision stage, and a bundle with the command line's provenance
        modules_from = spec.modules_for(args.seed) if spec.target == "decision" else None
        model = run_pipeline(
            args,
            module_algorithm=spec.module_algorithm,
            resume=True,
            modules_from=modules_from,
            callback=reporter,
        )
        metrics = evaluate_bundle(model, spec.eval_episodes)
    else:
        from train.common import settings_for

        done = finished_stage(Path(args.out), spec.target, args, spec.module_algorithm)
        model = done[0] if done else train_module(spec.target, args, spec.module_algorithm, callback=reporter)
        env_config = settings_for(args, spec.target, spec.module_algorithm).env_config
        metrics = evaluate_module(spec.target, model, env_config, spec.eval_episodes, spec.module_algorithm)
    final = {
        "final": True,
        **metrics,
        "episodes": spec.eval_episodes,
        "seconds": round(time.perf_counter() - start, 1),
        "model": str(model),
    }
    (trial_dir / "final.json").write_text(
        json.dumps({"seed": args.seed, "params": args.overrides, **final}, indent=2) + "\n"
    )
    report(final)
    return final


def _trainable(config: dict[str, Any]) -> None:
    """The Ray Tune function trainable (one trial; see :func:`run_trial`)."""
    from ray import tune

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    trial_dir = Path(config["sweep_dir"]) / "trials" / tune.get_context().get_trial_id()
    trial_dir.mkdir(parents=True, exist_ok=True)
    run_trial(config, tune.report, trial_dir)


# ---------------------------------------------------------------------------------------- a sweep
def param_space(spec: SweepSpec, spec_data: Mapping[str, Any], sweep_dir: Path) -> dict[str, Any]:
    """The Ray Tune search space of a spec: ``seed`` (a grid over the seeds, or the one seed of
    ``optuna``), ``params`` (one sampler per space key), the spec and the sweep directory."""
    from ray import tune

    samplers = {
        "grid": tune.grid_search,
        "choice": tune.choice if spec.searcher != "grid" else tune.grid_search,
        "uniform": lambda v: tune.uniform(*v),
        "loguniform": lambda v: tune.loguniform(*v),
        "randint": lambda v: tune.randint(*v),
    }
    params = {
        key: samplers[kind](values) for key, sampler in spec.space.items() for kind, values in sampler.items()
    }
    return {
        "seed": spec.seeds[0] if spec.searcher == "optuna" else tune.grid_search(list(spec.seeds)),
        "params": params,
        "spec": dict(spec_data),
        "sweep_dir": str(sweep_dir),
    }


def run_sweep(
    spec_path: str | Path, out: str | Path = "runs/sweeps", address: str | None = None, resume: bool = False
) -> Path:
    """Run (or resume) a sweep and write its results table.

    :param spec_path: the spec file.
    :param out: the sweeps' directory; the sweep's is ``<out>/<name>``.
    :param address: a Ray cluster (``auto``, ``ray://host:10001``); ``None`` starts a new local Ray
        (even when a cluster runs on this machine).
    :param resume: restore the sweep's experiment state instead of starting it anew.
    :return: the ``results.csv`` path.
    :raises ValueError: for a bad spec, or ``resume`` without a sweep to resume.
    """
    import ray
    from ray import tune

    spec_data = yaml.safe_load(Path(spec_path).read_text())
    spec = load_spec(spec_path)
    sweep_dir = (Path(out) / spec.name).resolve()
    storage = sweep_dir / "tune"
    experiment = storage / spec.name
    if resume and not tune.Tuner.can_restore(str(experiment)):
        raise ValueError(f"--resume: no sweep to resume in {experiment}")
    if not resume and experiment.exists():
        raise ValueError(
            f"sweep {spec.name!r} already exists in {sweep_dir}: --resume it, or remove the directory"
        )
    runtime_env = {
        "env_vars": {
            "PYTHONPATH": os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p),
            "OMP_NUM_THREADS": "1",
        }
    }
    # Ray starts its workers at nice 15: next to other work on the machine they starve (a trial
    # measured 20 times slower than the same run outside Ray); trials are the work here.
    os.environ.setdefault("RAY_worker_niceness", "0")
    if not ray.is_initialized():
        # No address: a new local Ray ("local"); ray.init(None) would attach to any cluster already
        # running on this machine (its `ray start` address file), which is not what was asked for.
        ray.init(
            address=address or "local",
            runtime_env=runtime_env,
            include_dashboard=False,
            log_to_driver=False,
        )
    trainable = tune.with_resources(_trainable, {"cpu": spec.cpus_per_trial})
    if resume:
        tuner = tune.Tuner.restore(str(experiment), trainable, resume_unfinished=True, resume_errored=True)
    else:
        search_alg = None
        if spec.searcher == "optuna":
            from ray.tune.search.optuna import OptunaSearch

            search_alg = OptunaSearch(metric=spec.metric, mode=spec.mode, seed=spec.seeds[0])
        scheduler = None
        if spec.scheduler is not None:
            from ray.tune.schedulers import ASHAScheduler

            options = {k: v for k, v in spec.scheduler.items() if k != "type"}
            scheduler = ASHAScheduler(time_attr="training_iteration", **options)
        tuner = tune.Tuner(
            trainable,
            param_space=param_space(spec, spec_data, sweep_dir),
            tune_config=tune.TuneConfig(
                metric=spec.metric,
                mode=spec.mode,
                search_alg=search_alg,
                scheduler=scheduler,
                num_samples=spec.num_samples,
                max_concurrent_trials=spec.max_concurrent_trials,
            ),
            run_config=tune.RunConfig(name=spec.name, storage_path=str(storage), verbose=1),
        )
    start = time.perf_counter()
    results = tuner.fit()
    wall = time.perf_counter() - start
    rows = []
    for result in results:
        metrics = dict(result.metrics or {})
        config = dict(result.config or {})
        rows.append(
            {
                "trial_id": metrics.get("trial_id", ""),
                "seed": config.get("seed"),
                **{f"param:{k}": v for k, v in (config.get("params") or {}).items()},
                "status": "error" if result.error else ("final" if metrics.get("final") else "stopped"),
                **{m: metrics.get(m) for m in METRICS},
                "episodes": metrics.get("episodes"),
                "seconds": metrics.get("seconds"),
                "model": metrics.get("model", ""),
            }
        )
    return write_results(sweep_dir, spec, rows, wall_seconds=wall, resumed=resume)


def write_results(
    sweep_dir: Path,
    spec: SweepSpec,
    rows: list[dict[str, Any]],
    wall_seconds: float | None = None,
    resumed: bool = False,
) -> Path:
    """``results.csv`` (one row per trial, sorted by configuration then seed) and ``results.md``
    (the trials, then mean, std, min and max over seeds per configuration of the final trials, then
    the wall time against the trials' summed times).

    :param sweep_dir: the sweep's directory.
    :param spec: the spec.
    :param rows: one dict per trial (the ``results.csv`` columns).
    :param wall_seconds: the wall time [s] of the run that produced the rows (``Tuner.fit``), or
        ``None`` (no wall-time section).
    :param resumed: whether that run resumed an interrupted sweep (its wall time then covers only
        the resumed run, while trials finished before the interruption keep the times they reported).
    """
    sweep_dir.mkdir(parents=True, exist_ok=True)
    params = sorted({k for row in rows for k in row if k.startswith("param:")})
    columns = ["trial_id", "seed", *params, "status", *METRICS, "episodes", "seconds", "model"]
    rows = sorted(
        rows, key=lambda r: (json.dumps([r.get(p) for p in params], default=str), r.get("seed") or 0)
    )
    path = sweep_dir / "results.csv"
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)

    def fmt(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else ("" if v is None else str(v))

    lines = [
        f"# Sweep `{spec.name}`",
        "",
        f"Target `{spec.target}`, preset `{spec.preset}`, searcher `{spec.searcher}`, "
        f"seeds {list(spec.seeds)}; "
        f"final metrics: {spec.eval_episodes} greedy episodes seeded {SWEEP_EVAL_SEED} + i "
        "(rates as fractions; a stopped trial shows its last training report).",
        "",
        "## Trials",
        "",
        "| " + " | ".join(c.removeprefix("param:") for c in columns) + " |",
        "|" + "---|" * len(columns),
    ]
    lines += ["| " + " | ".join(fmt(row.get(c)) for c in columns) + " |" for row in rows]
    lines += ["", "## Over seeds (final trials)", ""]
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        if row["status"] == "final":
            groups.setdefault(
                json.dumps({p.removeprefix("param:"): row.get(p) for p in params}, default=str), []
            ).append(row)
    header = ["configuration", "seeds"] + [f"{m} {s}" for m in METRICS for s in ("mean", "std", "min", "max")]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for key, group in groups.items():
        cells = [f"`{key}`", str(len(group))]
        for m in METRICS:
            values = [float(r[m]) for r in group if r.get(m) is not None]
            if not values:
                cells += [""] * 4
                continue
            std = statistics.stdev(values) if len(values) > 1 else 0.0
            cells += [fmt(statistics.fmean(values)), fmt(std), fmt(min(values)), fmt(max(values))]
        lines.append("| " + " | ".join(cells) + " |")
    if wall_seconds is not None:
        trial_seconds = sum(float(r["seconds"]) for r in rows if r.get("seconds") is not None)
        ratio = f"{wall_seconds / trial_seconds:.2f}" if trial_seconds > 0 else "n/a"
        lines += [
            "",
            "## Wall time",
            "",
            f"Wall time {wall_seconds:.0f} s{' (this resumed run only)' if resumed else ''}; the "
            f"trials' times sum to {trial_seconds:.0f} s; wall / sum = {ratio} "
            f"({spec.cpus_per_trial} CPU per trial).",
        ]
    (sweep_dir / "results.md").write_text("\n".join(lines) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("spec", help="the sweep spec (YAML)")
    parser.add_argument("--out", default="runs/sweeps", help="the sweeps' directory (default runs/sweeps)")
    parser.add_argument("--address", default=None, help="a Ray cluster: auto, or ray://host:10001")
    parser.add_argument("--resume", action="store_true", help="resume an interrupted sweep")
    ns = parser.parse_args(argv)
    try:
        load_spec(ns.spec)
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    path = run_sweep(ns.spec, ns.out, ns.address, ns.resume)
    print(f"results: {path} and {path.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
