"""The decision stage's envs without a learner: decisions per second, and how much of the wall time
each env spends inside its own ``step``.

The fast preset's decision env (its config and traffic profiles, over the shipped bundle's frozen
modules) is built by the decision stage's own factory and vectorised as the stage vectorises it
(``train.common.make_vec_env``: ``DummyVecEnv`` for one env, ``SubprocVecEnv`` beyond), then stepped
with random decisions. Each env is wrapped to time its ``env.step`` (wall and process CPU time, in the
worker). Printed per setting: decisions per second, and the share of the wall time the envs spent
inside ``step``; the rest is the barrier (SB3 steps every env together and waits for the slowest)
and the pipes. Settings run interleaved, ``--repeats`` times; medians are kept. Read the ratios:
the machine is shared and noisy. README, Speed, "Where the decision stage's time goes"::

    OMP_NUM_THREADS=1 python -m benchmarks.decision_envs --decisions 3000 --n-envs 1 2 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from highway_lc_hrl.files import pretrained_path
from train.common import EnvFactory, TrainArgs, make_vec_env, settings_for
from train.presets import STAGES


class _TimedStep(gym.Wrapper):
    """Puts the wall time [s] its inner ``step`` took into ``info["step_seconds"]``."""

    def step(self, action: Any) -> Any:
        start = time.perf_counter()
        result = self.env.step(action)
        result[4]["step_seconds"] = time.perf_counter() - start
        return result


class _TimedFactory(EnvFactory):
    def __call__(self, index: int = 0) -> gym.Env:
        return _TimedStep(super().__call__(index))


def measure(n_envs: int, decisions: int, seed: int = 0) -> tuple[float, float]:
    """``(decisions per second, share of the wall time inside env.step)`` of ``n_envs`` envs."""
    bundle = pretrained_path("hrl-v0")
    settings = settings_for(TrainArgs(seed=seed), "decision")
    modules = {name: str(bundle / f"{name}.zip") for name in ("car_following", "gap_adjustment")}
    factory = _TimedFactory(
        STAGES["decision"].gym_id, settings.env_config, modules, "QuadraticQ", settings.env_profiles
    )
    env = make_vec_env(factory, n_envs, seed, None, reward_scale=settings.reward_scale)
    try:
        env.reset()
        rng = np.random.default_rng(seed)
        n_actions = int(env.action_space.n)  # type: ignore[attr-defined]
        rounds = max(1, decisions // n_envs)
        inside = 0.0
        start = time.perf_counter()
        for _ in range(rounds):
            _, _, _, infos = env.step(rng.integers(0, n_actions, size=n_envs))
            inside += sum(float(info["step_seconds"]) for info in infos)
        wall = time.perf_counter() - start
    finally:
        env.close()
    return rounds * n_envs / wall, inside / (n_envs * wall)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--decisions", type=int, default=3000, help="decisions per setting and repeat")
    parser.add_argument("--n-envs", type=int, nargs="+", default=[1, 2], help="the settings")
    parser.add_argument("--repeats", type=int, default=3)
    ns = parser.parse_args()
    th.set_num_threads(1)
    rates: dict[int, list[float]] = {n: [] for n in ns.n_envs}
    shares: dict[int, list[float]] = {n: [] for n in ns.n_envs}
    for _ in range(ns.repeats):
        for n in ns.n_envs:
            rate, share = measure(n, ns.decisions)
            rates[n].append(rate)
            shares[n].append(share)
    base = statistics.median(rates[ns.n_envs[0]])
    print("| n_envs | decisions/s | inside env.step [% of wall] | ratio |")
    print("|---:|---:|---:|---:|")
    for n in ns.n_envs:
        rate = statistics.median(rates[n])
        print(f"| {n} | {rate:.0f} | {100 * statistics.median(shares[n]):.0f} | {rate / base:.2f}x |")


if __name__ == "__main__":
    main()
