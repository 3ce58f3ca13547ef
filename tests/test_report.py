"""The report's training-seed section (``--seed-bundles``): finding the seed bundles, naming the median
seed and the shipped one, the section's table, and a tiny report end to end with untrained bundles.

Like the report test in ``tests/test_evaluate.py``: the real ``main`` on one scenario with a couple of
episodes per cell; the models are untrained (built once per module), so only the mechanics count.
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
import torch as th

import highway_lc_hrl  # noqa: F401  (registers the envs)

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # the evaluate/ scripts live at the repository root
    sys.path.insert(0, str(REPO))

from evaluate import report, report_seeds  # noqa: E402


def _bundle(directory: Path, seed: int, metadata_seed: int | None = None) -> Path:
    """An untrained hrl bundle whose networks are initialised with ``seed`` (tiny networks)."""
    from stable_baselines3 import DQN

    from highway_lc_hrl import HierarchicalAgent, QuadraticQ
    from highway_lc_hrl.hierarchy import LaneChangeDecisionEnv

    th.set_num_threads(1)
    decision = DQN("MlpPolicy", LaneChangeDecisionEnv(), policy_kwargs={"net_arch": [8]}, seed=seed)
    qq = QuadraticQ("MlpPolicy", gym.make("highway_lc_hrl:car-following-v0"), seed=seed)
    metadata = {"command": "test fixture", "seed": seed if metadata_seed is None else metadata_seed}
    HierarchicalAgent(decision, qq, qq, metadata=metadata).save(directory)
    return directory


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``<dir>/seed-0``, ``<dir>/seed-1``: two untrained hrl bundles (different weights)."""
    root = tmp_path_factory.mktemp("seeds") / "hrl"
    for n in (0, 1):
        _bundle(root / f"seed-{n}", n)
    return root


# ============================================================================ pure helpers


def test_median_seed_by_nominal_success() -> None:
    assert report_seeds.median_seed({0: 0.90, 1: 0.97, 2: 0.95}) == 2
    assert report_seeds.median_seed({4: 0.5}) == 4
    # Even count: the lower of the two middle seeds.
    assert report_seeds.median_seed({0: 0.90, 1: 0.97, 2: 0.95, 3: 0.99}) == 2
    # Ties by seed number; keys may be seed directories.
    dirs = {Path("models/seeds/hrl/seed-3"): 0.9, Path("models/seeds/hrl/seed-10"): 0.9}
    assert report_seeds.median_seed(dirs) == Path("models/seeds/hrl/seed-3")
    assert report_seeds.median_seed({"seed-2": 0.8, "seed-1": 0.8, "seed-0": 0.8}) == "seed-1"
    with pytest.raises(ValueError, match="at least one"):
        report_seeds.median_seed({})
    with pytest.raises(ValueError, match="finite"):
        report_seeds.median_seed({0: float("nan")})


def test_seed_bundle_discovery_and_option(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = tmp_path / "models" / "seeds" / "hrl"
    for name in ("seed-2", "seed-10", "seed-0", "seed-x", "other"):
        (root / name).mkdir(parents=True)
        (root / name / "manifest.json").write_text("{}")
    (root / "seed-5").mkdir()  # no manifest: not a bundle
    assert report_seeds.seed_number("seed-12") == 12 and report_seeds.seed_number(root / "seed-3") == 3
    assert report_seeds.seed_number("seed-x") is None and report_seeds.seed_number(7) == 7
    assert list(report_seeds.seed_bundles(root)) == [0, 2, 10]
    assert report_seeds.seed_bundles(tmp_path / "absent") == {}
    # Defaults: the directories that exist (relative to the working directory).
    monkeypatch.chdir(tmp_path)
    assert report_seeds.parse_seed_bundles(None) == ({"hrl": Path("models/seeds/hrl")}, False)
    assert report_seeds.parse_seed_bundles([]) == ({}, True)
    assert report_seeds.parse_seed_bundles(["td3=a/b"]) == ({"td3": Path("a/b")}, True)
    for bad, message in (
        (["hrl"], "AGENT=DIR"),
        (["idm-mobil=x"], "loads no bundle"),
        (["hrl=x", "hrl=y"], "twice"),
    ):
        with pytest.raises(ValueError, match=message):
            report_seeds.parse_seed_bundles(bad)
    with pytest.raises(ValueError, match="no seed-<N>/ bundles"):
        report._seed_bundle_sets([f"td3={tmp_path}"])
    directories, found = report._seed_bundle_sets(None)
    assert directories == {"hrl": Path("models/seeds/hrl")} and list(found["hrl"]) == [0, 2, 10]


def test_shipped_seed_by_model_files_then_metadata(seeds: Path, tmp_path: Path) -> None:
    bundles = report_seeds.seed_bundles(seeds)
    copy = shutil.copytree(seeds / "seed-1", tmp_path / "shipped")
    assert report_seeds.shipped_seed(copy, bundles) == (1, "same model files: SHA-256 of every part")
    retrained = _bundle(tmp_path / "retrained", 7, metadata_seed=0)  # other weights, "seed": 0
    number, how = report_seeds.shipped_seed(retrained, bundles)
    assert number == 0 and "metadata" in how
    stranger = _bundle(tmp_path / "stranger", 7)
    assert report_seeds.shipped_seed(stranger, bundles)[0] is None
    number, how = report_seeds.shipped_seed(tmp_path / "absent", bundles)
    assert number is None and "cannot be read" in how


def _cell(success: float, collision: float, n: int = 100) -> dict[str, Any]:
    def rate(p: float) -> dict[str, Any]:
        return {"estimate": p, "ci_low": max(0.0, p - 0.05), "ci_high": min(1.0, p + 0.05), "n": n}

    return {
        "summary": {"metrics": {"lane_change_success_rate": rate(success), "collision_rate": rate(collision)}}
    }


def test_seed_spread_section() -> None:
    cells = {
        (0, "nominal"): _cell(0.90, 0.02),
        (1, "nominal"): _cell(0.96, 0.00),
        (2, "nominal"): _cell(0.99, 0.01),
        (0, "dense"): _cell(0.50, 0.10),
        (1, "dense"): _cell(0.70, 0.00),
        (2, "dense"): _cell(0.60, 0.05),
    }
    bundles = {n: Path(f"models/seeds/hrl/seed-{n}") for n in (0, 1, 2)}
    shipped = report_seeds.SeedSet(
        "models/seeds/hrl", bundles, "pretrained/hrl-v0", 1, "same model files", cells
    )
    lines = report_seeds.seed_spread_lines(
        {"hrl": shipped}, ["nominal", "dense"], 200, 1_000_000, "runs/report"
    )
    text = "\n".join(lines)
    assert lines[0] == "## Spread over training seeds"
    assert report_seeds.MEDIAN_SEED_RULE in text and "200 episodes" in text and "1000000 + i" in text
    assert "### `hrl`: 3 training seeds (`models/seeds/hrl`)" in text
    assert (
        "`seed-1` (same model files)" in text and "Median seed by nominal success: `seed-1` (96.0 %)" in text
    )
    assert "the rule holds." in text
    assert "| `nominal` | mean [min, max] over 3 | 95.0 [90.0, 99.0] | 1.0 [0.0, 2.0] |" in text
    assert "| `dense` | mean [min, max] over 3 | 60.0 [50.0, 70.0] | 5.0 [0.0, 10.0] |" in text
    assert "| | `seed-1` (shipped) | 96.0 [91.0, 100.0] | 0.0 [0.0, 5.0] |" in text
    assert sum(line.startswith("| | `seed-") for line in lines) == 6  # one row per seed and scenario
    other = shipped._replace(shipped_seed=2)
    text = "\n".join(
        report_seeds.seed_spread_lines({"hrl": other}, ["nominal"], 200, 1_000_000, "runs/report")
    )
    assert "**the rule does not hold**" in text
    tied = shipped._replace(shipped_seed=2, cells={**cells, (2, "nominal"): _cell(0.96, 0.0)})
    text = "\n".join(
        report_seeds.seed_spread_lines({"hrl": tied}, ["nominal"], 200, 1_000_000, "runs/report")
    )
    assert "`seed-1` (96.0 %); the rule holds (the shipped seed ties with it)." in text
    # an ablation of the same seeds (hrl-now): no rule of its own, hrl's lead per seed
    now_cells = {key: _cell(0.5 if key[1] == "dense" else 0.96, 0.0) for key in cells}
    now = shipped._replace(cells=now_cells)
    text = "\n".join(
        report_seeds.seed_spread_lines(
            {"hrl": shipped, "hrl-now": now}, ["nominal", "dense"], 200, 1_000_000, "runs/report"
        )
    )
    section = text.split("### `hrl-now`")[1]
    assert "The ablation of `hrl`'s seed bundles: the shipped seed is `hrl`'s" in section
    assert "Median seed" not in section and "the rule holds" not in section
    # nominal 90 / 96 / 99 against 96: -6, 0, +3; dense 50 / 70 / 60 against 50: 0, +20, +10
    assert "- `nominal`: mean -1.0 [-6.0, +3.0]; `seed-0` -6.0, `seed-1` +0.0, `seed-2` +3.0" in section
    assert "- `dense`: mean +10.0 [+0.0, +20.0]; `seed-0` +0.0, `seed-1` +20.0, `seed-2` +10.0" in section
    alone = "\n".join(report_seeds.seed_spread_lines({"hrl-now": now}, ["nominal"], 200, 1_000_000, "r"))
    assert "Median seed by nominal success" in alone and "minus" not in alone
    dense = {key: cell for key, cell in cells.items() if key[1] == "dense"}
    none = shipped._replace(shipped_seed=None, shipped_how="none of the seed bundles", cells=dense)
    text = "\n".join(report_seeds.seed_spread_lines({"hrl": none}, ["dense"], 200, 1_000_000, "runs/report"))
    assert "Shipped bundle `pretrained/hrl-v0`: none of the seed bundles." in text and "n/a" in text
    assert report_seeds.seed_spread_lines({}, ["nominal"], 200, 1_000_000, "runs/report") == []


# ============================================================================ end to end


@pytest.mark.slow
def test_report_with_seed_bundles_writes_the_section_and_reuses_its_cache(
    seeds: Path, tmp_path: Path
) -> None:
    args = ["--agents", "gap-acceptance", "--scenarios", "nominal", "--episodes", "2", "--workers", "1"]
    args += ["--skip-figures", "--falsify-agents", "--readme", str(tmp_path / "README.md")]
    args += ["--cache", str(tmp_path / "cache"), "--doc", str(tmp_path / "results.md")]
    args += ["--seed-bundles", f"hrl={seeds}", "--seed-episodes", "2", "--hrl-bundle", str(seeds / "seed-1")]
    from evaluate.simulators import SECTION_END, SECTION_START

    kept = (
        f"{SECTION_START}\n## highway-env vs SUMO\n\nmade by python -m evaluate.simulators\n{SECTION_END}\n"
    )
    (tmp_path / "results.md").write_text("# Results\n\nstale text\n\n" + kept)
    results = report.main(args)
    assert sorted(results) == [("gap-acceptance", "nominal")]  # the seed cells are not agent cells
    text = (tmp_path / "results.md").read_text()
    assert "stale text" not in text and text.endswith(kept)  # the simulators' section is kept
    assert "## Spread over training seeds" in text and "### `hrl`: 2 training seeds" in text
    assert "`seed-1` (same model files: SHA-256 of every part)" in text
    assert "| | `seed-0` |" in text and "| | `seed-1` (shipped) |" in text
    assert "Median seed by nominal success: `seed-" in text  # untrained: both 50 %, tied
    cell = tmp_path / "cache" / "seeds" / "hrl" / "seed-0" / "nominal" / "metrics.json"
    data = json.loads(cell.read_text())
    assert data["episodes"] == 2 and data["seeds"]["first"] == 1_000_000
    assert data["agent_info"]["model"] == str(seeds / "seed-0")
    summary = json.loads((tmp_path / "cache" / "summary.json").read_text())
    assert set(summary["seed_cells"]) == {"hrl/seed-0/nominal", "hrl/seed-1/nominal"}
    # Second run: every cell, the seed cells too, comes from the cache.
    stamp = cell.stat().st_mtime_ns
    report.main(args)
    assert cell.stat().st_mtime_ns == stamp
    # A directory without seed bundles given explicitly is an error before any episode.
    with pytest.raises(SystemExit):
        report.main([*args[:-6], "--seed-bundles", f"hrl={tmp_path}"])


def test_decision_targets_by_hand() -> None:
    from evaluate.report_targets import decision_targets

    def cell(**metrics: dict) -> dict:
        return {"summary": {"metrics": metrics}}

    def rate(p: float, low: float, high: float) -> dict:
        return {"estimate": p, "ci_low": low, "ci_high": high, "successes": 0, "n": 100}

    results = {
        ("hrl", "nominal"): cell(
            lane_change_success_rate=rate(0.995, 0.98, 1.0),
            collision_rate=rate(0.0, 0.0, 0.01),
            peak_longitudinal_jerk={"estimate": 3.1},
        ),
        ("hrl", "dense"): cell(lane_change_success_rate=rate(0.96, 0.92, 0.98)),
        ("hrl-now", "dense"): cell(lane_change_success_rate=rate(0.80, 0.72, 0.86)),
        ("gap-acceptance", "dense"): cell(lane_change_success_rate=rate(0.93, 0.87, 0.96)),
    }
    seeds = {
        0: cell(lane_change_success_rate=rate(0.99, 0, 1)),
        1: cell(lane_change_success_rate=rate(0.95, 0, 1)),
    }
    lines = decision_targets(results, seeds)
    text = "\n".join(lines)
    assert "- met: `hrl` nominal success >= 99 %: 99.5 %" in text
    assert (
        "- **not met**: every training seed of `hrl` >= 97 % nominal success: lowest `seed-1` 95.0 %" in text
    )
    assert "- met: `hrl` beats `hrl-now` on `dense`" in text
    assert "- **not met**: `hrl` beats `gap-acceptance` on `dense`" in text  # the intervals overlap
    assert (
        "- **not met**: `hrl` nominal mean per-episode peak longitudinal jerk (0.5 s) <= 2.5 m/s^3: 3.10"
        in text
    )


def test_safety_targets_check_the_falsification_budget() -> None:
    from evaluate.report_targets import FALSIFY_TARGET_BUDGET, safety_targets

    def run(evaluations: int, at_fault: int) -> dict:
        return {
            "evaluations": evaluations,
            "at_fault_collisions": at_fault,
            "cases": [],
            "cases_reproduced": 0,
        }

    text = "\n".join(safety_targets({}, {("hrl", "cut-in"): run(1000, 0), ("hrl", "mixed"): run(2000, 30)}))
    budget = f"with the target's budget of {FALSIFY_TARGET_BUDGET}"
    assert f"- **not met**: falsification of `hrl` on `cut-in` {budget}" in text
    assert "- met: falsification of `hrl` on `cut-in`: at-fault collisions found <= 1 %: 0.0 %" in text
    assert (
        f"- met: falsification of `hrl` on `mixed` with the target's budget of {FALSIFY_TARGET_BUDGET}"
        in text
    )
    assert "- **not met**: falsification of `hrl` on `mixed`: at-fault collisions found <= 1 %: 1.5 %" in text


def test_a_sweeps_finished_bundles_are_seed_bundles(tmp_path: Path) -> None:
    sweep = tmp_path / "seeds-sweep"
    rows = []
    for seed, status in ((0, "final"), (1, "final"), (2, "error"), (3, "final")):
        bundle = sweep / "trials" / f"t{seed}" / "run" / "bundle"
        bundle.mkdir(parents=True)
        if seed != 3:  # trial 3's model is a module zip, not a bundle
            (bundle / "manifest.json").write_text("{}")
        rows.append(
            {"trial_id": f"t{seed}", "seed": seed, "param:x": 1, "status": status, "model": str(bundle)}
        )
    with (sweep / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    found = report_seeds.seed_bundles(sweep)
    assert found == {0: sweep / "trials/t0/run/bundle", 1: sweep / "trials/t1/run/bundle"}
    rows[1]["param:x"] = 2  # two configurations: not one configuration over seeds
    with (sweep / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with pytest.raises(ValueError, match="holds 2 configurations"):
        report_seeds.seed_bundles(sweep)


def test_cell_episodes_override_one_agents_cells() -> None:
    """``--cell-episodes``: ``AGENT=N`` sets every cell of the agent, ``AGENT:SCENARIO=N`` one
    (over the agent's every-scenario entry and the hrl options); bad entries name the problem."""
    overrides = report.parse_cell_episodes(["hrl-now=200", "gap-acceptance:dense=300", "hrl:dense=50"])
    assert overrides == {("hrl-now", None): 200, ("gap-acceptance", "dense"): 300, ("hrl", "dense"): 50}

    def episodes(agent: str, scenario: str) -> int:
        return report.cell_episodes(agent, scenario, 100, 500, 200, overrides)

    assert episodes("hrl-now", "nominal") == episodes("hrl-now", "dense") == 200
    assert episodes("gap-acceptance", "dense") == 300 and episodes("gap-acceptance", "nominal") == 100
    assert episodes("hrl", "nominal") == 500 and episodes("hrl", "cut-in") == 200
    assert episodes("hrl", "dense") == 50 and episodes("td3", "dense") == 100
    assert report.cell_episodes("hrl-now", "dense", 100, 500, 200, {}) == 100
    for entry, match in (
        ("hrl-now", "expected AGENT=N"),
        ("robot=5", "unknown agent 'robot'"),
        ("hrl:rush-hour=5", "unknown scenario 'rush-hour'"),
        ("hrl=0", "episodes must be an int >= 1, got '0'"),
        ("hrl=1.5", "episodes must be an int >= 1"),
    ):
        with pytest.raises(ValueError, match=match):
            report.parse_cell_episodes([entry])
    with pytest.raises(ValueError, match="given twice"):
        report.parse_cell_episodes(["hrl-now=5", "hrl-now=6"])
    with pytest.raises(SystemExit):
        report.main(["--cell-episodes", "hrl-now=0"])


def test_the_document_names_paths_inside_the_checkout_relative_to_it(tmp_path: Path) -> None:
    """``checkout_relative``: a model path under the checkout reads the same from any clone; a path
    elsewhere, and a prefix that only looks alike, are kept."""
    from evaluate.report_document import checkout_relative

    root = tmp_path / "clone"
    root.mkdir()
    text = (
        f"- `hrl`: `{root}/highway_lc_hrl/pretrained/hrl-v0`; logs under '{root}/runs/x'; "
        f"`/opt/models/a.zip`; `{root}-other/b.zip`"
    )
    assert checkout_relative(text, root) == (
        "- `hrl`: `highway_lc_hrl/pretrained/hrl-v0`; logs under 'runs/x'; `/opt/models/a.zip`; "
        f"`{root}-other/b.zip`"
    )


def test_a_cached_cell_is_reused_from_another_checkout_of_the_same_model(tmp_path: Path) -> None:
    """The cache names a model by its checksum: the same cell made from another path (a clone, a
    worktree) is reused; another checksum, another env config or a model named only by its path
    is not."""
    from evaluate.report_cells import cached_cell

    made = {
        "agent": "hrl",
        "env_config": {"duration": 40.0},
        "agent_info": {
            "model": "/work/a/highway_lc_hrl/pretrained/hrl-v0",
            "sha256": "abc",
            "keep_budget": 5.0,
        },
        "source_sha256": "src",
    }
    (tmp_path / "metrics.json").write_text(json.dumps(made))
    (tmp_path / "episodes.csv").write_text("seed\n")
    elsewhere = {
        **made,
        "agent_info": {**made["agent_info"], "model": "/tmp/ci/highway_lc_hrl/pretrained/hrl-v0"},
    }
    assert cached_cell(tmp_path, elsewhere) == elsewhere  # reused, with this checkout's path
    assert (
        cached_cell(tmp_path, {**elsewhere, "agent_info": {**elsewhere["agent_info"], "sha256": "abd"}})
        is None
    )
    assert (
        cached_cell(tmp_path, {**elsewhere, "agent_info": {**elsewhere["agent_info"], "keep_budget": None}})
        is None
    )
    assert cached_cell(tmp_path, {**elsewhere, "env_config": {"duration": 30.0}}) is None
    assert cached_cell(tmp_path, {**elsewhere, "source_sha256": "other"}) is None
    unnamed = {**made, "agent_info": {"model": "/work/a/model.zip"}}
    (tmp_path / "metrics.json").write_text(json.dumps(unnamed))
    assert cached_cell(tmp_path, unnamed) == unnamed
    assert cached_cell(tmp_path, {**unnamed, "agent_info": {"model": "/work/b/model.zip"}}) is None
