"""Paired comparisons of the report's agents: the same seeds, hence the same initial scenes.

Every cell of the report resets episode i with seed ``seed + i``, so two agents' episodes of one
scenario are pairs. For each comparison the report makes (``hrl`` against ``hrl-now`` and against
``gap-acceptance``, :data:`COMPARISONS`) and each scenario where both cells exist, this pairs their
``episodes.csv`` rows by seed and compares the lane-change success with
:func:`~highway_lc_hrl.evaluation.stats.paired_binary_comparison`: the difference of the rates with
its paired 95 % interval, and the exact McNemar test. It reads the cached cells only::

    python -m evaluate.report_paired --cache runs/report     # prints the section
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path

from evaluate.report_cells import cell_dir
from evaluate.report_tables import SCENARIO_ORDER
from highway_lc_hrl.evaluation import PairedComparison, paired_binary_comparison

#: (agent a, agent b) pairs the report compares: the learned decision against its ablation and the
#: rule-based baseline.
COMPARISONS: tuple[tuple[str, str], ...] = (("hrl", "hrl-now"), ("hrl", "gap-acceptance"))
OUTCOME = "lane_change_success"


def _outcomes(path: Path) -> dict[int, bool]:
    with path.open() as f:
        return {int(row["seed"]): row[OUTCOME] == "True" for row in csv.DictReader(f)}


def paired_cell(cache: Path, a: str, b: str, scenario: str) -> PairedComparison | None:
    """The comparison of agents ``a`` and ``b`` on ``scenario`` over the seeds both cells ran, or
    ``None`` when a cell is missing or they share no seed."""
    files = [cell_dir(cache, agent, scenario) / "episodes.csv" for agent in (a, b)]
    if not all(f.is_file() for f in files):
        return None
    outcomes_a, outcomes_b = (_outcomes(f) for f in files)
    seeds = sorted(set(outcomes_a) & set(outcomes_b))
    if not seeds:
        return None
    return paired_binary_comparison([outcomes_a[s] for s in seeds], [outcomes_b[s] for s in seeds])


def paired_section(cache: Path, scenarios: Sequence[str] = SCENARIO_ORDER) -> list[str]:
    """The markdown lines of the section "Paired comparisons" (empty when no pair of cells exists)."""
    rows = []
    for a, b in COMPARISONS:
        for scenario in scenarios:
            r = paired_cell(cache, a, b, scenario)
            if r is None:
                continue
            rows.append(
                f"| `{a}` vs `{b}` | `{scenario}` | {r.n} | {r.both} | {r.only_a} | {r.only_b} | "
                f"{100 * r.difference:+.1f} [{100 * r.low:+.1f}, {100 * r.high:+.1f}] | {r.p_value:.2g} |"
            )
    if not rows:
        return []
    return [
        "## Paired comparisons",
        "",
        "Lane-change success of two agents on the same seeds (the episodes both cells ran, paired by "
        "seed): both succeed, only the first, only the second; the difference of the success rates "
        "[percentage points] with its paired 95 % interval (Newcombe's method 10) and the two-sided "
        "exact McNemar p-value (`highway_lc_hrl.evaluation.paired_binary_comparison`).",
        "",
        "| comparison | scenario | pairs | both | only first | only second | difference [pp], 95 % CI | p |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]


def main(argv: Sequence[str] | None = None) -> None:
    """Print the section from a report's cache."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--cache", default="runs/report", help="the report's cell cache")
    args = p.parse_args(argv)
    lines = paired_section(Path(args.cache))
    if not lines:
        p.error(f"no pair of cells of {COMPARISONS} in {args.cache!r}")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
