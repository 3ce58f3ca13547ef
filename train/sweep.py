"""Sweeps on Ray Tune: seeds x presets x hyperparameters, resumable, one results table.

    python -m train.sweep train/sweeps/seeds.yml                 # a local Ray on this machine
    python -m train.sweep train/sweeps/seeds.yml --resume        # continue an interrupted sweep
    python -m train.sweep train/sweeps/seeds.yml --address auto  # an existing cluster

A spec (YAML, :data:`SPEC_KEYS`) names what one trial trains (``target``: a module stage, the
decision layer over an existing bundle's modules, or the whole ``pipeline``), the ``preset``, the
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
pipeline's ``--resume`` rule, :func:`train.pipeline.finished_stage`): an interruption loses the
progress of the stage that was running, not of the finished ones.

Results: ``<out>/<name>/results.csv`` (one row per trial) and ``results.md`` (the trials, then per
configuration the mean, standard deviation, min and max over seeds).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import statistics
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.callbacks import BaseCallback

from train.presets import PRESETS, STAGES, apply_overrides, load_preset

REPO = Path(__file__).resolve().parents[1]
#: Targets of a trial.
TARGETS = ("car_following", "gap_adjustment", "decision", "pipeline")
SEARCHERS = ("grid", "random", "optuna")
SAMPLERS = ("grid", "choice", "uniform", "loguniform", "randint")
METRICS = ("success_rate", "collision_rate", "episode_return")
#: The keys a spec may hold (``name``, ``target``, ``seeds`` are required).
SPEC_KEYS = (
    "name",
    "target",
    "preset",
    "seeds",
    "space",
    "searcher",
    "num_samples",
    "metric",
    "mode",
    "scheduler",
    "total_timesteps",
    "report_every",
    "eval_episodes",
    "cpus_per_trial",
    "max_concurrent_trials",
    "module_algorithm",
    "modules_from",
    "env_config",
)
SCHEDULER_KEYS = ("type", "grace_period", "reduction_factor", "max_t")
#: Evaluation seeds of the trials' final evaluation: episode i is reset with this + i.
SWEEP_EVAL_SEED = 4_000_000


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec (see the module docstring; :func:`load_spec` builds it).

    :param name: the sweep's name, its directory under ``--out``.
    :param target: what a trial trains, one of :data:`TARGETS`.
    :param preset: the hyperparameter preset.
    :param seeds: training seeds; every configuration runs each (one for ``optuna``).
    :param space: dotted preset key -> ``{sampler: values}``.
    :param searcher: one of :data:`SEARCHERS`.
    :param num_samples: configurations drawn (``random``, ``optuna``); ``grid`` repeats the grid.
    :param metric: the metric ASHA and Optuna rank on, one of :data:`METRICS`.
    :param mode: ``max`` or ``min``.
    :param scheduler: ``None`` or ``{"type": "asha", ...}`` (:data:`SCHEDULER_KEYS`).
    :param total_timesteps: learner steps of every stage (``None``: the preset's).
    :param report_every: learner steps between two intermediate reports.
    :param eval_episodes: episodes of the final evaluation.
    :param cpus_per_trial: CPUs Ray reserves per trial (1: a 2-core machine runs 2 at once).
    :param max_concurrent_trials: at most this many trials at once (``None``: as the CPUs allow).
    :param module_algorithm: the modules' learner, ``QuadraticQ`` or ``TD3``.
    :param modules_from: the bundle whose modules a ``decision`` trial trains over.
    :param env_config: env config keys over the preset's (``--env-config``).
    """

    name: str
    target: str
    seeds: tuple[int, ...]
    preset: str = "fast"
    space: dict[str, dict[str, Any]] = field(default_factory=dict)
    searcher: str = "grid"
    num_samples: int = 1
    metric: str = "success_rate"
    mode: str = "max"
    scheduler: dict[str, Any] | None = None
    total_timesteps: int | None = None
    report_every: int = 5000
    eval_episodes: int = 50
    cpus_per_trial: float = 1.0
    max_concurrent_trials: int | None = None
    module_algorithm: str = "QuadraticQ"
    modules_from: str | None = None
    env_config: dict[str, Any] = field(default_factory=dict)


def _int(where: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{where} must be an int >= {low}, got {value!r}")
    return value


def load_spec(source: str | Path | Mapping[str, Any]) -> SweepSpec:
    """Read and check a spec.

    :param source: a YAML file, or its parsed mapping.
    :raises ValueError: for a missing or unknown key, a bad value, or a space key the preset does
        not take, naming it and what is allowed.
    """
    where = f"sweep spec {source}" if isinstance(source, str | Path) else "sweep spec"
    data = yaml.safe_load(Path(source).read_text()) if isinstance(source, str | Path) else dict(source)
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}; allowed: {', '.join(SPEC_KEYS)}")
    for key in ("name", "target", "seeds"):
        if key not in data:
            raise ValueError(f"{where}: {key!r} is required")
    name = data["name"]
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ValueError(f"{where}: 'name' must be a non-empty directory name, got {name!r}")

    def choice(key: str, allowed: tuple[str, ...], default: str) -> str:
        value = data.get(key, default)
        if value not in allowed:
            raise ValueError(f"{where}: {key!r} must be one of {allowed}, got {value!r}")
        return str(value)

    target = choice("target", TARGETS, "pipeline")
    preset = choice("preset", PRESETS, "fast")
    searcher = choice("searcher", SEARCHERS, "grid")
    metric = choice("metric", METRICS, "success_rate")
    mode = choice("mode", ("max", "min"), "max")
    module_algorithm = choice("module_algorithm", ("QuadraticQ", "TD3"), "QuadraticQ")
    seeds = data["seeds"]
    if not isinstance(seeds, list) or not seeds:
        raise ValueError(f"{where}: 'seeds' must be a non-empty list of ints, got {seeds!r}")
    seeds = [_int(f"{where}: each seed", s, 0) for s in seeds]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"{where}: 'seeds' repeats a seed: {seeds}")
    if searcher == "optuna" and len(seeds) != 1:
        raise ValueError(
            f"{where}: the 'optuna' searcher takes one seed (it proposes configurations), got {seeds}"
        )
    space = data.get("space") or {}
    if not isinstance(space, dict):
        raise ValueError(f"{where}: 'space' must be a mapping of preset key -> {{sampler: values}}")
    for key, sampler in space.items():
        if not isinstance(sampler, dict) or len(sampler) != 1 or next(iter(sampler)) not in SAMPLERS:
            raise ValueError(
                f"{where}: space key {key!r} must be one of {{grid: [...]}}, {{choice: [...]}}, "
                f"{{uniform: [lo, hi]}}, {{loguniform: [lo, hi]}}, {{randint: [lo, hi]}}; got {sampler!r}"
            )
        ((kind, values),) = sampler.items()
        if not isinstance(values, list) or not values:
            raise ValueError(f"{where}: space key {key!r}: {kind} needs a non-empty list, got {values!r}")
        if kind in ("uniform", "loguniform", "randint"):
            if len(values) != 2 or not all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in values
            ):
                raise ValueError(f"{where}: space key {key!r}: {kind} needs [lo, hi] numbers, got {values}")
            if not values[0] < values[1] or (kind == "loguniform" and values[0] <= 0):
                raise ValueError(
                    f"{where}: space key {key!r}: {kind} needs 0 < lo < hi (lo < hi), got {values}"
                )
        if searcher == "grid" and kind not in ("grid", "choice"):
            raise ValueError(
                f"{where}: space key {key!r}: the grid searcher takes grid or choice, not {kind}"
            )
        if searcher == "optuna" and kind == "grid":
            raise ValueError(
                f"{where}: space key {key!r}: the optuna searcher takes choice or ranges, not grid"
            )
        # the key must be one the preset takes: set it to its first value and check the preset
        apply_overrides(load_preset(preset), {key: values[0]})
        if str(key).split(".")[0] not in ("env", *_stages(target)):
            raise ValueError(f"{where}: space key {key!r} is not in a stage the target {target!r} trains")
    scheduler = data.get("scheduler")
    if scheduler is not None:
        if not isinstance(scheduler, dict) or scheduler.get("type") != "asha":
            raise ValueError(f"{where}: 'scheduler' must be null or {{type: asha, ...}}, got {scheduler!r}")
        bad = sorted(set(scheduler) - set(SCHEDULER_KEYS))
        if bad:
            raise ValueError(f"{where}: scheduler keys {bad} unknown; allowed: {', '.join(SCHEDULER_KEYS)}")
        for key in ("grace_period", "reduction_factor", "max_t"):
            if key in scheduler:
                _int(f"{where}: scheduler {key!r}", scheduler[key], 1 if key != "reduction_factor" else 2)
    total = data.get("total_timesteps")
    if total is not None:
        _int(f"{where}: 'total_timesteps'", total, 1)
    modules_from = data.get("modules_from")
    if target == "decision" and not modules_from:
        raise ValueError(
            f"{where}: a 'decision' target needs 'modules_from' (a bundle whose modules it uses)"
        )
    env_config = data.get("env_config") or {}
    if not isinstance(env_config, dict):
        raise ValueError(f"{where}: 'env_config' must be a mapping of env config keys")
    cpus = data.get("cpus_per_trial", 1.0)
    if isinstance(cpus, bool) or not isinstance(cpus, int | float) or not (math.isfinite(cpus) and cpus > 0):
        raise ValueError(f"{where}: 'cpus_per_trial' must be a number > 0, got {cpus!r}")
    concurrent = data.get("max_concurrent_trials")
    return SweepSpec(
        name=name,
        target=target,
        seeds=tuple(seeds),
        preset=preset,
        space=space,
        searcher=searcher,
        num_samples=_int(f"{where}: 'num_samples'", data.get("num_samples", 1), 1),
        metric=metric,
        mode=mode,
        scheduler=scheduler,
        total_timesteps=total,
        report_every=_int(f"{where}: 'report_every'", data.get("report_every", 5000), 1),
        eval_episodes=_int(f"{where}: 'eval_episodes'", data.get("eval_episodes", 50), 1),
        cpus_per_trial=float(cpus),
        max_concurrent_trials=None
        if concurrent is None
        else _int(f"{where}: 'max_concurrent_trials'", concurrent, 1),
        module_algorithm=module_algorithm,
        modules_from=None if modules_from is None else str(modules_from),
        env_config=env_config,
    )


def _stages(target: str) -> tuple[str, ...]:
    return ("car_following", "gap_adjustment", "decision") if target == "pipeline" else (target,)


# ---------------------------------------------------------------------------------------- a trial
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
    from train.decision import train_decision
    from train.longitudinal import train_module
    from train.pipeline import bundle_modules, finished_stage, run_pipeline

    spec = load_spec(config["spec"])
    args = TrainArgs(
        seed=int(config["seed"]),
        preset=spec.preset,
        total_timesteps=spec.total_timesteps,
        out=str(trial_dir / "run"),
        verbose=0,
        env_config=dict(spec.env_config),
        overrides=dict(config.get("params") or {}),
    )
    setup_torch(args.seed)
    reporter = TuneReporter(spec.report_every, report, spec.target)
    start = time.perf_counter()
    if spec.target == "pipeline":
        model = run_pipeline(args, module_algorithm=spec.module_algorithm, resume=True, callback=reporter)
        metrics = evaluate_bundle(model, spec.eval_episodes)
    elif spec.target == "decision":
        from highway_lc_hrl.hierarchy import HierarchicalAgent
        from highway_lc_hrl.hierarchy.bundle import ALGORITHMS

        assert spec.modules_from is not None
        paths, _ = bundle_modules(Path(spec.modules_from), args, spec.module_algorithm)
        files = {stage: str(path) for stage, path in paths.items()}
        done = finished_stage(Path(args.out), "decision", args, "DQN", files)
        path = (
            done[0]
            if done
            else train_decision(
                args,
                files["car_following"],
                files["gap_adjustment"],
                spec.module_algorithm,
                callback=reporter,
            )
        )
        from stable_baselines3 import DQN

        from train.common import settings_for

        model = trial_dir / "bundle"
        module_class = ALGORITHMS[spec.module_algorithm]
        HierarchicalAgent(
            DQN.load(path, device="cpu"),
            module_class.load(files["car_following"], device="cpu"),
            module_class.load(files["gap_adjustment"], device="cpu"),
            env_config=settings_for(args, "decision").env_config,
            metadata={"seed": args.seed, "preset": args.preset, "sweep": spec.name},
        ).save(model)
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
    :param address: a Ray cluster (``auto``, ``ray://host:10001``); ``None`` starts a local Ray.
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
        ray.init(address=address, runtime_env=runtime_env, include_dashboard=False, log_to_driver=False)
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
    results = tuner.fit()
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
    return write_results(sweep_dir, spec, rows)


def write_results(sweep_dir: Path, spec: SweepSpec, rows: list[dict[str, Any]]) -> Path:
    """``results.csv`` (one row per trial, sorted by configuration then seed) and ``results.md``
    (the trials, then mean, std, min and max over seeds per configuration of the final trials)."""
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
