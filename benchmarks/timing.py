"""The timed loop the env benchmarks share."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym


def seconds_per_step(env: gym.Env, actions: Sequence[Any], seed: int) -> float:
    """Wall-clock seconds per ``env.step`` over ``actions`` (built before the clock starts), episodes
    reset with seeds ``seed``, ``seed + 1``, ... as they end (the resets are timed too); closes ``env``.

    :param env: the env to time.
    :param actions: one action per step, at least one.
    :param seed: seed of the first episode.
    """
    if not actions:
        raise ValueError("actions must hold at least one action")
    env.reset(seed=seed)
    episode = 0
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
    elapsed = time.perf_counter() - start
    env.close()
    return elapsed / len(actions)
