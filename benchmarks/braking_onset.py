"""Cost of the guard's braking onset (config ``guard_braking_onset``) in the decision layer's
training env.

The env of :mod:`benchmarks.control_step` (``lane-change-decision-v0`` over the shipped bundle's
frozen modules, random decisions, the same seeds every run) with the onset on, its bound
(:meth:`highway_lc_hrl.safety.rules.SafetyRules.braking_onset_bound`) timed on every call; then the
control step with the onset off and on, interleaved ``--repeats`` times. Printed per traffic
profile: the bound's calls per control step, microseconds per call, its share of the wall time, and
the median control-step cost off and on. The share is the figure to read; the ratio of the
medians moves with the machine's load (paper-mapping, "A braking onset that keeps the RSS
distance")::

    OMP_NUM_THREADS=1 python -m benchmarks.braking_onset --decisions 800 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch as th

from benchmarks.control_step import PROFILES, control_step_us, shipped_modules
from highway_lc_hrl.safety.rules import SafetyRules


class _BoundTimer:
    """Wraps ``SafetyRules.braking_onset_bound`` while in a ``with`` block: calls and seconds."""

    def __init__(self) -> None:
        self.calls = 0
        self.seconds = 0.0
        self._original: Callable[..., float] = SafetyRules.braking_onset_bound

    def __enter__(self) -> _BoundTimer:
        original = self._original

        def timed(rules: SafetyRules, high: float, low: float, rate: float) -> float:
            start = time.perf_counter()
            try:
                return original(rules, high, low, rate)
            finally:
                self.seconds += time.perf_counter() - start
                self.calls += 1

        SafetyRules.braking_onset_bound = timed  # type: ignore[method-assign,assignment]
        return self

    def __exit__(self, *exc: Any) -> None:
        SafetyRules.braking_onset_bound = self._original  # type: ignore[method-assign]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--decisions", type=int, default=800, help="decisions per profile and run")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved off/on runs")
    ns = parser.parse_args()
    th.set_num_threads(1)
    modules = shipped_modules()
    for name, config in PROFILES.items():
        on = {**config, "guard_braking_onset": True}
        with _BoundTimer() as timer:
            start = time.perf_counter()
            us = control_step_us(on, ns.decisions, modules)
            wall = time.perf_counter() - start
        steps = wall / (us * 1e-6)
        costs: dict[bool, list[float]] = {False: [], True: []}
        for _ in range(ns.repeats):
            for onset in (False, True):
                costs[onset].append(
                    control_step_us({**config, "guard_braking_onset": onset}, ns.decisions, modules)
                )
        print(
            f"{name}: the onset bound on {timer.calls / steps:.2f} of the control steps, "
            f"{timer.seconds / max(timer.calls, 1) * 1e6:.0f} us per call, "
            f"{timer.seconds / wall * 100:.1f} % of the wall time; control step "
            f"{statistics.median(costs[False]):.0f} us off, {statistics.median(costs[True]):.0f} us on"
        )


if __name__ == "__main__":
    main()
