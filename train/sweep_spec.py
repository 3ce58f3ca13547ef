"""The sweep spec of ``python -m train.sweep``: its keys, their checks, and :class:`SweepSpec`.

See :mod:`train.sweep` for what a spec means; :func:`load_spec` reads and checks one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from train.presets import PRESETS, apply_overrides, load_preset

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
    :param modules_from: the bundle whose modules a ``decision`` trial trains over; ``{seed}`` in it
        stands for the trial's seed (``models/seeds/hrl/seed-{seed}``: each seed over its own
        modules, :meth:`modules_for`).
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

    def modules_for(self, seed: int) -> str | None:
        """``modules_from`` for the trial of ``seed`` (its ``{seed}`` replaced), or ``None``."""
        return None if self.modules_from is None else self.modules_from.format(seed=seed)


def _int(where: str, value: Any, low: int) -> int:
    """``value`` checked to be an int >= ``low`` (``where`` names it in the error)."""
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
        if str(key).split(".")[0] not in ("env", *stages_of(target)):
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
    if modules_from is not None:
        if not isinstance(modules_from, str):
            raise ValueError(f"{where}: 'modules_from' must be a bundle directory, got {modules_from!r}")
        try:
            modules_from.format(seed=0)
        except (KeyError, IndexError, ValueError) as exc:
            raise ValueError(
                f"{where}: 'modules_from' {modules_from!r} may hold the placeholder {{seed}} only ({exc!r})"
            ) from exc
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


def stages_of(target: str) -> tuple[str, ...]:
    """The preset stages a trial of ``target`` trains (the three for ``pipeline``)."""
    return ("car_following", "gap_adjustment", "decision") if target == "pipeline" else (target,)


# ---------------------------------------------------------------------------------------- a trial
