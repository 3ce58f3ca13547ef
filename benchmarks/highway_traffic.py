"""Env throughput on highway-env's highway: MOBIL traffic on our FastRoad against highway-env's Road.

Three variants, each stepped with the same decisions and accelerations for the same seeds:

- ``ours``: ``highway-lane-change-v0`` as shipped (``FastRoad``: per-lane neighbour index, the
  collision broad phase, and highway-env's ``IDMVehicle`` acted and stepped by
  :mod:`highway_lc_hrl.vehicle.idm_twins`).
- ``stock-road``: the same env with ``fast_simulation: False`` (highway-env's ``Road``; every
  vehicle runs its own numpy methods). The trajectories are the same (``tests/test_idm_twins.py``).
- ``highway-fast``: highway-env's ``highway-fast-v0`` at the same 10 Hz simulation and policy
  frequencies, its own ego and meta-actions (idle), for scale.

Run from the repo root::

    python -m benchmarks.highway_traffic --steps 600 --repeats 3

Times are wall-clock per env step, repeats interleaved in one process, medians kept; compare the
ratios (the machine is shared and noisy).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

import highway_lc_hrl  # noqa: F401  (registers the envs)

VARIANTS = ("ours", "stock-road", "highway-fast")


def make(variant: str) -> gym.Env:
    """The env of a variant."""
    if variant == "ours":
        return gym.make("highway_lc_hrl:highway-lane-change-v0")
    if variant == "stock-road":
        return gym.make("highway_lc_hrl:highway-lane-change-v0", config={"fast_simulation": False})
    if variant == "highway-fast":
        return gym.make("highway-fast-v0", config={"simulation_frequency": 10, "policy_frequency": 10})
    raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")


def time_variant(variant: str, steps: int, seed: int) -> float:
    """Seconds per env step over ``steps`` steps (episodes reset as they end)."""
    env = make(variant)
    env.reset(seed=seed)
    episode = 0
    start = time.perf_counter()
    for i in range(steps):
        if variant == "highway-fast":
            action: Any = 1  # IDLE
        else:
            decision = (0, 2, 0, 5)[(i // 40) % 4]
            action = {"decision": decision, "acceleration": np.array([0.3 * np.sin(0.05 * i)], np.float32)}
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
    elapsed = time.perf_counter() - start
    env.close()
    return elapsed / steps


def main(steps: int, repeats: int, seed: int) -> dict[str, float]:
    samples: dict[str, list[float]] = {v: [] for v in VARIANTS}
    for r in range(repeats):
        for variant in VARIANTS:  # interleaved: each variant sees the same machine load
            samples[variant].append(time_variant(variant, steps, seed + 1000 * r))
    med = {v: statistics.median(s) for v, s in samples.items()}
    print(
        "| ours [ms/step] | stock-road [ms/step] | highway-fast-v0 [ms/step] "
        "| stock-road / ours | highway-fast / ours |"
    )
    print("|---:|---:|---:|---:|---:|")
    print(
        f"| {med['ours'] * 1e3:.2f} | {med['stock-road'] * 1e3:.2f} | {med['highway-fast'] * 1e3:.2f} | "
        f"{med['stock-road'] / med['ours']:.2f}x | {med['highway-fast'] / med['ours']:.2f}x |"
    )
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
