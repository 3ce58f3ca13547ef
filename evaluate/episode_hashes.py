"""Fingerprints of whole closed-loop episodes, to check that a change to the code changes nothing.

    python -m evaluate.episode_hashes --episodes 6                 # the shipped hrl-v0
    python -m evaluate.episode_hashes --bundle models/seeds/hrl/seed-0 --scenarios nominal dense

For each scenario, ``--episodes`` episodes of the hierarchical agent (episode i reset with seed
``--seed + i``) are hashed together (SHA-256 of every observation, reward and every vehicle's
position, heading and speed after every control step, as float64 bytes) and the first 16 hex digits
printed as JSON. A change meant to be exact (a faster path, a refactor) must print the same
digits from the two checkouts on the same machine; a change of behaviour prints different ones
for the scenarios it reaches. The digits depend on the platform's floating point (numpy and torch
builds, CPU): compare runs on one machine.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from collections.abc import Sequence

import numpy as np
import torch as th

from highway_lc_hrl.envs.scenarios import SCENARIOS, scenario_config
from highway_lc_hrl.hierarchy import HierarchicalAgent

#: The scenarios hashed by default: one of each kind of traffic and stress.
DEFAULT_SCENARIOS = (
    "nominal",
    "dense",
    "cut-in",
    "mixed",
    "stalled-vehicle",
    "aggressive-follower",
    "sensor-noise",
    "slow-traffic",
    "lane-changing-traffic",
)


def episode_hashes(
    agent: HierarchicalAgent, scenarios: Sequence[str], episodes: int, seed: int
) -> dict[str, str]:
    """Scenario -> the first 16 hex digits of the SHA-256 of its ``episodes`` episodes.

    :param agent: the agent (its own state is reset at every episode).
    :param scenarios: scenario names (:data:`~highway_lc_hrl.envs.scenarios.SCENARIOS`).
    :param episodes: episodes per scenario, >= 1.
    :param seed: seed of episode 0; episode i is reset with ``seed + i``.
    :raises ValueError: for an unknown scenario or ``episodes < 1``.
    """
    unknown = [s for s in scenarios if s not in SCENARIOS]
    if unknown:
        raise ValueError(f"unknown scenarios {unknown}; choose from {sorted(SCENARIOS)}")
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    out = {}
    for name in scenarios:
        digest = hashlib.sha256()
        env = agent.make_env(scenario_config(name))
        try:
            for episode in range(episodes):
                obs, _ = env.reset(seed=seed + episode)
                agent.reset()
                done = False
                while not done:
                    action, _ = agent.predict(obs, deterministic=True)
                    obs, reward, terminated, truncated, _ = env.step(action)
                    done = terminated or truncated
                    digest.update(np.asarray(obs, dtype=np.float64).tobytes())
                    digest.update(np.float64(reward).tobytes())
                    for v in env.unwrapped.road.vehicles:
                        state = [*np.asarray(v.position, dtype=np.float64), v.heading, v.speed]
                        digest.update(np.array(state, dtype=np.float64).tobytes())
        finally:
            env.close()
        out[name] = digest.hexdigest()[:16]
    return out


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m evaluate.episode_hashes",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--bundle", default=None, help="a hierarchical bundle (default the shipped hrl-v0)")
    parser.add_argument("--scenarios", nargs="+", default=list(DEFAULT_SCENARIOS), choices=sorted(SCENARIOS))
    parser.add_argument("--episodes", type=int, default=4, help="episodes per scenario (default 4)")
    parser.add_argument("--seed", type=int, default=500, help="seed of episode 0 (default 500)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    th.set_num_threads(1)
    agent = HierarchicalAgent.load(args.bundle) if args.bundle else HierarchicalAgent.pretrained()
    print(json.dumps(episode_hashes(agent, args.scenarios, args.episodes, args.seed), indent=1))


if __name__ == "__main__":
    main()
