"""Cost of one control step of the decision layer's training env, to compare two checkouts.

``lane-change-decision-v0`` over the shipped bundle's frozen modules, random decisions, the same
seeds every run; printed: microseconds per control step at the paper's traffic and at the fast
preset's densest training profile (16 vehicles, 0.7-1.6 s headways, 15-50 m gaps). A code change
that must not change behaviour (an exact speed-up) is measured by running this file from the two
checkouts alternately, with the same interpreter, and comparing the medians::

    git worktree add /tmp/base <commit>
    for i in 1 2 3; do
      for tree in /tmp/base .; do (cd $tree && PYTHONPATH=$tree OMP_NUM_THREADS=1 \\
        python -m benchmarks.control_step --decisions 400); done
    done

(the file must exist in both checkouts: copy it into the older one). Read the ratios: the machine
is shared and noisy.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch as th

from highway_lc_hrl.algos.quadratic_q import QuadraticQ
from highway_lc_hrl.files import pretrained_path
from highway_lc_hrl.hierarchy import LaneChangeDecisionEnv, LongitudinalModule

#: name -> env config: the paper's traffic, and the fast preset's densest training profile.
PROFILES: dict[str, dict[str, Any]] = {
    "paper traffic": {},
    "dense profile": {
        "vehicles_count": 16,
        "traffic_headway_range": [0.7, 1.6],
        "gap_length_range": [15.0, 50.0],
    },
}


def control_step_us(config: dict[str, Any], decisions: int, modules: tuple[Any, Any], seed: int = 0) -> float:
    """Microseconds per control step over ``decisions`` random decisions."""
    env = LaneChangeDecisionEnv(
        config=config, car_following_policy=modules[0], gap_adjustment_policy=modules[1]
    )
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    steps = 0
    start = time.perf_counter()
    for _ in range(decisions):
        _, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))  # type: ignore[attr-defined]
        steps += int(info["macro_steps"])
        if terminated or truncated:
            env.reset(seed=int(rng.integers(1 << 30)))
    return (time.perf_counter() - start) / steps * 1e6


def shipped_modules() -> tuple[LongitudinalModule, LongitudinalModule]:
    """The shipped bundle's frozen car-following and gap-adjustment modules, on the CPU."""
    bundle = pretrained_path("hrl-v0")
    return (
        LongitudinalModule(QuadraticQ.load(bundle / "car_following.zip", device="cpu")),
        LongitudinalModule(QuadraticQ.load(bundle / "gap_adjustment.zip", device="cpu")),
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--decisions", type=int, default=400, help="decisions per profile")
    ns = parser.parse_args()
    th.set_num_threads(1)
    modules = shipped_modules()
    print(
        "  ".join(
            f"{name}: {control_step_us(cfg, ns.decisions, modules):.0f} us" for name, cfg in PROFILES.items()
        )
    )


if __name__ == "__main__":
    main()
