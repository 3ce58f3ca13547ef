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


@pytest.mark.slow
def test_the_same_spec_runs_on_a_cluster_started_with_ray_start(tmp_path: Path) -> None:
    """The cluster path: ``ray start --head`` (as the README shows), then ``--address``."""
    import shutil
    import socket

    ray_cli = Path(sys.executable).with_name("ray")
    assert ray_cli.is_file(), "ray's command line comes with the sweep extra"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    temp = Path(f"/tmp/rt-{os.getpid()}-{port}")  # short: Ray's socket paths are length-limited
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    head_command = [str(ray_cli), "start", "--head", f"--port={port}", "--num-cpus=1"]
    head_command += ["--include-dashboard=false", "--disable-usage-stats", "--block", f"--temp-dir={temp}"]
    # --block: the head stops its processes when this command gets SIGINT (no machine-wide `ray stop`)
    log = (tmp_path / "head.log").open("w")  # a file, not a pipe: a full pipe would block the head
    head = subprocess.Popen(
        head_command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
    )
    try:
        status = [str(ray_cli), "status", f"--address=127.0.0.1:{port}"]
        deadline = time.monotonic() + 120
        while subprocess.run(status, env=env, capture_output=True, timeout=60).returncode != 0:
            assert time.monotonic() < deadline and head.poll() is None, (tmp_path / "head.log").read_text()[
                -2000:
            ]
            time.sleep(1)
        spec = tmp_path / "cluster.yml"
        spec.write_text(yaml.safe_dump({**TINY, "name": "cluster", "seeds": [0]}))
        out = tmp_path / "sweeps"
        command = [
            sys.executable,
            "-m",
            "train.sweep",
            str(spec),
            "--out",
            str(out),
            "--address",
            f"127.0.0.1:{port}",
        ]
        result = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr[-2000:]
        with (out / "cluster" / "results.csv").open() as f:
            rows = list(csv.DictReader(f))
        assert [(r["seed"], r["status"]) for r in rows] == [("0", "final")]
        # the sweep's driver ran on that cluster (its logs are in the head's temp dir), not on a new local Ray
        assert list(temp.glob("session_*/logs/python-core-driver-*")), sorted(temp.glob("session_*/logs/*"))[
            :20
        ]
    finally:
        head.send_signal(signal.SIGINT)
        try:
            head.wait(timeout=120)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)  # its own session: only the head's processes
            head.wait(timeout=60)
            raise
        finally:
            log.close()
            shutil.rmtree(temp, ignore_errors=True)
