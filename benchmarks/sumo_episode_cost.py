"""The cost of an episode in SUMO against the same episode in highway-env, side by side.

    OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.sumo_episode_cost --episodes 20 --repeats 3

The shipped ``hrl`` agent drives episode i (seed 1000000 + i) in ``lane-change-v0`` and then in
``sumo-lane-change-v0`` (SUMO's IDM, lane keeping), both in this process, repeats interleaved; it
prints the seconds per episode of each and their ratio (medians over the repeats). Read the ratio:
the machine is shared.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import gymnasium as gym

import highway_lc_hrl  # noqa: F401
from highway_lc_hrl.hierarchy import HierarchicalAgent

ENVS = {"highway-env": "highway_lc_hrl:lane-change-v0", "sumo": "highway_lc_hrl:sumo-lane-change-v0"}


def run(env: Any, agent: HierarchicalAgent, seeds: range) -> float:
    """Seconds for the episodes of ``seeds``."""
    start = time.perf_counter()
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        agent.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(agent.predict(obs)[0])
            done = terminated or truncated
    return time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    import torch

    torch.set_num_threads(1)
    agent = HierarchicalAgent.pretrained()
    envs = {name: gym.make(env_id, config=dict(agent.env_config)) for name, env_id in ENVS.items()}
    seeds = range(1_000_000, 1_000_000 + args.episodes)
    times: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.repeats):
        for name, env in envs.items():
            times[name].append(run(env, agent, seeds) / args.episodes)
    medians = {name: statistics.median(values) for name, values in times.items()}
    print("| simulator | s / episode (median of repeats) | ratio to highway-env |")
    print("|---|---:|---:|")
    for name, value in medians.items():
        print(f"| {name} | {value:.3f} | {value / medians['highway-env']:.2f}x |")
    for env in envs.values():
        env.close()


if __name__ == "__main__":
    main()
