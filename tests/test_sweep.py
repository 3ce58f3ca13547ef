"""train.sweep: spec checks, the results table, and a tiny local sweep interrupted and resumed."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from train.sweep import write_results
from train.sweep_spec import SweepSpec, load_spec

REPO = Path(__file__).resolve().parents[1]
TINY = {
    "name": "tiny",
    "target": "car_following",
    "seeds": [0, 1],
    "total_timesteps": 300,
    "report_every": 500,
    "eval_episodes": 1,
    "max_concurrent_trials": 1,
    "space": {"car_following.algo.learning_starts": {"grid": [100]}},
}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"seed": [0]}, r"unknown keys \['seed'\]; allowed: name, target"),
        ({"target": "everything"}, r"'target' must be one of \('car_following'"),
        ({"seeds": []}, "'seeds' must be a non-empty list"),
        ({"seeds": [0, 0]}, "repeats a seed"),
        ({"space": {"car_following.algo.learning_rate": {"normal": [0, 1]}}}, "must be one of {grid"),
        ({"space": {"car_following.alg.learning_rate": {"grid": [1e-3]}}}, "unknown stage key 'alg'"),
        ({"space": {"decision.algo.learning_rate": {"grid": [1e-3]}}}, "not in a stage the target"),
        ({"space": {"car_following.algo.learning_rate": {"loguniform": [1e-3, 1e-4]}}}, "0 < lo < hi"),
        ({"space": {"car_following.algo.learning_rate": {"uniform": [0.1, 1]}}}, "the grid searcher takes"),
        ({"searcher": "optuna"}, "the 'optuna' searcher takes one seed"),
        ({"scheduler": {"type": "hyperband"}}, "'scheduler' must be null or"),
        ({"scheduler": {"type": "asha", "grace": 1}}, r"scheduler keys \['grace'\] unknown"),
        ({"target": "decision", "space": {}}, "needs 'modules_from'"),
        ({"target": "decision", "space": {}, "modules_from": "b/seed-{sed}"}, "the placeholder {seed} only"),
        ({"target": "decision", "space": {}, "modules_from": 3}, "'modules_from' must be a bundle"),
        ({"total_timesteps": 0}, "'total_timesteps' must be an int >= 1"),
    ],
)
def test_bad_specs_are_refused_by_name(change: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_spec({**TINY, **change})


def test_shipped_specs_load() -> None:
    specs = sorted((REPO / "train" / "sweeps").glob("*.yml"))
    assert {p.stem for p in specs} >= {"seeds", "paper", "gap_adjustment_lr"}
    for path in specs:
        spec = load_spec(path)
        assert spec.name == path.stem
    assert len(load_spec(REPO / "train" / "sweeps" / "seeds.yml").seeds) == 5


def test_results_table_gives_the_spread_over_seeds(tmp_path: Path) -> None:
    spec = SweepSpec(name="t", target="car_following", seeds=(0, 1, 2))
    rows = [
        {
            "trial_id": f"t{s}",
            "seed": s,
            "param:x": x,
            "status": "final",
            "success_rate": r,
            "collision_rate": 0.0,
            "episode_return": 10.0 * s,
            "episodes": 5,
            "seconds": 1.0,
            "model": "m",
        }
        for s, x, r in [(0, 1, 0.5), (1, 1, 1.0), (2, 1, 0.9), (0, 2, 0.2)]
    ] + [{"trial_id": "e", "seed": 1, "param:x": 2, "status": "error"}]
    path = write_results(tmp_path, spec, rows)
    with path.open() as f:
        table = list(csv.DictReader(f))
    assert [r["trial_id"] for r in table] == ["t0", "t1", "t2", "t0", "e"]
    md = (tmp_path / "results.md").read_text()
    # x = 1: success 0.5, 1.0, 0.9 -> mean 0.8, std 0.2646, min 0.5, max 1; x = 2: one final seed
    assert '| `{"x": 1}` | 3 | 0.8 | 0.2646 | 0.5 | 1 |' in md
    assert '| `{"x": 2}` | 1 | 0.2 | 0 | 0.2 | 0.2 |' in md
    assert "## Wall time" not in md
    # with the sweep's wall time: against the trials' summed times (4 final trials of 1 s)
    write_results(tmp_path, spec, rows, wall_seconds=2.0)
    assert "the trials' times sum to 4 s; wall / sum = 0.50" in (tmp_path / "results.md").read_text()


def test_a_decision_trial_trains_over_the_bundle_of_its_own_seed(tmp_path: Path) -> None:
    """``modules_from: .../seed-{seed}/bundle``: the trial of seed 1 takes seed 1's modules (seed 0's
    would be refused: trained with another seed), untouched, and writes the pipeline's bundle."""
    import torch as th

    from highway_lc_hrl.hierarchy import HierarchicalAgent
    from train.common import TrainArgs
    from train.pipeline import run_pipeline
    from train.sweep import run_trial

    tiny = {"decision.n_envs": 1, "car_following.algo.learning_starts": 20}
    tiny["gap_adjustment.algo.learning_starts"] = 20
    for seed in (0, 1):
        out = str(tmp_path / f"seed-{seed}")
        run_pipeline(TrainArgs(seed=seed, total_timesteps=40, out=out, verbose=0, overrides=tiny))
    spec = {
        "name": "decision-tiny",
        "target": "decision",
        "seeds": [1],
        "total_timesteps": 40,
        "report_every": 20,
        "eval_episodes": 1,
        "modules_from": str(tmp_path / "seed-{seed}" / "bundle"),
    }
    reports: list[dict] = []
    trial = tmp_path / "trial"
    final = run_trial({"spec": spec, "seed": 1, "params": {"decision.n_envs": 1}}, reports.append, trial)
    assert final["final"] is True and reports[-1] is final and 0.0 <= final["success_rate"] <= 1.0
    assert Path(final["model"]) == trial / "run" / "bundle"
    agent = HierarchicalAgent.load(final["model"])
    source = HierarchicalAgent.load(tmp_path / "seed-1" / "bundle")
    for stage in ("car_following", "gap_adjustment"):
        ours = getattr(agent, f"{stage}_model").policy.state_dict()
        theirs = getattr(source, f"{stage}_model").policy.state_dict()
        assert all(th.equal(ours[k], theirs[k]) for k in ours)
    assert agent.metadata["seed"] == 1
    assert agent.metadata["modules_from"]["bundle"] == str(tmp_path / "seed-1" / "bundle")
    assert f"--modules-from {tmp_path / 'seed-1' / 'bundle'}" in agent.metadata["command"]
    assert json.loads((trial / "final.json").read_text())["model"] == final["model"]


@pytest.mark.slow
def test_a_sweep_interrupted_after_its_first_trial_resumes_with_the_second_only(tmp_path: Path) -> None:
    spec = tmp_path / "tiny.yml"
    spec.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "sweeps"
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    command = [sys.executable, "-m", "train.sweep", str(spec), "--out", str(out)]
    process = subprocess.Popen(command, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    trials = out / "tiny" / "trials"
    deadline = time.monotonic() + 300
    while not list(trials.glob("*/final.json")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.1)
    finals = list(trials.glob("*/final.json"))
    assert len(finals) == 1, process.stderr.read().decode()[-2000:] if process.poll() is not None else finals
    process.send_signal(signal.SIGINT)
    process.wait(timeout=120)
    # the first trial's model: whether Tune had recorded the trial as finished before the signal
    # (then it is not run again) or not (then it restarts and reuses its finished stage), it is
    # not trained again
    first = finals[0].parent / "run" / "model.zip"
    stamp = first.stat().st_mtime_ns
    assert not (out / "tiny" / "results.csv").exists() or len(list(trials.glob("*/final.json"))) == 1

    subprocess.run([*command, "--resume"], cwd=REPO, env=env, check=True, capture_output=True, timeout=300)
    assert first.stat().st_mtime_ns == stamp  # the finished trial's training was not run again
    with (out / "tiny" / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted(int(r["seed"]) for r in rows) == [0, 1]
    assert all(
        r["status"] == "final" and r["param:car_following.algo.learning_starts"] == "100" for r in rows
    )
    for row in rows:
        assert 0.0 <= float(row["success_rate"]) <= 1.0 and Path(row["model"]).is_file()
        run = json.loads((Path(row["model"]).parent / "run.json").read_text())
        assert run["hyperparameters"]["learning_starts"] == 100 and run["args"]["seed"] == int(row["seed"])
    assert "## Over seeds" in (out / "tiny" / "results.md").read_text()
