"""The cells of the report: running them (in worker processes), caching them, and the falsification runs.

A cell is one (agent, scenario) evaluation, or one (agent, training seed, scenario) one; its
``metrics.json`` and ``episodes.csv`` live in :func:`cell_dir` / :func:`seed_cell_dir` under the
report's cache and are reused when :func:`cached_cell` finds them made with what
:func:`expected_cell` requires (episodes, seeds, model checksum, env config, source checksum).
"""

from __future__ import annotations

import csv
import json
import multiprocessing
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, NamedTuple

from evaluate.agents import EvalAgent, build_agent
from evaluate.core import EVAL_SEED, FORMAT_VERSION, evaluate, run_episodes, source_fingerprint
from evaluate.report_seeds import SEED_PREFIX
from highway_lc_hrl.metrics import json_safe


def cell_dir(cache: Path, agent: str, scenario: str) -> Path:
    return cache / agent / scenario


def _cell_identity(key: str, value: Any) -> Any:
    """``value`` of a cell's ``key`` as the cache compares it: an ``agent_info`` that names its model
    by checksum (``sha256``) is compared without the model's path, so that a cell made from another
    checkout or clone of the same model and code is reused."""
    if key == "agent_info" and isinstance(value, Mapping) and "sha256" in value:
        return {k: v for k, v in value.items() if k != "model"}
    return value


def cached_cell(path: Path, expected: Mapping[str, Any]) -> dict[str, Any] | None:
    """The cached metrics.json if it matches ``expected`` (episodes, seeds, model checksum, env
    config, source checksum; the model's path only where no checksum names it), with ``expected``'s
    ``agent_info`` (this checkout's model path)."""
    file = path / "metrics.json"
    if not file.is_file() or not (path / "episodes.csv").is_file():
        return None
    try:
        data: dict[str, Any] = json.loads(file.read_text())
    except json.JSONDecodeError:
        return None
    for key, value in expected.items():
        if _cell_identity(key, data.get(key)) != _cell_identity(key, value):
            return None
    if "agent_info" in expected:  # the model's path of this checkout, for the document
        data["agent_info"] = expected["agent_info"]
    return data


def run_cell(
    agent_name: str, model: str | None, scenario: str, episodes: int, seed: int, out: str, command: str
) -> dict[str, Any]:
    """One cell (in a worker process)."""
    import torch

    torch.set_num_threads(1)
    agent = build_agent(agent_name, model)
    return evaluate(agent, scenario, episodes, out=Path(out), seed=seed, command=command)


def run_falsification(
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
            futures = {pool.submit(run_falsification, *job): job for job in todo}
            for future in as_completed(futures):
                job = futures[future]
                results[(job[0], job[2])] = future.result()
                print(f"falsified {job[0]}/{job[2]}", file=sys.stderr)
    return results


def expected_cell(agent: EvalAgent, scenario: str, episodes: int, seed: int) -> dict[str, Any]:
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


class Job(NamedTuple):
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


def seed_cell_dir(cache: Path, agent: str, seed: int, scenario: str) -> Path:
    return cache / "seeds" / agent / f"{SEED_PREFIX}{seed}" / scenario


def run_jobs(
    jobs: Sequence[Job], workers: int, seed: int, command: str, start: float
) -> list[tuple[Job, dict[str, Any]]]:
    """Evaluate the cells in this process (one worker) or over ``workers`` processes."""
    done: list[tuple[Job, dict[str, Any]]] = []

    def args(job: Job) -> tuple[Any, ...]:
        return (job.agent, job.model, job.scenario, job.episodes, seed, str(job.out), command)

    if workers == 1:
        for job in jobs:
            data = run_cell(*args(job))
            done.append((job, data))
            print(f"[{len(done)}/{len(jobs)}] {job.label}: {data['seconds']} s", file=sys.stderr)
        return done
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(run_cell, *args(job)): job for job in jobs}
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
