"""Env throughput on highway-env's highway: MOBIL traffic on our FastRoad against highway-env's Road.

Two variants, stepped with the same decisions and accelerations for the same seeds (episodes reset
as they end, so the same resets are timed in both):

- ``ours``: ``highway-lane-change-v0`` as shipped (``FastRoad``: per-lane neighbour index, the
  collision broad phase, and highway-env's ``IDMVehicle`` acted and stepped by
  :mod:`highway_lc_hrl.vehicle.idm_twins`).
- ``stock-road``: the same env with ``fast_simulation: False`` (highway-env's ``Road``; every
  vehicle runs its own numpy methods). The trajectories are the same (``tests/test_idm_twins.py``).

(``benchmarks/env_throughput.py`` compares with ``highway-fast-v0`` itself.)

Run from the repo root::

    python -m benchmarks.highway_traffic --steps 600 --repeats 3

Times are wall-clock per env step, repeats interleaved in one process, medians kept; compare the
ratios (the machine is shared and noisy).
"""

from __future__ import annotations

import argparse
import statistics

import gymnasium as gym
import numpy as np

import highway_lc_hrl  # noqa: F401  (registers the envs)
from benchmarks.timing import seconds_per_step

VARIANTS = ("ours", "stock-road")


def make(variant: str) -> gym.Env:
    """The env of a variant."""
    if variant == "ours":
        return gym.make("highway_lc_hrl:highway-lane-change-v0")
    if variant == "stock-road":
        return gym.make("highway_lc_hrl:highway-lane-change-v0", config={"fast_simulation": False})
    raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")


def time_variant(variant: str, steps: int, seed: int) -> float:
    """Seconds per env step over ``steps`` steps (episodes reset as they end)."""
    actions = [
        {
            "decision": (0, 2, 0, 5)[(i // 40) % 4],
            "acceleration": np.array([0.3 * np.sin(0.05 * i)], np.float32),
        }
        for i in range(steps)
    ]
    return seconds_per_step(make(variant), actions, seed)


def main(steps: int, repeats: int, seed: int) -> dict[str, float]:
    samples: dict[str, list[float]] = {v: [] for v in VARIANTS}
    for r in range(repeats):
        for variant in VARIANTS:  # interleaved: each variant sees the same machine load
            samples[variant].append(time_variant(variant, steps, seed + 1000 * r))
    med = {v: statistics.median(s) for v, s in samples.items()}
    print("| ours [ms/step] | stock-road [ms/step] | stock-road / ours |")
    print("|---:|---:|---:|")
    ours, stock = med["ours"], med["stock-road"]
    print(f"| {ours * 1e3:.2f} | {stock * 1e3:.2f} | {stock / ours:.2f}x |")
    return med


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=3_000_000)
    ns = parser.parse_args()
    main(ns.steps, ns.repeats, ns.seed)
