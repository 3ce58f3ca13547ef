"""Decision-layer throughput: the frozen modules' inference, alone and inside the decision env.

The decision layer's training and every ``hrl`` evaluation ask a frozen QuadraticQ module for an
acceleration at every control step. Two ways, measured side by side in one process:

- ``predict``: SB3's ``model.predict(obs, deterministic=True)`` (the code path before
  :class:`~highway_lc_hrl.hierarchy.LongitudinalModule` had its fast path);
- ``module``: ``LongitudinalModule(model)(obs)``, the fast path (the B head only, its layers called
  directly, no per-call set-up), which gives the same numbers bit for bit
  (``tests/test_hierarchy.py``).

Two measurements: microseconds per call on recorded observations, and decisions per second of
``lane-change-decision-v0`` over the shipped modules (random decisions, the same seeds for both).
Repeats are interleaved and the median kept; read the ratios, the machine is shared and noisy.

Run from the repo root::

    OMP_NUM_THREADS=1 python -m benchmarks.decision_throughput --calls 2000 --decisions 300
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from highway_lc_hrl.algos.quadratic_q import QuadraticQ
from highway_lc_hrl.files import pretrained_path
from highway_lc_hrl.hierarchy import LaneChangeDecisionEnv, LongitudinalModule


def _predict_path(model: QuadraticQ) -> Callable[[np.ndarray], float]:
    features = int(model.observation_space.shape[0])  # type: ignore[index]

    def act(obs: np.ndarray) -> float:
        action, _ = model.predict(np.asarray(obs, dtype=np.float32)[:features], deterministic=True)
        return float(action[0])

    return act


def _per_call(policy: Callable[[np.ndarray], float], observations: np.ndarray) -> float:
    start = time.perf_counter()
    for obs in observations:
        policy(obs)
    return (time.perf_counter() - start) / len(observations) * 1e6


def _decisions_per_second(
    cf: Callable[..., float], ga: Callable[..., float], decisions: int, seed: int
) -> float:
    env = LaneChangeDecisionEnv(car_following_policy=cf, gap_adjustment_policy=ga)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(decisions):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))  # type: ignore[attr-defined]
        if terminated or truncated:
            env.reset(seed=int(rng.integers(1 << 30)))
    return decisions / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--bundle", type=Path, default=pretrained_path("hrl-v0"), help="agent bundle directory"
    )
    parser.add_argument("--calls", type=int, default=2000, help="module calls per repeat")
    parser.add_argument("--decisions", type=int, default=300, help="decision-env steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    ns = parser.parse_args()
    th.set_num_threads(1)
    cf = QuadraticQ.load(ns.bundle / "car_following.zip", device="cpu")
    ga = QuadraticQ.load(ns.bundle / "gap_adjustment.zip", device="cpu")
    # observations from the decision env itself (the distribution the modules meet)
    env = LaneChangeDecisionEnv()
    obs, _ = env.reset(seed=0)
    recorded = []
    while len(recorded) < ns.calls:
        recorded.append(np.asarray(obs, dtype=np.float32))
        obs, _, terminated, truncated, _ = env.step(int(len(recorded) % 4))
        if terminated or truncated:
            obs, _ = env.reset(seed=len(recorded))
    observations = np.stack(recorded)
    paths: dict[str, tuple[Any, Any]] = {
        "predict": (_predict_path(cf), _predict_path(ga)),
        "module": (LongitudinalModule(cf), LongitudinalModule(ga)),
    }
    calls: dict[str, list[float]] = {name: [] for name in paths}
    rates: dict[str, list[float]] = {name: [] for name in paths}
    for repeat in range(ns.repeats):
        for name, (cf_path, ga_path) in paths.items():
            calls[name].append(_per_call(ga_path, observations))
            rates[name].append(_decisions_per_second(cf_path, ga_path, ns.decisions, seed=repeat))
    print("| path | module call [us] | decisions/s | call ratio | decisions/s ratio |")
    print("|---|---|---|---|---|")
    base_call, base_rate = statistics.median(calls["predict"]), statistics.median(rates["predict"])
    for name in paths:
        call, rate = statistics.median(calls[name]), statistics.median(rates[name])
        print(f"| `{name}` | {call:.0f} | {rate:.1f} | {base_call / call:.2f}x | {rate / base_rate:.2f}x |")


if __name__ == "__main__":
    main()
