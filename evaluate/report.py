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
``DIR/seed-<N>/``, or a sweep's directory (``runs/sweeps/<name>``: its finished trials' bundles).
Every seed bundle is evaluated on every scenario for ``--seed-episodes`` episodes (default 200, the
same evaluation seeds), cached like the other cells under
``<cache>/seeds/<agent>/seed-<N>/<scenario>/``, and the document gets a section "Spread over
training seeds": success and collision rates, mean and [min, max] over the seeds and one row per
seed, which seed the shipped bundle is, and whether it is the median seed by nominal success (the
rule).
"""

from __future__ import annotations

import argparse
import datetime
import json
import shlex
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from evaluate.agents import (
    AGENTS,
    ModelNotFoundError,
    build_agent,
    default_model_path,
)
from evaluate.core import EVAL_SEED, command_line
from evaluate.make_commands import MAKE_COMMANDS
from evaluate.report_cells import (
    Job,
    cached_cell,
    calibrate,
    cell_dir,
    expected_cell,
    falsification_results,
    identical_episodes,
    run_jobs,
    seed_cell_dir,
)
from evaluate.report_document import README_END, README_START, update_readme, write_document
from evaluate.report_seeds import (
    DEFAULT_SEED_BUNDLES,
    SEED_PREFIX,
    SeedSet,
    parse_seed_bundles,
    seed_bundles,
    shipped_seed,
)
from evaluate.report_tables import SCENARIO_ORDER

MODEL_AGENTS = ("hrl", "hrl-now", "td3", "flat-dqn")
#: Falsification runs of the report: the same budget for each (agent, scenario).
FALSIFY_AGENTS = ("hrl", "gap-acceptance", "idm-mobil")
FALSIFY_SCENARIOS = ("cut-in", "mixed")


# ============================================================================ running the cells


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
    p.add_argument(
        "--cell-episodes",
        nargs="+",
        default=[],
        metavar="AGENT[:SCENARIO]=N",
        help="episodes of one agent's cells (every scenario, or one), over --episodes and the hrl "
        "options: e.g. hrl-now=200 gap-acceptance:dense=200, so that a target's comparison has "
        "its protocol's episodes on both sides",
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
    p.add_argument(
        "--flat-model",
        default=None,
        help="flat-dqn model: a bundle directory or an SB3 DQN zip (default the shipped flat-dqn-v0)",
    )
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
        present = path is not None and (path / "manifest.json").is_file()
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
                raise ValueError(
                    f"--seed-bundles: no {SEED_PREFIX}<N>/ bundles (nor a sweep's finished bundles) "
                    f"in {str(directory)!r}"
                )
            print(f"seed bundles of {agent}: none in {directory}", file=sys.stderr)
            continue
        found[agent] = bundles
        print(f"seed bundles of {agent}: {directory} (seeds {', '.join(map(str, bundles))})", file=sys.stderr)
    return directories, found


def parse_cell_episodes(entries: Sequence[str]) -> dict[tuple[str, str | None], int]:
    """``--cell-episodes``: ``AGENT=N`` (every scenario of the agent) or ``AGENT:SCENARIO=N``.

    :return: (agent, scenario or None for every scenario) -> episodes.
    :raises ValueError: for an entry without ``=``, an unknown agent or scenario, a count that is
        not an int >= 1, or the same cell named twice.
    """
    parsed: dict[tuple[str, str | None], int] = {}
    for entry in entries:
        where, sep, count = entry.partition("=")
        if not sep:
            raise ValueError(f"--cell-episodes {entry!r}: expected AGENT=N or AGENT:SCENARIO=N")
        agent, _, scenario = where.partition(":")
        if agent not in AGENTS:
            raise ValueError(
                f"--cell-episodes {entry!r}: unknown agent {agent!r}; choose from {list(AGENTS)}"
            )
        if scenario and scenario not in SCENARIO_ORDER:
            raise ValueError(
                f"--cell-episodes {entry!r}: unknown scenario {scenario!r}; "
                f"choose from {list(SCENARIO_ORDER)}"
            )
        if not count.isdigit() or int(count) < 1:
            raise ValueError(f"--cell-episodes {entry!r}: episodes must be an int >= 1, got {count!r}")
        key = (agent, scenario or None)
        if key in parsed:
            raise ValueError(f"--cell-episodes {entry!r}: {where!r} is given twice")
        parsed[key] = int(count)
    return parsed


def cell_episodes(
    agent: str,
    scenario: str,
    episodes: int,
    hrl_nominal: int,
    hrl_stress: int,
    overrides: Mapping[tuple[str, str | None], int],
) -> int:
    """Episodes of one cell: ``--episodes``, the hrl options for ``hrl``, then ``--cell-episodes``
    (an agent's scenario over the agent's every scenario)."""
    count = episodes
    if agent == "hrl":
        count = hrl_nominal if scenario == "nominal" else hrl_stress
    return overrides.get((agent, scenario), overrides.get((agent, None), count))


def main(argv: Sequence[str] | None = None) -> dict[tuple[str, str], dict[str, Any]]:
    """Run the report; returns (agent, scenario) -> metrics.json content."""
    p = parser()
    args = p.parse_args(argv)
    for name in ("episodes", "hrl_nominal_episodes", "hrl_stress_episodes", "workers", "seed_episodes"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    try:
        overrides = parse_cell_episodes(args.cell_episodes)
    except ValueError as exc:
        p.error(str(exc))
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
    command = command_line("python -m evaluate.report", argv)

    # 1. Which cells need computing.
    results: dict[tuple[str, str], dict[str, Any]] = {}
    jobs: list[Job] = []
    for agent in agents:
        for scenario in scenarios:
            episodes = cell_episodes(
                agent,
                scenario,
                args.episodes,
                args.hrl_nominal_episodes,
                args.hrl_stress_episodes,
                overrides,
            )
            expected = expected_cell(built[agent], scenario, episodes, args.seed)
            out = cell_dir(cache, agent, scenario)
            cached = None if args.force else cached_cell(out, expected)
            if cached is not None:
                results[(agent, scenario)] = cached
            else:
                jobs.append(Job(("cell", agent, scenario), agent, models.get(agent), scenario, episodes, out))
    main_jobs = len(jobs)
    seed_cells: dict[tuple[str, int, str], dict[str, Any]] = {}
    for agent, bundles in seed_bundle_sets.items():
        for n, bundle in bundles.items():
            for scenario in seed_scenarios:
                expected = expected_cell(seed_built[(agent, n)], scenario, args.seed_episodes, args.seed)
                out = seed_cell_dir(cache, agent, n, scenario)
                cached = None if args.force else cached_cell(out, expected)
                if cached is not None:
                    seed_cells[(agent, n, scenario)] = cached
                else:
                    key = ("seed", agent, n, scenario)
                    jobs.append(Job(key, agent, str(bundle), scenario, args.seed_episodes, out))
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
        for job, data in run_jobs(jobs, workers, args.seed, command, start):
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
                    cell_dir(cache, a, "nominal") / "episodes.csv",
                    cell_dir(cache, a, scenario) / "episodes.csv",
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
        "cell_episodes": list(args.cell_episodes),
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
