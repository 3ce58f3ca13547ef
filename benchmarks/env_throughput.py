"""Env throughput: our lane-change env against the same scenario on highway-env's stock classes.

Three variants, each stepped with the same scripted acceleration sequence for the same seeds:

- ``ours``: ``car-following-v0`` as shipped (``FastRoad``, ``LaneKeepingIDMVehicle``,
  ``LaneChangeObservation``).
- ``stock``: the same env class and scenario built from highway-env's ``Road``,
  ``IDMVehicle(enable_lane_change=False)`` and the pandas-based ``KinematicObservation``.
- ``highway-fast``: highway-env's ``highway-fast-v0`` with the same lanes, vehicle count and
  frequencies and a continuous longitudinal action.

Run from the repo root::

    python -m benchmarks.env_throughput --vehicles 10 30 100 --steps 2000

Times are wall-clock per env step, measured side by side in one process (repeats interleaved, the
median kept), and the ratios are what to compare: the machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from highway_env.envs.common.observation import KinematicObservation

import highway_lc_hrl  # noqa: F401  (registers the envs)
from benchmarks.timing import seconds_per_step
from highway_lc_hrl.envs import CarFollowingEnv


@dataclass
class Args:
    vehicles: list[int] = field(default_factory=lambda: [10, 30, 100])
    steps: int = 2000
    repeats: int = 3
    seed: int = 0


class StockCarFollowingEnv(CarFollowingEnv):
    """Our scenario on highway-env's stock Road, IDMVehicle and KinematicObservation."""

    def define_spaces(self) -> None:
        super().define_spaces()
        self.observation_type = KinematicObservation(self, vehicles_count=5)  # type: ignore[assignment]
        self.observation_space = self.observation_type.space()


def make(variant: str, vehicles: int) -> gym.Env:
    if variant == "ours":
        return CarFollowingEnv(config={"vehicles_count": vehicles})
    if variant == "stock":
        return StockCarFollowingEnv(
            config={
                "vehicles_count": vehicles,
                "fast_simulation": False,
                "other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle",
            }
        )
    if variant == "highway-fast":
        return gym.make(
            "highway-fast-v0",
            config={
                "lanes_count": 2,
                "vehicles_count": vehicles,
                "simulation_frequency": 10,
                "policy_frequency": 10,
                "duration": 10_000,
                "action": {"type": "ContinuousAction", "lateral": False, "longitudinal": True},
            },
        ).unwrapped
    raise ValueError(variant)


def time_variant(variant: str, vehicles: int, steps: int, seed: int) -> float:
    """Seconds per env step over ``steps`` steps (episodes reset as they end)."""
    actions = [np.array([0.3 * np.sin(0.05 * i)], dtype=np.float32) for i in range(steps)]
    return seconds_per_step(make(variant, vehicles), actions, seed)


def main(args: Args) -> list[dict[str, Any]]:
    rows = []
    variants = ("ours", "stock", "highway-fast")
    for vehicles in args.vehicles:
        samples: dict[str, list[float]] = {v: [] for v in variants}
        for r in range(args.repeats):
            for variant in variants:  # interleaved: each variant sees the same machine load
                samples[variant].append(time_variant(variant, vehicles, args.steps, args.seed + 1000 * r))
        med = {v: statistics.median(s) for v, s in samples.items()}
        rows.append({"vehicles": vehicles, **med})
    base = rows[0]["ours"]
    print(
        "| vehicles | ours [ms/step] | stock [ms/step] | highway-fast-v0 [ms/step] | stock / ours | "
        f"highway-fast / ours | ours / ours@{rows[0]['vehicles']} |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        print(
            f"| {row['vehicles']} | {row['ours'] * 1e3:.3f} | {row['stock'] * 1e3:.3f} | "
            f"{row['highway-fast'] * 1e3:.3f} | {row['stock'] / row['ours']:.1f}x | "
            f"{row['highway-fast'] / row['ours']:.1f}x | {row['ours'] / base:.2f}x |"
        )
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--vehicles", type=int, nargs="+", default=[10, 30, 100])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    ns = parser.parse_args()
    main(Args(vehicles=ns.vehicles, steps=ns.steps, repeats=ns.repeats, seed=ns.seed))
