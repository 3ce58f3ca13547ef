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
import multiprocessing
import shlex
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, NamedTuple

from evaluate.agents import (
    AGENTS,
    MAKE_COMMANDS,
    EvalAgent,
    ModelNotFoundError,
    build_agent,
    default_model_path,
)
from evaluate.core import EVAL_SEED, FORMAT_VERSION, evaluate, run_episodes, source_fingerprint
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
from highway_lc_hrl.metrics import json_safe

MODEL_AGENTS = ("hrl", "hrl-now", "td3", "flat-dqn")
#: Falsification runs of the report: the same budget for each (agent, scenario).
FALSIFY_AGENTS = ("hrl", "gap-acceptance", "idm-mobil")
FALSIFY_SCENARIOS = ("cut-in", "mixed")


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


def identical_episodes(a: Path, b: Path) -> bool:
    """Whether two episodes.csv files hold the same episodes (the first ``min(n_a, n_b)`` rows)."""
    with a.open() as fa, b.open() as fb:
        rows_a, rows_b = list(csv.reader(fa)), list(csv.reader(fb))
    n = min(len(rows_a), len(rows_b))
    return n > 1 and rows_a[:n] == rows_b[:n]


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
