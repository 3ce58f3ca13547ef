"""The sweep's cluster path on one machine: a Ray head started with ``ray start``, a one-trial
spec run with ``--address``, the head stopped.

What the README's two-machine recipe does, on this machine only, with a tiny budget (a
car-following trial of 300 steps, one evaluation episode); it checks that the trial finished and
that the sweep's driver ran on that cluster (its log is in the head's temp dir), not on a new
local Ray. Kept out of ``make test`` for its cost (about 40 s on 2 cores, most of it Ray's start)::

    OMP_NUM_THREADS=1 python -m benchmarks.ray_cluster_check
"""

from __future__ import annotations

import contextlib
import csv
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
SPEC = {
    "name": "cluster",
    "target": "car_following",
    "seeds": [0],
    "total_timesteps": 300,
    "report_every": 500,
    "eval_episodes": 1,
    "max_concurrent_trials": 1,
    "space": {"car_following.algo.learning_starts": {"grid": [100]}},
}


def _stop_head(head: subprocess.Popen, temp: Path) -> None:
    """Stop a ``ray start --head --block`` and its cluster's processes only: SIGINT (the command
    then stops what it started), then its session's process group, then whatever still names the
    cluster's temp dir."""
    head.send_signal(signal.SIGINT)
    try:
        head.wait(timeout=30)
    except subprocess.TimeoutExpired:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(head.pid, sig)  # start_new_session: the group is the head's own
            with contextlib.suppress(subprocess.TimeoutExpired):
                head.wait(timeout=15)
                break
    subprocess.run(["pkill", "-9", "-f", str(temp)], check=False)


def main() -> int:
    """Run the check; prints what it found and returns 0 when the trial ran on the cluster."""
    ray_cli = Path(sys.executable).with_name("ray")
    if not ray_cli.is_file():
        print("ray's command line is missing: pip install -e '.[sweep]'", file=sys.stderr)
        return 2
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    temp = Path(f"/tmp/rt-{os.getpid()}-{port}")  # short: Ray's socket paths are length-limited
    work = Path(tempfile.mkdtemp(prefix="ray-cluster-check-"))
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    head_command = [str(ray_cli), "start", "--head", f"--port={port}", "--num-cpus=1"]
    head_command += ["--include-dashboard=false", "--disable-usage-stats", "--block", f"--temp-dir={temp}"]
    start = time.perf_counter()
    log = (work / "head.log").open("w")  # a file, not a pipe: a full pipe would block the head
    head = subprocess.Popen(
        head_command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
    )
    try:
        status = [str(ray_cli), "status", f"--address=127.0.0.1:{port}"]
        deadline = time.monotonic() + 120
        while subprocess.run(status, env=env, capture_output=True, timeout=60).returncode != 0:
            if time.monotonic() > deadline or head.poll() is not None:
                print((work / "head.log").read_text()[-2000:], file=sys.stderr)
                return 1
            time.sleep(1)
        print(f"head up at 127.0.0.1:{port} after {time.perf_counter() - start:.1f} s")
        spec = work / "cluster.yml"
        spec.write_text(yaml.safe_dump(SPEC))
        out = work / "sweeps"
        command = [sys.executable, "-m", "train.sweep", str(spec), "--out", str(out)]
        command += ["--address", f"127.0.0.1:{port}"]
        result = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
        if result.returncode != 0:
            print(result.stderr[-2000:], file=sys.stderr)
            return 1
        with (out / "cluster" / "results.csv").open() as f:
            rows = [(r["seed"], r["status"]) for r in csv.DictReader(f)]
        drivers = list(temp.glob("session_*/logs/python-core-driver-*"))
        ok = rows == [("0", "final")] and bool(drivers)
        print(
            f"trials {rows}; driver logs on the cluster: {len(drivers)}; {time.perf_counter() - start:.1f} s"
        )
        return 0 if ok else 1
    finally:
        _stop_head(head, temp)
        log.close()
        shutil.rmtree(temp, ignore_errors=True)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
