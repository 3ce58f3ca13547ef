"""highway-env vs SUMO: the same agents, scenarios and seeds on both simulators' traffic.

    python -m evaluate.simulators --workers 2 --episodes 100

Runs every (traffic, agent, scenario) cell with ``python -m evaluate``'s code (episode i reset
with seed ``--seed + i`` in every cell, so each column meets the same initial scenes), caches
each cell under ``--cache`` (``<traffic>/<agent>/<scenario>/``, reused when made with the same
episodes, seeds, model, env config and sources), and writes the section "highway-env vs SUMO"
of ``docs/results.md`` between its markers (``python -m evaluate.report`` keeps the section when
it rewrites the document). Traffic variants (:data:`TRAFFIC`):

- ``highway-env``: ``lane-change-v0``, highway-env's lane-keeping IDM (the report's own figures);
- ``sumo-idm``: ``sumo-lane-change-v0``, SUMO's IDM with highway-env's parameters, lane keeping;
- ``sumo-krauss``: SUMO's Krauss model with SUMO's defaults (driver imperfection 0.5), lane keeping;
- ``sumo-lc2013``: Krauss with SUMO's free lane changing (LC2013): traffic that changes lane on
  its own, into the ego's lane too.

Needs the extra ``sumo`` for every variant but ``highway-env``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from evaluate.agents import SUMO_AGENTS, build_agent
from evaluate.core import EVAL_SEED, command_line, evaluate
from evaluate.report_cells import cached_cell, expected_cell
from evaluate.report_tables import cell_text
from highway_lc_hrl.envs.scenarios import SCENARIOS
from highway_lc_hrl.metrics import json_safe

#: Traffic variant -> (simulator, env config overrides).
TRAFFIC: dict[str, tuple[str, dict[str, Any] | None]] = {
    "highway-env": ("highway-env", None),
    "sumo-idm": ("sumo", {"sumo": {"car_following": "IDM", "lane_changing": "keep"}}),
    "sumo-krauss": ("sumo", {"sumo": {"car_following": "Krauss", "lane_changing": "keep"}}),
    "sumo-lc2013": ("sumo", {"sumo": {"car_following": "Krauss", "lane_changing": "LC2013"}}),
}
#: The markers of the section in ``docs/results.md``.
SECTION_START = "<!-- simulators:start -->"
SECTION_END = "<!-- simulators:end -->"
#: The table's columns: (header, metric, kind of :func:`~evaluate.report_tables.cell_text`).
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("success %", "lane_change_success_rate", "rate"),
    ("collision %", "collision_rate", "rate"),
    ("at-fault %", "at_fault_collision_rate", "rate_only"),
    ("time to LC [s]", "time_to_complete", "mean_only"),
    ("peak braking [m/s^2]", "peak_longitudinal_deceleration", "mean_only"),
    ("min TTC [s]", "min_ttc", "median"),
    ("speed [m/s]", "mean_speed", "mean_only"),
    ("abort %", "abort_rate", "rate_only"),
)


def parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    p = argparse.ArgumentParser(
        prog="python -m evaluate.simulators",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--agents", nargs="+", default=["hrl", "hrl-now", "gap-acceptance"], choices=SUMO_AGENTS)
    p.add_argument(
        "--scenarios", nargs="+", default=["nominal", "dense", "cut-in"], choices=sorted(SCENARIOS)
    )
    p.add_argument("--traffic", nargs="+", default=list(TRAFFIC), choices=list(TRAFFIC))
    p.add_argument("--episodes", type=int, default=100, help="episodes per cell (default 100)")
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"seed of episode 0 (default {EVAL_SEED})")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--cache", default="runs/simulators", help="cell cache (default runs/simulators)")
    p.add_argument("--doc", default="docs/results.md", help="the document whose section is written")
    return p


def run_cell(
    traffic: str, agent_name: str, scenario: str, episodes: int, seed: int, out: str, command: str
) -> dict[str, Any]:
    """One cell (in a worker process: one libsumo simulation each)."""
    import torch

    torch.set_num_threads(1)
    simulator, overrides = TRAFFIC[traffic]
    agent = build_agent(agent_name, None, simulator)
    return evaluate(agent, scenario, episodes, out=Path(out), seed=seed, overrides=overrides, command=command)


def _expected(traffic: str, agent_name: str, scenario: str, episodes: int, seed: int) -> dict[str, Any]:
    simulator, overrides = TRAFFIC[traffic]
    agent = build_agent(agent_name, None, simulator)
    expected = expected_cell(agent, scenario, episodes, seed)
    expected["env_config"] = json_safe(agent.env_config(scenario, None, overrides))
    expected["simulator"] = simulator
    return expected


def section(
    results: Mapping[tuple[str, str, str], Mapping[str, Any]],
    traffic: Sequence[str],
    agents: Sequence[str],
    scenarios: Sequence[str],
    command: str,
    seconds: float,
) -> str:
    """The markdown section (between its markers)."""
    first = next(iter(results.values()))
    episodes = sorted({d["episodes"] for d in results.values()})
    lines = [
        SECTION_START,
        "## highway-env vs SUMO",
        "",
        f"> Generated by `{command}` in {seconds:.0f} s; do not edit by hand, rerun the command. "
        f"Per-episode data under `runs/simulators/<traffic>/<agent>/<scenario>/`.",
        "",
        f"The same agents (shipped bundles), scenarios and seeds (episode i reset with seed "
        f"{first['seeds']['first']} + i, {', '.join(map(str, episodes))} episodes per cell) on highway-env's "
        "traffic and on SUMO's, through `sumo-lane-change-v0` (`highway_lc_hrl.sumo`): SUMO places the "
        "scene the shared sampler draws for the seed and drives every vehicle but the ego with its own "
        "models; the ego (quintic + Pure Pursuit, the safety layer, the agent) is unchanged. Traffic: "
        "`highway-env`: highway-env's lane-keeping IDM; `sumo-idm`: SUMO's IDM with highway-env's "
        "parameters, lane keeping; `sumo-krauss`: SUMO's Krauss (its defaults, driver imperfection 0.5), "
        "lane keeping; `sumo-lc2013`: Krauss with SUMO's free lane changing (LC2013), traffic that "
        "changes lane on its own. A collision is the ego's when either highway-env's footprint test or "
        "SUMO's own detection sees it; at-fault by `highway_lc_hrl.safety.fault`.",
        "",
    ]
    for scenario in scenarios:
        lines += [f"### `{scenario}`", ""]
        header = "| agent | traffic | " + " | ".join(c[0] for c in COLUMNS) + " | s / episode |"
        lines += [header, "|" + "---|" * (len(COLUMNS) + 3)]
        for agent in agents:
            for variant in traffic:
                data = results.get((variant, agent, scenario))
                if data is None:
                    continue
                metrics = data["summary"]["metrics"]
                row = [f"`{agent}`", f"`{variant}`"] + [cell_text(metrics[m], k) for _, m, k in COLUMNS]
                row.append(f"{data['seconds_per_episode']:.3g}")
                lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    lines.append(SECTION_END)
    return "\n".join(lines) + "\n"


def write_section(doc: Path, text: str, start: str = SECTION_START, end: str = SECTION_END) -> None:
    """Put a section between its markers in ``doc`` (appended when it has none).

    :param text: the section, its markers included.
    :param start: its opening marker.
    :param end: its closing marker.
    """
    current = doc.read_text() if doc.is_file() else ""
    if start in current and end in current:
        before, rest = current.split(start, 1)
        _, after = rest.split(end, 1)
        updated = before + text.rstrip("\n") + after
    else:
        updated = current.rstrip("\n") + ("\n\n" if current else "") + text
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(updated)


def existing_section(doc: Path, start: str = SECTION_START, end: str = SECTION_END) -> str | None:
    """A section as ``doc`` holds it (with its markers), or ``None``."""
    if not doc.is_file():
        return None
    text = doc.read_text()
    if start not in text or end not in text:
        return None
    return start + text.split(start, 1)[1].split(end, 1)[0] + end + "\n"


def main(argv: Sequence[str] | None = None) -> dict[tuple[str, str, str], dict[str, Any]]:
    """Run the CLI; returns the cells' metrics.json contents by (traffic, agent, scenario)."""
    p = parser()
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.workers < 1:
        p.error(f"--workers must be >= 1, got {args.workers}")
    if any(TRAFFIC[t][0] == "sumo" for t in args.traffic):
        from highway_lc_hrl.sumo import sumo_available

        if not sumo_available():
            p.error("SUMO is not installed: pip install 'highway-lc-hrl[sumo]'")
    command = command_line("python -m evaluate.simulators", argv)
    cache = Path(args.cache)
    start = time.perf_counter()
    results: dict[tuple[str, str, str], dict[str, Any]] = {}
    jobs: list[tuple[str, str, str]] = []
    for variant in args.traffic:
        for agent in args.agents:
            for scenario in args.scenarios:
                key = (variant, agent, scenario)
                expected = _expected(variant, agent, scenario, args.episodes, args.seed)
                cached = cached_cell(cache.joinpath(*key), expected)
                if cached is not None:
                    results[key] = cached
                else:
                    jobs.append(key)
    print(f"{len(results)} cells cached, {len(jobs)} to run", file=sys.stderr)

    def job_args(key: tuple[str, str, str]) -> tuple[Any, ...]:
        return (*key, args.episodes, args.seed, str(cache.joinpath(*key)), command)

    if args.workers == 1:
        for key in jobs:
            results[key] = run_cell(*job_args(key))
            print(f"{'/'.join(key)}: {results[key]['seconds']} s", file=sys.stderr)
    else:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=args.workers, mp_context=context) as pool:
            futures = {pool.submit(run_cell, *job_args(key)): key for key in jobs}
            for future in as_completed(futures):
                key = futures[future]
                results[key] = future.result()
                print(f"{'/'.join(key)}: {results[key]['seconds']} s", file=sys.stderr)
    seconds = time.perf_counter() - start
    text = section(results, args.traffic, args.agents, args.scenarios, command, seconds)
    write_section(Path(args.doc), text)
    print(text)
    return results


if __name__ == "__main__":
    main()
