"""Decision-layer training throughput: one training env against two, side by side in one run.

The decision stage is the pipeline's longest (120,000 decisions in the fast preset, each up to ten
control steps of ``lane-change-v0`` under the frozen modules). Its cost is the env, not the DQN's
updates, so on a machine with a free core a second training env (``SubprocVecEnv``) pays. SB3
applies ``gradient_steps`` per vectorised step: ``n_envs: 2`` with ``gradient_steps: 2`` keeps the
preset's updates per decision (one every ``train_freq`` = 4 decisions), its epsilon schedule (in
decisions) and its target-network period (in decisions). What it changes is that two episodes run
interleaved; the learning parity is measured in the README (Speed).

Each repeat trains ``--decisions`` decisions of the fast preset's decision stage over the shipped
bundle's modules, once per setting, interleaved; the median wall time is kept (the set-up, module
loading and subprocess start included, as a user sees it) and SB3's own decisions per second of the
learning loop. Read the ratios: the machine is shared and noisy.

Run from the repo root::

    OMP_NUM_THREADS=1 python -m benchmarks.decision_training --decisions 4000 --repeats 2
"""

from __future__ import annotations

import argparse
import csv
import statistics
import tempfile
import time
from pathlib import Path

from highway_lc_hrl.files import pretrained_path
from train.common import TrainArgs
from train.decision import train_decision

#: name -> preset overrides of the decision stage.
SETTINGS: dict[str, dict[str, int]] = {
    "n_envs 1 (the preset before)": {"decision.n_envs": 1, "decision.algo.gradient_steps": 1},
    "n_envs 2, gradient_steps 2 (the preset)": {"decision.n_envs": 2, "decision.algo.gradient_steps": 2},
}


def _run(overrides: dict[str, int], decisions: int, bundle: Path, out: Path) -> tuple[float, float]:
    """(wall seconds, SB3's last logged decisions per second) of one decision-stage run."""
    start = time.perf_counter()
    train_decision(
        TrainArgs(seed=0, total_timesteps=decisions, out=str(out), verbose=0, overrides=dict(overrides)),
        str(bundle / "car_following.zip"),
        str(bundle / "gap_adjustment.zip"),
    )
    wall = time.perf_counter() - start
    with (out / "logs" / "progress.csv").open() as f:
        rows = list(csv.DictReader(f))
    return wall, float(rows[-1]["time/fps"]) if rows else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--bundle", type=Path, default=pretrained_path("hrl-v0"), help="bundle whose modules are frozen"
    )
    parser.add_argument("--decisions", type=int, default=4000, help="decisions per run")
    parser.add_argument("--repeats", type=int, default=2)
    ns = parser.parse_args()
    walls: dict[str, list[float]] = {name: [] for name in SETTINGS}
    rates: dict[str, list[float]] = {name: [] for name in SETTINGS}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(ns.repeats):
            for k, (name, overrides) in enumerate(SETTINGS.items()):
                wall, fps = _run(overrides, ns.decisions, ns.bundle, Path(tmp) / f"{repeat}-{k}")
                walls[name].append(wall)
                rates[name].append(fps)
    base = next(iter(SETTINGS))
    print(f"| setting | wall [s] per {ns.decisions} decisions | decisions/s (SB3) | wall ratio |")
    print("|---|---|---|---|")
    for name in SETTINGS:
        wall, rate = statistics.median(walls[name]), statistics.median(rates[name])
        ratio = statistics.median(walls[base]) / wall
        print(f"| {name} | {wall:.1f} | {rate:.0f} | {ratio:.2f}x |")


if __name__ == "__main__":
    main()
