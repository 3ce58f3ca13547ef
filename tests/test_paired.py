"""The paired comparison of two agents on the same episodes (evaluation/stats.py) and the report's
paired section (evaluate/report_paired.py)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from highway_lc_hrl.evaluation import paired_binary_comparison


def _exact_mcnemar(only_a: int, only_b: int) -> float:
    m, k = only_a + only_b, min(only_a, only_b)
    return min(1.0, 2 * sum(math.comb(m, i) for i in range(k + 1)) / 2**m)


def test_counts_p_value_and_symmetry() -> None:
    a = [True] * 80 + [True] * 10 + [False] * 3 + [False] * 7
    b = [True] * 80 + [False] * 10 + [True] * 3 + [False] * 7
    r = paired_binary_comparison(a, b)
    assert (r.n, r.both, r.only_a, r.only_b, r.neither) == (100, 80, 10, 3, 7)
    assert r.difference == pytest.approx(0.07)
    assert r.p_value == pytest.approx(_exact_mcnemar(10, 3))
    assert r.low < r.difference < r.high
    s = paired_binary_comparison(b, a)
    assert (s.difference, s.low, s.high, s.p_value) == pytest.approx(
        (-r.difference, -r.high, -r.low, r.p_value)
    )


def test_edge_cases() -> None:
    same = paired_binary_comparison([True, False, True], [True, False, True])
    assert same.difference == 0.0 and same.p_value == 1.0 and same.low <= 0.0 <= same.high
    everything = paired_binary_comparison([True] * 5, [True] * 5)  # empty margins: phi taken as 0
    assert everything.difference == 0.0 and -1.0 <= everything.low <= 0.0 <= everything.high <= 1.0
    empty = paired_binary_comparison([], [])
    assert empty.n == 0 and math.isnan(empty.difference)
    with pytest.raises(ValueError, match="equal lengths"):
        paired_binary_comparison([True], [])


def test_newcombe_interval_covers_the_true_difference() -> None:
    # Correlated pairs (a shared scene makes both agents succeed or fail together more often):
    # the 95 % interval must cover p_a - p_b in about 95 % of 1,000 simulated reports.
    rng = np.random.default_rng(0)
    n, trials, covered = 200, 1000, 0
    cells = np.array([0.80, 0.08, 0.04, 0.08])  # both, only a, only b, neither
    true = cells[1] - cells[2]
    for _ in range(trials):
        kinds = rng.choice(4, size=n, p=cells)
        a = (kinds == 0) | (kinds == 1)
        b = (kinds == 0) | (kinds == 2)
        r = paired_binary_comparison(list(a), list(b))
        covered += r.low <= true <= r.high
    assert 0.925 <= covered / trials <= 0.975, covered / trials


def _cell(cache: Path, agent: str, scenario: str, outcomes: dict[int, bool]) -> None:
    folder = cache / agent / scenario
    folder.mkdir(parents=True)
    with (folder / "episodes.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["seed", "lane_change_success"])
        writer.writeheader()
        for seed, ok in outcomes.items():
            writer.writerow({"seed": seed, "lane_change_success": ok})


def test_the_report_section_pairs_the_cells_by_seed(tmp_path: Path) -> None:
    from evaluate.report_paired import main, paired_cell, paired_section

    # hrl ran 6 episodes, hrl-now 4 (seeds 10-13): 4 pairs; seed 12 only hrl, seed 13 only hrl-now
    _cell(tmp_path, "hrl", "dense", {10: True, 11: False, 12: True, 13: False, 14: True, 15: True})
    _cell(tmp_path, "hrl-now", "dense", {10: True, 11: False, 12: False, 13: True})
    r = paired_cell(tmp_path, "hrl", "hrl-now", "dense")
    assert r is not None and (r.n, r.both, r.only_a, r.only_b, r.neither) == (4, 1, 1, 1, 1)
    assert paired_cell(tmp_path, "hrl", "gap-acceptance", "dense") is None  # no such cell
    lines = paired_section(tmp_path)
    assert lines[0] == "## Paired comparisons"
    rows = [line for line in lines if line.startswith("| `hrl`")]
    low, high = 100 * r.low, 100 * r.high
    assert rows == [f"| `hrl` vs `hrl-now` | `dense` | 4 | 1 | 1 | 1 | +0.0 [{low:+.1f}, {high:+.1f}] | 1 |"]
    assert paired_section(tmp_path / "nothing") == []
    with pytest.raises(SystemExit):
        main(["--cache", str(tmp_path / "nothing")])
