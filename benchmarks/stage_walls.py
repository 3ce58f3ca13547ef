"""Wall time of two short training stages, to compare two checkouts.

The decision stage (``train.decision.train_decision``, the fast preset with its two envs, over the
shipped bundle's frozen modules) for ``--decisions`` decisions, then the car-following stage
(``train.longitudinal.train_module``) for ``--steps`` learner steps, seed 0, set-up included (and
SB3's own decisions per second of the decision stage's learning loop, without it). A
change meant to make training cheaper without changing what is learned is measured by running this
file from the two checkouts alternately, with the same interpreter, and comparing the medians::

    git worktree add /tmp/base <commit>
    for i in 1 2; do
      for tree in /tmp/base .; do (cd $tree && PYTHONPATH=$tree OMP_NUM_THREADS=1 \\
        python -m benchmarks.stage_walls --decisions 3000 --steps 4000); done
    done

(the file must exist in both checkouts: copy it into the older one). Read the ratios: the machine
is shared and noisy.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import torch as th

from highway_lc_hrl.files import pretrained_path
from train.common import TrainArgs
from train.decision import train_decision
from train.longitudinal import train_module


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--decisions", type=int, default=3000, help="decisions of the decision stage")
    parser.add_argument("--steps", type=int, default=4000, help="learner steps of the car-following stage")
    ns = parser.parse_args()
    th.set_num_threads(1)
    bundle = pretrained_path("hrl-v0")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        train_decision(
            TrainArgs(seed=0, total_timesteps=ns.decisions, out=str(Path(tmp) / "decision"), verbose=0),
            str(bundle / "car_following.zip"),
            str(bundle / "gap_adjustment.zip"),
        )
        decision = time.perf_counter() - start
        with (Path(tmp) / "decision" / "logs" / "progress.csv").open() as f:
            rows = list(csv.DictReader(f))
        rate = float(rows[-1]["time/fps"]) if rows else float("nan")
        start = time.perf_counter()
        train_module(
            "car_following",
            TrainArgs(seed=0, total_timesteps=ns.steps, out=str(Path(tmp) / "car_following"), verbose=0),
        )
        car_following = time.perf_counter() - start
    print(
        f"decision: {decision:.1f} s for {ns.decisions} decisions ({rate:.0f} decisions/s in SB3's loop)  "
        f"car_following: {car_following:.1f} s for {ns.steps} steps"
    )


if __name__ == "__main__":
    main()
