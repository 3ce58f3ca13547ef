"""Every agent on every scenario, the paper's figures, and ``docs/results.md``.

    python -m evaluate.report [--episodes 200] [--hrl-nominal-episodes 500] [--workers 2]

Runs each (agent, scenario) cell for ``--episodes`` episodes (``--hrl-nominal-episodes`` for the
paper's agent on ``nominal``) with seeds ``--seed + i`` (default from 1_000_000, disjoint from the
training seeds ``1000 s + i``), the same seeds in every cell; writes each cell's ``metrics.json`` and
``episodes.csv`` under ``--cache`` (default ``runs/report/<agent>/<scenario>/``), makes the figures
(``python -m evaluate.figures``) in ``--figures`` and writes ``--doc`` (default
``docs/results.md``). A cell whose cached ``metrics.json`` has the same episodes, seeds, model
checksum, env config and source checksum (of ``highway_lc_hrl/`` and ``evaluate/{agents,core}.py``)
is reused
(``--force`` recomputes). Models: the shipped ones
(``highway_lc_hrl/pretrained/``) unless ``--hrl-bundle`` / ``--td3-bundle`` / ``--flat-model`` say
otherwise; a missing shipped model stops the report with the command that makes it, or is made by
that command with ``--train-missing``.

If ``README.md`` holds the markers ``<!-- results-headline:start -->`` and
``<!-- results-headline:end -->``, the headline table is written between them.

Training seeds: ``--seed-bundles AGENT=DIR ...`` (default ``hrl=models/seeds/hrl`` and
``td3=models/seeds/td3``, those that exist) names directories holding one bundle per training seed,
``DIR/seed-<N>/``. Every seed bundle is evaluated on every scenario for ``--seed-episodes`` episodes
(default 200, the same evaluation seeds), cached like the other cells under
``<cache>/seeds/<agent>/seed-<N>/<scenario>/``, and the document gets a section "Spread over training
seeds": success and collision rates, mean and [min, max] over the seeds and one row per seed, which
seed the shipped bundle is, and whether it is the median seed by nominal success (the rule).
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import multiprocessing
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

from evaluate.agents import (
    AGENTS,
    DESCRIPTIONS,
    MAKE_COMMANDS,
    PRETRAINED_BUNDLES,
    EvalAgent,
    ModelNotFoundError,
    build_agent,
    default_model_path,
)
from evaluate.core import EVAL_SEED, FORMAT_VERSION, evaluate, run_episodes, source_fingerprint
from highway_lc_hrl.envs.config import default_config
from highway_lc_hrl.envs.scenarios import SCENARIOS
from highway_lc_hrl.metrics import json_safe

SCENARIO_ORDER = (
    "nominal",
    "dense",
    "leader-hard-brake",
    "gap-closing",
    "cut-in",
    "cut-in-front",
    "aggressive-follower",
    "leader-brake-during-lane-change",
    "stalled-vehicle",
    "mixed",
    "sensor-noise",
)
SCENARIO_NOTES = {
    "nominal": "the paper's scenario (section IV.A)",
    "dense": "more traffic, shorter headways, smaller gaps",
    "leader-hard-brake": "the leader brakes hard once, at a random time",
    "gap-closing": "the target follower accelerates while the ego executes its lane change",
    "cut-in": "three lanes, the ego on either side of the target lane; a vehicle from the far lane cuts "
    "into the target gap at a random time",
    "cut-in-front": "a target-lane vehicle cuts into the ego's lane 10-30 m ahead of it",
    "aggressive-follower": "the target follower accelerates to deny the gap once the ego adjusts",
    "leader-brake-during-lane-change": "the leader brakes at 6 m/s^2 0-2 s after the ego starts executing",
    "stalled-vehicle": "the leader is a stopped car 150-400 m ahead",
    "mixed": "the layout of cut-in; each episode draws one or two of the five events above",
    "sensor-noise": "Gaussian noise on every observed feature (the env's rules see the true state)",
}
README_START = "<!-- results-headline:start -->"
README_END = "<!-- results-headline:end -->"
MODEL_AGENTS = ("hrl", "hrl-now", "td3", "flat-dqn")
#: Falsification runs of the report: the same budget for each (agent, scenario).
FALSIFY_AGENTS = ("hrl", "gap-acceptance", "idm-mobil")
FALSIFY_SCENARIOS = ("cut-in", "mixed")
#: Stress scenarios of the safety targets (every scenario but nominal and sensor-noise).
STRESS_SCENARIOS = tuple(s for s in SCENARIO_ORDER if s not in ("nominal", "sensor-noise"))
#: Directories of training-seed bundles (``seed-<N>/`` inside) used when they exist.
DEFAULT_SEED_BUNDLES: dict[str, str] = {"hrl": "models/seeds/hrl", "td3": "models/seeds/td3"}
#: Agents that load a bundle, hence can be given training-seed bundles.
SEED_BUNDLE_AGENTS: tuple[str, ...] = tuple(a for a in AGENTS if a in PRETRAINED_BUNDLES)
SEED_PREFIX = "seed-"
#: How the shipped bundle is chosen among the training seeds (stated and checked in the document).
MEDIAN_SEED_RULE = "the shipped bundle is the median seed by nominal success"


# ============================================================================ running the cells


def _cell_dir(cache: Path, agent: str, scenario: str) -> Path:
    return cache / agent / scenario


def _cached(path: Path, expected: Mapping[str, Any]) -> dict[str, Any] | None:
    """The cached metrics.json if it matches ``expected`` (episodes, seeds, model, env config)."""
    file = path / "metrics.json"
    if not file.is_file() or not (path / "episodes.csv").is_file():
        return None
    try:
        data: dict[str, Any] = json.loads(file.read_text())
    except json.JSONDecodeError:
        return None
    for key, value in expected.items():
        if data.get(key) != value:
            return None
    return data


def _run_cell(
    agent_name: str, model: str | None, scenario: str, episodes: int, seed: int, out: str, command: str
) -> dict[str, Any]:
    """One cell (in a worker process)."""
    import torch

    torch.set_num_threads(1)
    agent = build_agent(agent_name, model)
    return evaluate(agent, scenario, episodes, out=Path(out), seed=seed, command=command)


def _run_falsification(
    agent_name: str, model: str | None, scenario: str, budget: int, out: str
) -> dict[str, Any]:
    """One falsification run in a worker process (``python -m evaluate.falsify`` with its defaults)."""
    from evaluate.falsify import FALSIFY_SEED, falsify

    agent = build_agent(agent_name, model)
    return falsify(agent, scenario, budget, FALSIFY_SEED, Path(out), progress=False)


def falsification_results(
    runs: Sequence[tuple[str, str]],
    models: Mapping[str, str | None],
    budget: int,
    cache: Path,
    workers: int,
    force: bool,
) -> dict[tuple[str, str], dict[str, Any]]:
    """The falsification summary of every (agent, scenario), from the cache when it was made by the
    same code with the same budget, else computed (over ``workers`` processes)."""
    from evaluate.falsify import FALSIFY_SEED

    fingerprint = source_fingerprint()
    results: dict[tuple[str, str], dict[str, Any]] = {}
    todo = []
    for agent, scenario in runs:
        path = cache / f"{agent}-{scenario}" / "falsification.json"
        if not force and path.exists():
            data = json.loads(path.read_text())
            if (data.get("budget"), data.get("seed"), data.get("source")) == (
                budget,
                FALSIFY_SEED,
                fingerprint,
            ):
                results[(agent, scenario)] = data
                continue
        todo.append((agent, models.get(agent), scenario, budget, str(cache / f"{agent}-{scenario}")))
    if todo:
        print(f"falsification: {len(todo)} run(s) of {budget} evaluations", file=sys.stderr)
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=context) as pool:
            futures = {pool.submit(_run_falsification, *job): job for job in todo}
            for future in as_completed(futures):
                job = futures[future]
                results[(job[0], job[2])] = future.result()
                print(f"falsified {job[0]}/{job[2]}", file=sys.stderr)
    return results


def falsification_table(falsified: Mapping[tuple[str, str], Mapping[str, Any]]) -> str:
    """Markdown table of the falsification runs."""
    lines = [
        "| agent | scenario | evaluations | collisions found | at-fault collisions found | cases replayed |",
        "|---|---|---|---|---|---|",
    ]
    for (agent, scenario), d in falsified.items():
        n = int(d["evaluations"])
        lines.append(
            f"| `{agent}` | `{scenario}` | {n} | {d['collisions']} ({100 * d['collisions'] / n:.1f} %) | "
            f"{d['at_fault_collisions']} ({100 * d['at_fault_collisions'] / n:.1f} %) | "
            f"{d['cases_reproduced']} of {len(d['cases'])} |"
        )
    return "\n".join(lines)


def decision_targets(
    results: Mapping[tuple[str, str], Mapping[str, Any]],
    seed_cells: Mapping[int, Mapping[str, Any]] | None = None,
) -> list[str]:
    """The targets of the decision-layer issue (target gaps, comfort, seeds), each checked against
    the results (markdown lines).

    :param results: the report's cells, by (agent, scenario).
    :param seed_cells: ``hrl``'s nominal cell of each training seed, by seed number (if evaluated).
    """

    def metric(agent: str, scenario: str, name: str) -> Mapping[str, Any] | None:
        data = results.get((agent, scenario))
        if data is None:
            return None
        value = data["summary"]["metrics"].get(name)
        return None if value is None or value.get("estimate") is None else value

    lines: list[str] = []

    def check(ok: bool, text: str) -> None:
        lines.append(f"- {'met' if ok else '**not met**'}: {text}")

    success = metric("hrl", "nominal", "lane_change_success_rate")
    if success is not None:
        check(
            success["estimate"] >= 0.99, f"`hrl` nominal success >= 99 %: {100 * success['estimate']:.1f} %"
        )
    collision = metric("hrl", "nominal", "collision_rate")
    if collision is not None:
        check(
            collision["estimate"] == 0.0, f"`hrl` nominal collisions 0: {100 * collision['estimate']:.1f} %"
        )
    if seed_cells:
        rates = {
            n: float(d["summary"]["metrics"]["lane_change_success_rate"]["estimate"])
            for n, d in seed_cells.items()
        }
        worst = min(rates, key=lambda n: rates[n])
        check(
            rates[worst] >= 0.97,
            f"every training seed of `hrl` >= 97 % nominal success: lowest `seed-{worst}` "
            f"{100 * rates[worst]:.1f} %",
        )
    dense = metric("hrl", "dense", "lane_change_success_rate")
    if dense is not None:
        check(dense["estimate"] >= 0.95, f"`hrl` dense success >= 95 %: {100 * dense['estimate']:.1f} %")
        for other in ("hrl-now", "gap-acceptance"):
            theirs = metric(other, "dense", "lane_change_success_rate")
            if theirs is None:
                continue
            check(
                dense["ci_low"] > theirs["ci_high"],
                f"`hrl` beats `{other}` on `dense` with 95 % intervals apart: "
                f"[{100 * dense['ci_low']:.1f}, {100 * dense['ci_high']:.1f}] % vs "
                f"[{100 * theirs['ci_low']:.1f}, {100 * theirs['ci_high']:.1f}] %",
            )
    comfort = (
        (
            "lateral_acceleration_above_iso_rate",
            0.005,
            "episodes with a peak lateral acceleration above 3 m/s^2",
            "%",
        ),
        ("peak_longitudinal_deceleration", 3.0, "mean per-episode peak deceleration", "m/s^2"),
        ("peak_longitudinal_jerk", 2.5, "mean per-episode peak longitudinal jerk (0.5 s)", "m/s^3"),
        (
            "hard_braking_undemanded_rate",
            0.0,
            "episodes with a 2 s deceleration above 3.5 m/s^2 the safety layer did not demand",
            "%",
        ),
    )
    for name, bound, text, unit in comfort:
        value = metric("hrl", "nominal", name)
        if value is None:
            continue
        shown = 100 * value["estimate"] if unit == "%" else value["estimate"]
        limit = 100 * bound if unit == "%" else bound
        check(value["estimate"] <= bound, f"`hrl` nominal {text} <= {limit:g} {unit}: {shown:.2f} {unit}")
    demanded = metric("hrl", "nominal", "hard_braking_demanded_rate")
    if demanded is not None:
        lines.append(
            f"- (counted separately) `hrl` nominal episodes with such braking demanded by the safety layer: "
            f"{demanded.get('successes', 0)} of {demanded.get('n', 0)}"
        )
    return lines


def safety_targets(
    results: Mapping[tuple[str, str], Mapping[str, Any]],
    falsified: Mapping[tuple[str, str], Mapping[str, Any]],
) -> list[str]:
    """The safety targets of the safety-layer issue, each checked against the results (markdown lines)."""

    def est(agent: str, scenario: str, metric: str) -> float | None:
        data = results.get((agent, scenario))
        if data is None or metric not in data["summary"]["metrics"]:
            return None
        value = data["summary"]["metrics"][metric]["estimate"]
        return None if value is None else float(value)

    lines = []

    def check(ok: bool | None, text: str) -> None:
        mark = "n/a" if ok is None else ("met" if ok else "**not met**")
        lines.append(f"- {mark}: {text}")

    for scenario in STRESS_SCENARIOS:
        hrl = est("hrl", scenario, "collision_rate")
        mobil = est("idm-mobil", scenario, "collision_rate")
        if hrl is None:
            continue
        check(hrl <= 0.01, f"`hrl` collisions <= 1 % on `{scenario}`: {100 * hrl:.1f} %")
        if mobil is not None:
            check(
                hrl <= mobil,
                f"`hrl` collisions <= `idm-mobil`'s on `{scenario}`: {100 * hrl:.1f} % vs "
                f"{100 * mobil:.1f} %",
            )
    at_fault = []
    for s in SCENARIO_ORDER:
        rate = est("hrl", s, "at_fault_collision_rate")
        if rate is not None:
            at_fault.append(
                (
                    s,
                    round(
                        rate * int(results[("hrl", s)]["summary"]["metrics"]["at_fault_collision_rate"]["n"])
                    ),
                )
            )
    if at_fault:
        total = sum(n for _, n in at_fault)
        where = ", ".join(f"{n} on `{s}`" for s, n in at_fault if n) or "none"
        check(total == 0, f"0 at-fault collisions of `hrl` over all scenarios together: {total} ({where})")
    success = est("hrl", "nominal", "lane_change_success_rate")
    if success is not None:
        check(success >= 0.97, f"`hrl` nominal success >= 97 %: {100 * success:.1f} %")
        coll = est("hrl", "nominal", "collision_rate") or 0.0
        check(coll == 0.0, f"`hrl` nominal collisions 0: {100 * coll:.1f} %")
        lat = est("hrl", "nominal", "peak_lateral_acceleration")
        if lat is not None:
            check(lat <= 1.2, f"`hrl` nominal peak lateral acceleration mean <= 1.2 m/s^2: {lat:.2f} m/s^2")
    for (agent, scenario), d in falsified.items():
        if agent != "hrl":
            continue
        rate = d["at_fault_collisions"] / d["evaluations"]
        check(
            rate <= 0.01,
            f"falsification of `hrl` on `{scenario}`: at-fault collisions found <= 1 %: {100 * rate:.1f} %",
        )
        check(
            d["cases_reproduced"] == len(d["cases"]),
            f"every written case of `hrl` on `{scenario}` reproduces: {d['cases_reproduced']} of "
            f"{len(d['cases'])}",
        )
    return lines


def _expected(agent: EvalAgent, scenario: str, episodes: int, seed: int) -> dict[str, Any]:
    """What a reusable cached cell must have."""
    return {
        "format_version": FORMAT_VERSION,
        "agent": agent.name,
        "scenario": scenario,
        "episodes": episodes,
        "seeds": {"first": seed, "last": seed + episodes - 1, "rule": "episode i is reset with seed + i"},
        "env_config": json_safe(agent.env_config(scenario)),
        "agent_info": json_safe(agent.info),
        "source_sha256": source_fingerprint(),
    }


def calibrate(agents: Mapping[str, EvalAgent], episodes: int = 2) -> dict[str, float]:
    """Seconds per episode of each agent on ``nominal`` (a short run in this process, after a warm-up)."""
    timing = {}
    for name, agent in agents.items():
        run_episodes(agent, "nominal", 1, seed=EVAL_SEED + episodes)
        start = time.perf_counter()
        run_episodes(agent, "nominal", episodes, seed=EVAL_SEED)
        timing[name] = (time.perf_counter() - start) / episodes
    return timing


# ============================================================================ training seeds

_Key = TypeVar("_Key")


def seed_number(seed: int | str | Path) -> int | None:
    """The N of a training seed given as N, ``seed-<N>`` or a path ending in ``seed-<N>``
    (``None`` for another name)."""
    if isinstance(seed, int):
        return seed
    name = Path(seed).name
    digits = name[len(SEED_PREFIX) :]
    if name.startswith(SEED_PREFIX) and digits.isdigit():
        return int(digits)
    return None


def seed_bundles(directory: Path) -> dict[int, Path]:
    """The training-seed bundles of a directory: ``seed-<N>/`` subdirectories with a
    ``manifest.json``, by N (ascending)."""
    found = {}
    for child in directory.iterdir() if directory.is_dir() else ():
        n = seed_number(child)
        if n is not None and child.is_dir() and (child / "manifest.json").is_file():
            found[n] = child
    return dict(sorted(found.items()))


def median_seed(success: Mapping[_Key, float]) -> _Key:
    """The median training seed by nominal success (the rule of :data:`MEDIAN_SEED_RULE`).

    The seeds sorted by (success, seed number); the middle one, the lower of the two middle ones for
    an even count (of two equally central seeds, the worse is the honest one to ship).

    :param success: nominal lane-change success rate of each seed, keyed by seed number, ``seed-<N>``
        name or seed directory.
    :return: the key of the median seed.
    :raises ValueError: for no seeds or a success rate that is not a finite number.
    """
    if not success:
        raise ValueError("median_seed needs at least one seed")
    for key, value in success.items():
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"success rate of seed {key!r} must be a finite number, got {value!r}")

    def order(key: _Key) -> tuple[float, int, str]:
        n = seed_number(key) if isinstance(key, int | str | Path) else None
        return (float(success[key]), -1 if n is None else n, str(key))

    ranked = sorted(success, key=order)
    return ranked[(len(ranked) - 1) // 2]


def _part_checksums(manifest: Mapping[str, Any]) -> dict[str, str]:
    return {part: str(entry.get("sha256")) for part, entry in manifest.get("parts", {}).items()}


def shipped_seed(shipped: Path, seeds: Mapping[int, Path]) -> tuple[int | None, str]:
    """Which training seed the shipped bundle is: the seed bundle with the same model files (the
    SHA-256 of every part in the manifests), else the one whose metadata names the same training
    ``seed``.

    :param shipped: the shipped bundle directory.
    :param seeds: the seed bundles, by seed number.
    :return: ``(N, how it was matched)``, or ``(None, why not)``.
    """
    from highway_lc_hrl.hierarchy import HierarchicalAgent

    try:
        reference = HierarchicalAgent.read_manifest(shipped)
    except ValueError as exc:
        return None, f"the shipped bundle cannot be read ({exc})"
    parts = _part_checksums(reference)
    seed = reference.get("metadata", {}).get("seed")
    by_metadata = None
    for n, path in seeds.items():
        try:
            manifest = HierarchicalAgent.read_manifest(path)
        except ValueError:
            continue
        if _part_checksums(manifest) == parts:
            return n, "same model files: SHA-256 of every part"
        if by_metadata is None and seed is not None and manifest.get("metadata", {}).get("seed") == seed:
            by_metadata = n
    if by_metadata is not None:
        return by_metadata, f"same training seed in the metadata ({seed}), other model files"
    return None, f"none of the seed bundles (model files and metadata seed {json.dumps(seed)} differ)"


def parse_seed_bundles(values: Sequence[str] | None) -> tuple[dict[str, Path], bool]:
    """The ``--seed-bundles`` option: ``{agent: directory}`` and whether it was given.

    :param values: ``AGENT=DIR`` strings; ``None`` for the defaults (:data:`DEFAULT_SEED_BUNDLES`,
        those whose directory exists).
    :raises ValueError: for a malformed value, an agent that loads no bundle, or an agent twice.
    """
    if values is None:
        return {a: Path(d) for a, d in DEFAULT_SEED_BUNDLES.items() if Path(d).is_dir()}, False
    result: dict[str, Path] = {}
    for value in values:
        agent, sep, directory = value.partition("=")
        if not sep or not agent or not directory:
            raise ValueError(f"--seed-bundles takes AGENT=DIR, got {value!r}")
        if agent not in SEED_BUNDLE_AGENTS:
            raise ValueError(
                f"--seed-bundles: agent {agent!r} loads no bundle; choose from {list(SEED_BUNDLE_AGENTS)}"
            )
        if agent in result:
            raise ValueError(f"--seed-bundles: agent {agent!r} given twice")
        result[agent] = Path(directory)
    return result, True


class SeedSet(NamedTuple):
    """The training-seed bundles of one agent and their evaluations.

    :param directory: the directory of the ``seed-<N>/`` bundles.
    :param bundles: the bundle of each seed number.
    :param shipped: the shipped bundle's path.
    :param shipped_seed: the seed number of the shipped bundle (``None``: none of them).
    :param shipped_how: how it was matched, or why none was.
    :param cells: ``(seed number, scenario) -> metrics.json`` content.
    """

    directory: str
    bundles: Mapping[int, Path]
    shipped: str
    shipped_seed: int | None
    shipped_how: str
    cells: Mapping[tuple[int, str], Mapping[str, Any]]


def _spread(values: Sequence[float]) -> str:
    """``mean [min, max]`` of rates, in percent."""
    if not values:
        return "n/a"
    mean = sum(values) / len(values)
    return f"{100 * mean:.1f} [{100 * min(values):.1f}, {100 * max(values):.1f}]"


def seed_spread_lines(
    seed_sets: Mapping[str, SeedSet], scenarios: Sequence[str], episodes: int, first_seed: int, cache: str
) -> list[str]:
    """The document's section "Spread over training seeds" (markdown lines; empty without seeds)."""
    if not seed_sets:
        return []
    out = [
        "## Spread over training seeds",
        "",
        "One bundle per training seed (`DIR/seed-<N>/`, each trained like the shipped one, with "
        f"`--seed N`), each evaluated for {episodes} episodes per scenario with the same evaluation seeds "
        f"as the cells above ({first_seed} + i); cells under `{cache}/seeds/<agent>/seed-<N>/<scenario>/`. "
        "Rates in percent: mean over the seeds [min, max], then each seed with its 95 % Wilson interval. "
        f"Rule: {MEDIAN_SEED_RULE} (the lower of the two middle seeds for an even count; ties by seed "
        "number).",
        "",
    ]
    for agent, seeds in seed_sets.items():
        numbers = list(seeds.bundles)
        out += [
            f"### `{agent}`: {len(numbers)} training seeds (`{seeds.directory}`)",
            "",
        ]
        shipped = (
            f"`{SEED_PREFIX}{seeds.shipped_seed}` ({seeds.shipped_how})"
            if seeds.shipped_seed is not None
            else seeds.shipped_how
        )
        line = f"Shipped bundle `{seeds.shipped}`: {shipped}."
        success = {
            n: seeds.cells[(n, "nominal")]["summary"]["metrics"]["lane_change_success_rate"]["estimate"]
            for n in numbers
            if (n, "nominal") in seeds.cells
        }
        if success and all(v is not None for v in success.values()):
            median = median_seed(success)
            if seeds.shipped_seed == median:
                verdict = "the rule holds."
            elif seeds.shipped_seed in success and success[seeds.shipped_seed] == success[median]:
                verdict = "the rule holds (the shipped seed ties with it)."
            else:
                verdict = "**the rule does not hold**."
            line += (
                f" Median seed by nominal success: `{SEED_PREFIX}{median}` ({100 * success[median]:.1f} %); "
                + verdict
            )
        else:
            line += " Median seed by nominal success: n/a (`nominal` not evaluated)."
        out += [line, "", "| scenario | seed | success % | collision % |", "|---|---|---|---|"]
        for scenario in scenarios:
            cells = {n: seeds.cells[(n, scenario)] for n in numbers if (n, scenario) in seeds.cells}
            if not cells:
                continue
            rates = {
                metric: [
                    float(d["summary"]["metrics"][metric]["estimate"])
                    for d in cells.values()
                    if d["summary"]["metrics"][metric]["estimate"] is not None
                ]
                for metric in ("lane_change_success_rate", "collision_rate")
            }
            out.append(
                f"| `{scenario}` | mean [min, max] over {len(cells)} | "
                f"{_spread(rates['lane_change_success_rate'])} | {_spread(rates['collision_rate'])} |"
            )
            for n, data in cells.items():
                metrics = data["summary"]["metrics"]
                label = f"`{SEED_PREFIX}{n}`" + (" (shipped)" if n == seeds.shipped_seed else "")
                out.append(
                    f"| | {label} | {_rate(metrics['lane_change_success_rate'])} | "
                    f"{_rate(metrics['collision_rate'])} |"
                )
        out.append("")
    return out


# ============================================================================ formatting


def _num(value: Any, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if value == "inf":
        return "inf"
    return f"{float(value):.{digits}g}"


def _rate(entry: Mapping[str, Any]) -> str:
    if entry["estimate"] is None:
        return "n/a"
    return (
        f"{100 * entry['estimate']:.1f} [{100 * entry['ci_low']:.1f}, {100 * entry['ci_high']:.1f}]"
        if entry["ci_low"] is not None
        else f"{100 * entry['estimate']:.1f}"
    )


def _mean(entry: Mapping[str, Any], with_ci: bool = True) -> str:
    if entry["estimate"] is None:
        return "n/a"
    text = _num(entry["estimate"])
    if with_ci and entry["ci_low"] is not None:
        text += f" [{_num(entry['ci_low'])}, {_num(entry['ci_high'])}]"
    return text


#: Columns of the per-scenario tables: (header, metric, formatter).
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("success %", "lane_change_success_rate", "rate"),
    ("collision %", "collision_rate", "rate"),
    ("at-fault %", "at_fault_collision_rate", "rate_only"),
    ("LC duration [s]", "lane_change_duration", "mean"),
    ("time to LC [s]", "time_to_complete", "mean_only"),
    ("peak a_lat [m/s^2]", "peak_lateral_acceleration", "mean_max"),
    ("peak lat. jerk [m/s^3]", "peak_lateral_jerk", "mean_only"),
    ("a_lat > 3 %", "lateral_acceleration_above_iso_rate", "rate_only"),
    ("peak braking [m/s^2]", "peak_longitudinal_deceleration", "mean_only"),
    ("peak long. jerk [m/s^3]", "peak_longitudinal_jerk", "mean_only"),
    ("braking 2 s [m/s^2]", "peak_deceleration_2s", "mean_max"),
    ("undemanded hard braking %", "hard_braking_undemanded_rate", "rate_only"),
    ("demanded hard braking", "hard_braking_demanded_rate", "count"),
    ("min TTC [s]", "min_ttc", "median"),
    ("TTC < 1.5 s %", "ttc_below_threshold_rate", "rate_only"),
    ("speed [m/s]", "mean_speed", "mean_only"),
    ("abort %", "abort_rate", "rate_only"),
)
#: What each column is (printed under the headline table).
LEGEND = (
    "success %: lane change completed without collision, with its 95 % Wilson interval; "
    "collision %: ego crashed (Wilson interval); at-fault %: collisions the fault rule "
    "(`highway_lc_hrl.safety.fault`) puts on the ego; LC duration: execution start to settle, mean over "
    "completed lane changes [95 % t interval]; time to LC: episode start to completion, mean; "
    "peak a_lat: per-episode peak lateral acceleration (vehicle frame, per frame), mean over episodes "
    "(largest episode in brackets); peak lat. jerk: per-episode peak of the 0.5 s moving-average lateral "
    "jerk (ISO 11270), mean; a_lat > 3 %: episodes whose peak exceeds the ISO 11270 3 m/s^2; peak braking: "
    "per-episode largest deceleration, mean; peak long. jerk: per-episode peak of the 0.5 s moving-average "
    "longitudinal jerk (of the applied acceleration), mean; braking 2 s: per-episode largest deceleration "
    "averaged over 2 s (ISO 15622 limits it to 3.5 m/s^2), mean (largest episode in brackets); "
    "undemanded hard braking %: episodes with a 2 s window above 3.5 m/s^2 in which the safety layer "
    "(guard, RSS proper response, emergency brake) did not act; demanded hard braking: the number of "
    "episodes whose every such window it acted in; min TTC: median over episodes of the per-episode minimum "
    "time to collision (episodes that never close in on anyone left out); TTC < 1.5 s %: episodes whose "
    "minimum TTC falls below 1.5 s; speed: time-averaged ego speed, mean; abort %: episodes with at "
    "least one withdrawn lane change."
)


def _cell_text(entry: Mapping[str, Any], kind: str) -> str:
    if kind == "rate":
        return _rate(entry)
    if kind == "rate_only":
        return "n/a" if entry["estimate"] is None else f"{100 * entry['estimate']:.1f}"
    if kind == "mean":
        return _mean(entry)
    if kind == "mean_only":
        return _mean(entry, with_ci=False)
    if kind == "mean_max":
        return "n/a" if entry["estimate"] is None else f"{_num(entry['estimate'])} ({_num(entry['max'])})"
    if kind == "median":
        return _num(entry["median"])
    if kind == "count":
        return str(entry["successes"])
    raise ValueError(kind)


def scenario_table(cells: Mapping[str, Mapping[str, Any]], agents: Sequence[str]) -> str:
    """Markdown table: one row per agent, the :data:`COLUMNS`."""
    header = "| agent | episodes | " + " | ".join(c[0] for c in COLUMNS) + " |"
    lines = [header, "|" + "---|" * (len(COLUMNS) + 2)]
    for agent in agents:
        data = cells.get(agent)
        if data is None:
            continue
        metrics = data["summary"]["metrics"]
        row = [f"`{agent}`", str(data["episodes"])] + [_cell_text(metrics[m], k) for _, m, k in COLUMNS]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def matrix_table(
    results: Mapping[tuple[str, str], Mapping[str, Any]],
    agents: Sequence[str],
    scenarios: Sequence[str],
    metric: str,
    kind: str,
) -> str:
    """Markdown table of one metric: agents x scenarios."""
    lines = [
        "| agent | " + " | ".join(f"`{s}`" for s in scenarios) + " |",
        "|" + "---|" * (len(scenarios) + 1),
    ]
    for agent in agents:
        row = [f"`{agent}`"]
        for scenario in scenarios:
            data = results.get((agent, scenario))
            row.append("-" if data is None else _cell_text(data["summary"]["metrics"][metric], kind))
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def config_differences(config: Mapping[str, Any], reference: Mapping[str, Any]) -> dict[str, Any]:
    """Keys (``observation.*`` flattened) whose value differs from ``reference`` (or is new)."""
    diff: dict[str, Any] = {}
    for key, value in config.items():
        if key == "observation" and isinstance(value, Mapping):
            for sub, v in value.items():
                if reference.get("observation", {}).get(sub) != v:
                    diff[f"observation.{sub}"] = v
        elif reference.get(key, object()) != value:
            diff[key] = value
    return diff


def identical_episodes(a: Path, b: Path) -> bool:
    """Whether two episodes.csv files hold the same episodes (the first ``min(n_a, n_b)`` rows)."""
    with a.open() as fa, b.open() as fb:
        rows_a, rows_b = list(csv.reader(fa)), list(csv.reader(fb))
    n = min(len(rows_a), len(rows_b))
    return n > 1 and rows_a[:n] == rows_b[:n]


# ============================================================================ the document


def _model_lines(results: Mapping[tuple[str, str], Mapping[str, Any]], agents: Sequence[str]) -> list[str]:
    lines = []
    for agent in agents:
        data = next((d for (a, _), d in results.items() if a == agent), None)
        if data is None:
            continue
        info = data["agent_info"]
        if "model" not in info:
            lines.append(f"- `{agent}`: rule-based ({info.get('rule', '')}); no model.")
            continue
        training = info.get("training", {})
        steps = training.get("training_steps")
        seconds = training.get("training_seconds")
        lines.append(
            f"- `{agent}`: `{info['model']}` (SHA-256 `{info['sha256'][:16]}...`), made by "
            f"`{training.get('command', 'unknown')}`; training steps {json.dumps(steps)}, "
            f"wall time [s] {json.dumps(seconds)}."
        )
    return lines


def _relative(path: str, doc: Path) -> str:
    return os.path.relpath(Path(path).resolve(), doc.parent.resolve())


def write_document(
    doc: Path,
    results: Mapping[tuple[str, str], Mapping[str, Any]],
    agents: Sequence[str],
    scenarios: Sequence[str],
    figures: Mapping[str, str],
    run: Mapping[str, Any],
    seed_sets: Mapping[str, SeedSet] | None = None,
) -> str:
    """Write ``docs/results.md``; returns the headline table.

    :param seed_sets: the training-seed bundles of each agent and their cells (section "Spread over
        training seeds"; none: no such section).
    """
    nominal = {a: results[(a, "nominal")] for a in agents if (a, "nominal") in results}
    headline = scenario_table(nominal, agents) if nominal else ""
    first = next(iter(results.values()))
    seed = first["seeds"]["first"]
    counts = sorted({d["episodes"] for d in results.values()})
    out: list[str] = [
        "# Results",
        "",
        f"> Generated by `{run['command']}` on {run['date']} in {run['seconds']:.0f} s "
        f"({run['workers']} worker process(es); {run['cached']} of {len(results)} cells from the cache; "
        f"the cells took {run['cell_seconds']:.0f} s of evaluation in all); do not edit by hand, "
        "rerun the command. "
        "Per-episode data: `metrics.json` and `episodes.csv` of each cell under "
        f"`{run['cache']}/<agent>/<scenario>/`.",
        "",
        "## Setup",
        "",
        f"- Episodes per cell: {run['episodes']} ({run['hrl_nominal_episodes']} for `hrl` on `nominal`, "
        f"{run.get('hrl_stress_episodes', run['episodes'])} on every other scenario); "
        f"cells with {', '.join(map(str, counts))} episodes.",
        f"- Seeds: episode i of every cell is reset with seed {seed} + i, so every agent meets the same "
        "initial scenes in every scenario (paired comparison). Training seeds are `1000 s + i` "
        "(training env i of a run with `--seed s`; `1000 s + 999` for its evaluation env), below "
        f"10^6 for the shipped models (s = 0): evaluation seeds (>= {EVAL_SEED}) are disjoint from them.",
        "- Sampling: safety (TTC, gaps) after every simulation frame (0.1 s); comfort from the ego's "
        "per-frame telemetry; definitions in `docs/paper-mapping.md` (Evaluation metrics), agents and "
        "scenarios in `docs/paper-mapping.md` (Evaluation).",
        "- Intervals: 95 %; Wilson score intervals for rates, Student t for means. Means are over the "
        "episodes where the quantity exists (lane-change duration: completed lane changes).",
        "- Lane-change duration: from the start of the execution that completed to the settle test "
        "(centre within 0.05 m of the target lane centre, heading within 0.01 rad), the same test for "
        "every agent.",
        "",
        "Models:",
        "",
        *_model_lines(results, agents),
        "",
        "Agents:",
        "",
        *[f"- `{a}`: {DESCRIPTIONS[a]}." for a in agents],
        "",
        "Scenarios (env config on top of the defaults):",
        "",
        *[f"- `{s}`: {SCENARIO_NOTES[s]}; `{json.dumps(SCENARIOS[s])}`." for s in scenarios],
        "",
    ]
    defaults = default_config()
    diffs = []
    for agent in agents:
        data = next((d for (a, s), d in results.items() if a == agent and s == "nominal"), None)
        if data is not None:
            diff = config_differences(data["env_config"], defaults)
            diff.pop("record_trajectory", None)
            diffs.append(f"- `{agent}` (`{data['env_id']}`): {json.dumps(diff) if diff else 'none'}")
    out += ["Env config of each agent on `nominal`, keys that differ from the package defaults:", ""]
    out += [*diffs, ""]
    stale = {a: d for a, d in run.get("training_differences", {}).items() if d}
    if stale:
        out += [
            "Models trained on another scene distribution than the one evaluated (key: [training, "
            "evaluation]); retrain them with their command for a like-for-like comparison:",
            "",
            *[f"- `{a}`: `{json.dumps(d)}`" for a, d in stale.items()],
            "",
        ]
    out += ["## Headline: the nominal scenario", "", headline, LEGEND, ""]
    out += ["## By scenario", ""]
    for title, metric, kind in (
        ("Lane-change success rate [%] (completed, no collision)", "lane_change_success_rate", "rate"),
        ("Collision rate [%], 95 % CI", "collision_rate", "rate"),
        (
            "At-fault collision rate [%], 95 % CI (fault rule of `docs/paper-mapping.md`)",
            "at_fault_collision_rate",
            "rate",
        ),
        ("Lane-change duration [s], mean [95 % CI]", "lane_change_duration", "mean"),
        ("Peak lateral acceleration [m/s^2], mean (max)", "peak_lateral_acceleration", "mean_max"),
        (
            "Undemanded hard braking [%] (a 2 s mean deceleration above 3.5 m/s^2 without the safety layer "
            "acting), 95 % CI",
            "hard_braking_undemanded_rate",
            "rate",
        ),
        ("Episodes with a minimum TTC below 1.5 s [%]", "ttc_below_threshold_rate", "rate_only"),
    ):
        out += [f"### {title}", "", matrix_table(results, agents, scenarios, metric, kind)]
    out += seed_spread_lines(seed_sets or {}, scenarios, int(run.get("seed_episodes", 0)), seed, run["cache"])
    falsified = run.get("falsification") or {}
    hrl_seeds = (seed_sets or {}).get("hrl")
    nominal_seeds = (
        {n: c for (n, sc), c in hrl_seeds.cells.items() if sc == "nominal"} if hrl_seeds is not None else None
    )
    out += [
        "## Decision-layer targets",
        "",
        "The targets of the target-gap decision layer (`hrl` on held-out seeds; each line checked from the "
        "tables of this document):",
        "",
        *decision_targets(results, nominal_seeds),
        "",
    ]
    out += ["## Safety targets", ""]
    out += [
        "The targets of the safety layer (`hrl` on held-out seeds; each line checked from the tables "
        "of this document):",
        "",
        *safety_targets(results, {tuple(k.split("/")): v for k, v in falsified.items()}),  # type: ignore[misc]
        "",
    ]
    if falsified:
        budget = next(iter(falsified.values()))["budget"]
        out += [
            "## Falsification",
            "",
            f"`python -m evaluate.falsify --agent A --scenario S --budget {budget}` for each row (the same "
            "budget for every agent): a cross-entropy search over the scenario's parameters (initial speeds, "
            "gap length and offset, each stress event's time and magnitude) towards collisions, at-fault "
            "ones first, then a low time to collision. Every collision found is written as a replayable "
            "case (agent, scenario, env config, seed) and replayed at the end. Runs under "
            f"`{run.get('falsify_cache', 'runs/falsify')}/<agent>-<scenario>/`.",
            "",
            falsification_table({tuple(k.split("/")): v for k, v in falsified.items()}),  # type: ignore[misc]
            "",
        ]
    out += ["## Each scenario", ""]
    for scenario in scenarios:
        cells = {a: results[(a, scenario)] for a in agents if (a, scenario) in results}
        out += [f"### `{scenario}`", "", scenario_table(cells, agents)]
    out += ["## Figures", ""]
    captions = {
        "fig6": "Fig. 6: training loss and episode reward of the `hrl` agent, per training stage.",
        "fig7": "Fig. 7: the car-following module from the typical initial condition.",
        "fig8": "Fig. 8: a lane change of the `hrl` agent: (a) kinematics, (b) trajectory and reference.",
        "fig9": "Lane changes of the agents compared: lateral offset and lateral acceleration.",
    }
    for name, caption in captions.items():
        result = figures.get(name)
        if result is None:
            continue
        if result.startswith("not made"):
            out += [f"- {caption} {result}", ""]
        else:
            out += [f"![{caption}]({_relative(result, doc)})", "", f"*{caption}*", ""]
            if name == "fig7" and "fig7_summary" in figures:
                out += [f"Typical initial condition: {figures['fig7_summary']}", ""]
    notes = run.get("notes", [])
    if notes:
        out += ["## Checks", "", *[f"- {note}" for note in notes], ""]
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text("\n".join(out).rstrip() + "\n")
    return headline


def update_readme(readme: Path, headline: str, doc: Path) -> bool:
    """Write the headline between the README markers, if both are there."""
    if not readme.is_file():
        return False
    text = readme.read_text()
    if README_START not in text or README_END not in text:
        return False
    before, rest = text.split(README_START, 1)
    _, after = rest.split(README_END, 1)
    link = os.path.relpath(doc.resolve(), readme.parent.resolve())
    block = f"{README_START}\nNominal scenario (from [{link}]({link})):\n\n{headline}{README_END}"
    readme.write_text(before + block + after)
    return True


# ============================================================================ driver


def parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    p = argparse.ArgumentParser(
        prog="python -m evaluate.report",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--episodes", type=int, default=200, help="episodes per cell (default 200)")
    p.add_argument("--hrl-nominal-episodes", type=int, default=500, help="episodes of hrl on nominal (500)")
    p.add_argument(
        "--hrl-stress-episodes", type=int, default=500, help="episodes of hrl on every other scenario (500)"
    )
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"first seed (default {EVAL_SEED})")
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--agents", nargs="+", default=list(AGENTS), choices=AGENTS)
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIO_ORDER), choices=SCENARIO_ORDER)
    p.add_argument("--cache", default="runs/report", help="per-cell results (default runs/report)")
    p.add_argument("--doc", default="docs/results.md", help="the document (default docs/results.md)")
    p.add_argument("--figures", default="docs/figures", help="figure directory (default docs/figures)")
    p.add_argument("--readme", default="README.md", help="README whose headline markers are updated")
    p.add_argument("--force", action="store_true", help="recompute every cell")
    p.add_argument(
        "--falsify-budget", type=int, default=2000, help="evaluations per falsification run (default 2000)"
    )
    p.add_argument(
        "--falsify-agents",
        nargs="*",
        default=list(FALSIFY_AGENTS),
        choices=AGENTS,
        help="none: no falsification",
    )
    p.add_argument("--falsify-scenarios", nargs="+", default=list(FALSIFY_SCENARIOS), choices=SCENARIO_ORDER)
    p.add_argument(
        "--falsify-cache", default="runs/falsify", help="falsification runs (default runs/falsify)"
    )
    p.add_argument("--skip-figures", action="store_true", help="do not make the figures")
    p.add_argument("--hrl-bundle", default=None, help="hrl bundle (default the shipped hrl-v0)")
    p.add_argument("--td3-bundle", default=None, help="td3 bundle (default the shipped td3-v0)")
    p.add_argument("--flat-model", default=None, help="flat-dqn model zip (default the shipped one)")
    p.add_argument(
        "--train-missing", action="store_true", help="make missing shipped models with their commands"
    )
    defaults = " ".join(f"{a}={d}" for a, d in DEFAULT_SEED_BUNDLES.items())
    p.add_argument(
        "--seed-bundles",
        nargs="*",
        default=None,
        metavar="AGENT=DIR",
        help="training-seed bundles DIR/seed-<N>/ of an agent, evaluated on every scenario "
        f"(default {defaults}, those that exist; none given: no seed bundles)",
    )
    p.add_argument(
        "--seed-episodes", type=int, default=200, help="episodes per seed bundle and scenario (default 200)"
    )
    p.add_argument(
        "--seed-scenarios",
        nargs="+",
        default=None,
        choices=SCENARIO_ORDER,
        help="scenarios of the seed bundles (default: every scenario of --scenarios)",
    )
    return p


def _ensure_models(agents: Sequence[str], models: Mapping[str, str | None], train_missing: bool) -> None:
    missing = []
    for agent in agents:
        if agent not in MODEL_AGENTS or models.get(agent) is not None:
            continue
        path = default_model_path(agent)
        present = path is not None and (
            (path / "manifest.json").is_file() if agent != "flat-dqn" else path.is_file()
        )
        if not present:
            missing.append(agent)
    if not missing:
        return
    if not train_missing:
        commands = "\n".join(f"  {agent}: {MAKE_COMMANDS[agent]}" for agent in missing)
        raise ModelNotFoundError(
            f"missing shipped models; make them with (or pass --train-missing):\n{commands}"
        )
    # hrl and hrl-now share one bundle, hence one command: run each distinct command once.
    by_command: dict[str, list[str]] = {}
    for agent in missing:
        by_command.setdefault(MAKE_COMMANDS[agent], []).append(agent)
    for command, needing in by_command.items():
        print(f"training the missing {' / '.join(needing)} model: {command}", file=sys.stderr)
        subprocess.run([sys.executable, *shlex.split(command)[1:]], check=True)


class _Job(NamedTuple):
    """One cell to evaluate: ``key`` says where its result goes (``("cell", agent, scenario)`` or
    ``("seed", agent, N, scenario)``)."""

    key: tuple[str | int, ...]
    agent: str
    model: str | None
    scenario: str
    episodes: int
    out: Path

    @property
    def label(self) -> str:
        """``agent/scenario`` or ``agent/seed-N/scenario``."""
        if self.key[0] == "seed":
            return f"{self.agent}/{SEED_PREFIX}{self.key[2]}/{self.scenario}"
        return f"{self.agent}/{self.scenario}"


def _seed_cell_dir(cache: Path, agent: str, seed: int, scenario: str) -> Path:
    return cache / "seeds" / agent / f"{SEED_PREFIX}{seed}" / scenario


def _run_jobs(
    jobs: Sequence[_Job], workers: int, seed: int, command: str, start: float
) -> list[tuple[_Job, dict[str, Any]]]:
    """Evaluate the cells in this process (one worker) or over ``workers`` processes."""
    done: list[tuple[_Job, dict[str, Any]]] = []

    def args(job: _Job) -> tuple[Any, ...]:
        return (job.agent, job.model, job.scenario, job.episodes, seed, str(job.out), command)

    if workers == 1:
        for job in jobs:
            data = _run_cell(*args(job))
            done.append((job, data))
            print(f"[{len(done)}/{len(jobs)}] {job.label}: {data['seconds']} s", file=sys.stderr)
        return done
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(_run_cell, *args(job)): job for job in jobs}
        for future in as_completed(futures):
            job = futures[future]
            data = future.result()
            done.append((job, data))
            elapsed = time.perf_counter() - start
            print(
                f"[{len(done)}/{len(jobs)}] {job.label}: {data['seconds']} s (elapsed {elapsed:.0f} s)",
                file=sys.stderr,
            )
    return done


def _seed_bundle_sets(values: Sequence[str] | None) -> tuple[dict[str, Path], dict[str, dict[int, Path]]]:
    """The directories of ``--seed-bundles`` and the seed bundles found in each (printed).

    :raises ValueError: for a bad option, or a given directory without ``seed-<N>/`` bundles.
    """
    directories, given = parse_seed_bundles(values)
    found: dict[str, dict[int, Path]] = {}
    for agent, directory in directories.items():
        bundles = seed_bundles(directory)
        if not bundles:
            if given:
                raise ValueError(f"--seed-bundles: no {SEED_PREFIX}<N>/ bundles in {str(directory)!r}")
            print(f"seed bundles of {agent}: none in {directory}", file=sys.stderr)
            continue
        found[agent] = bundles
        print(f"seed bundles of {agent}: {directory} (seeds {', '.join(map(str, bundles))})", file=sys.stderr)
    return directories, found


def main(argv: Sequence[str] | None = None) -> dict[tuple[str, str], dict[str, Any]]:
    """Run the report; returns (agent, scenario) -> metrics.json content."""
    p = parser()
    args = p.parse_args(argv)
    for name in ("episodes", "hrl_nominal_episodes", "hrl_stress_episodes", "workers", "seed_episodes"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    start = time.perf_counter()
    models: dict[str, str | None] = {
        "hrl": args.hrl_bundle,
        "hrl-now": args.hrl_bundle,
        "td3": args.td3_bundle,
        "flat-dqn": args.flat_model,
    }
    agents = [a for a in AGENTS if a in args.agents]
    scenarios = [s for s in SCENARIO_ORDER if s in args.scenarios]
    seed_scenarios = [s for s in scenarios if args.seed_scenarios is None or s in args.seed_scenarios]
    try:
        _ensure_models(agents, models, args.train_missing)
        built = {agent: build_agent(agent, models.get(agent)) for agent in agents}
        seed_directories, seed_bundle_sets = _seed_bundle_sets(args.seed_bundles)
        seed_built = {
            (agent, n): build_agent(agent, bundle)
            for agent, bundles in seed_bundle_sets.items()
            for n, bundle in bundles.items()
        }
    except (ModelNotFoundError, ValueError) as exc:
        p.error(str(exc))
    cache = Path(args.cache)
    command = "python -m evaluate.report " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv)
    )

    # 1. Which cells need computing.
    results: dict[tuple[str, str], dict[str, Any]] = {}
    jobs: list[_Job] = []
    for agent in agents:
        for scenario in scenarios:
            episodes = args.episodes
            if agent == "hrl":
                episodes = args.hrl_nominal_episodes if scenario == "nominal" else args.hrl_stress_episodes
            expected = _expected(built[agent], scenario, episodes, args.seed)
            out = _cell_dir(cache, agent, scenario)
            cached = None if args.force else _cached(out, expected)
            if cached is not None:
                results[(agent, scenario)] = cached
            else:
                jobs.append(
                    _Job(("cell", agent, scenario), agent, models.get(agent), scenario, episodes, out)
                )
    main_jobs = len(jobs)
    seed_cells: dict[tuple[str, int, str], dict[str, Any]] = {}
    for agent, bundles in seed_bundle_sets.items():
        for n, bundle in bundles.items():
            for scenario in seed_scenarios:
                expected = _expected(seed_built[(agent, n)], scenario, args.seed_episodes, args.seed)
                out = _seed_cell_dir(cache, agent, n, scenario)
                cached = None if args.force else _cached(out, expected)
                if cached is not None:
                    seed_cells[(agent, n, scenario)] = cached
                else:
                    key = ("seed", agent, n, scenario)
                    jobs.append(_Job(key, agent, str(bundle), scenario, args.seed_episodes, out))
    print(f"{len(results)} cells cached, {main_jobs} to run", file=sys.stderr)
    if seed_bundle_sets:
        print(f"{len(seed_cells)} seed cells cached, {len(jobs) - main_jobs} to run", file=sys.stderr)

    # 2. Estimate, then run (largest cells first, over the worker processes).
    if jobs:
        needed = sorted({job.agent for job in jobs})
        timing = calibrate(
            {
                a: built[a] if a in built else next(v for (b, _), v in seed_built.items() if b == a)
                for a in needed
            }
        )
        total = sum(timing[job.agent] * job.episodes for job in jobs)
        workers = min(args.workers, len(jobs))
        print(
            f"estimated {total / workers / 60:.1f} min for {sum(job.episodes for job in jobs)} episodes on "
            f"{workers} worker(s) (s/episode on nominal: "
            f"{json.dumps({a: round(t, 3) for a, t in timing.items()})})",
            file=sys.stderr,
        )
        jobs.sort(key=lambda job: -timing[job.agent] * job.episodes)
        for job, data in _run_jobs(jobs, workers, args.seed, command, start):
            if job.key[0] == "cell":
                results[(job.agent, job.scenario)] = data
            else:
                seed_cells[(job.agent, int(job.key[2]), job.scenario)] = data

    # 3. Figures.
    figures: dict[str, str] = {}
    if not args.skip_figures:
        import torch

        from evaluate.figures import generate

        torch.set_num_threads(1)
        figures = generate(Path(args.figures), bundle=models["hrl"], seed=args.seed, models=models)
        for name, result in figures.items():
            print(f"{name}: {result}", file=sys.stderr)

    # 4. Checks derived from the results themselves.
    notes = []
    if "nominal" in scenarios:
        for scenario in scenarios:
            if scenario == "nominal":
                continue
            same = [
                a
                for a in agents
                if identical_episodes(
                    _cell_dir(cache, a, "nominal") / "episodes.csv",
                    _cell_dir(cache, a, scenario) / "episodes.csv",
                )
            ]
            if same:
                notes.append(
                    f"`{scenario}` gave exactly the episodes of `nominal` (every column of episodes.csv, "
                    f"same seeds) for {', '.join(f'`{a}`' for a in same)}: the scenario changed nothing "
                    "for them."
                )

    # 5. Falsification (cached like the cells).
    falsify_runs = [(a, s) for s in args.falsify_scenarios for a in args.falsify_agents]
    falsified = falsification_results(
        falsify_runs, models, args.falsify_budget, Path(args.falsify_cache), args.workers, args.force
    )

    # 6. The document.
    run = {
        "command": command,
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "seconds": time.perf_counter() - start,
        "workers": args.workers,
        "cached": len(results) - main_jobs,
        "cell_seconds": sum(float(d["seconds"]) for d in results.values()),
        "cache": args.cache,
        "episodes": args.episodes,
        "hrl_nominal_episodes": args.hrl_nominal_episodes,
        "hrl_stress_episodes": args.hrl_stress_episodes,
        "notes": notes,
        "falsification": {f"{a}/{s}": falsified[(a, s)] for a, s in falsify_runs},
        "falsify_cache": args.falsify_cache,
        "training_differences": {a: built[a].training_differences() for a in agents},
        "seed_episodes": args.seed_episodes,
        "seed_bundles": {a: str(d) for a, d in seed_directories.items() if a in seed_bundle_sets},
    }
    seed_sets = {}
    for agent, bundles in seed_bundle_sets.items():
        shipped = Path(models.get(agent) or default_model_path(agent) or "")
        number, how = shipped_seed(shipped, bundles)
        seed_sets[agent] = SeedSet(
            str(seed_directories[agent]),
            bundles,
            str(shipped),
            number,
            how,
            {(n, sc): d for (a, n, sc), d in seed_cells.items() if a == agent},
        )
        print(
            f"seed bundles of {agent}: the shipped bundle is {SEED_PREFIX}{number} ({how})", file=sys.stderr
        )
    doc = Path(args.doc)
    headline = write_document(doc, results, agents, scenarios, figures, run, seed_sets)
    summary = {f"{a}/{s}": d["summary"] for (a, s), d in results.items()}
    seed_summary = {f"{a}/{SEED_PREFIX}{n}/{s}": d["summary"] for (a, n, s), d in seed_cells.items()}
    cache.mkdir(parents=True, exist_ok=True)
    (cache / "summary.json").write_text(
        json.dumps({"run": run, "cells": summary, "seed_cells": seed_summary}, indent=2) + "\n"
    )
    print(f"wrote {doc} ({run['seconds']:.0f} s)", file=sys.stderr)
    if update_readme(Path(args.readme), headline, doc):
        print(f"updated the headline table in {args.readme}", file=sys.stderr)
    else:
        print(f"{args.readme}: no {README_START} / {README_END} markers, not updated", file=sys.stderr)
    return results


if __name__ == "__main__":
    main()
