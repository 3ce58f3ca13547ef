"""Aggregation over episodes and its table: :func:`aggregate` (means with a Student t interval, rates
with a Wilson interval, NaN-aware) and :func:`format_markdown_table`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from highway_lc_hrl.evaluation.episode import EpisodeMetrics, json_safe
from highway_lc_hrl.evaluation.kinematics import (
    HARD_BRAKING_WINDOW,
    ISO_HARD_BRAKING_DECELERATION,
    ISO_LATERAL_ACCELERATION,
    ISO_LATERAL_JERK,
    ISO_LONGITUDINAL_DECELERATION,
)
from highway_lc_hrl.evaluation.stats import mean_confidence_interval, wilson_interval

#: Default critical time-to-collision of the ``ttc_below_threshold_rate`` [s].
DEFAULT_TTC_THRESHOLD = 1.5

_NAN = float("nan")


class _MeanSpec(NamedTuple):
    field: str
    unit: str
    over: str


class _RateSpec(NamedTuple):
    name: str
    predicate: Callable[[EpisodeMetrics], bool | None]  # None: the episode does not count
    over: str


_MEANS: tuple[_MeanSpec, ...] = (
    _MeanSpec("lane_change_duration", "s", "episodes with a completed lane change"),
    _MeanSpec("lane_change_total_duration", "s", "episodes with a completed lane change"),
    _MeanSpec("time_to_complete", "s", "episodes with a completed lane change"),
    _MeanSpec("lane_change_start_time", "s", "episodes where a lane change started"),
    _MeanSpec("aborts", "count", "all episodes"),
    _MeanSpec("peak_lateral_acceleration", "m/s^2", "episodes with a defined value"),
    _MeanSpec("peak_lateral_jerk", "m/s^3", "episodes with a defined value"),
    _MeanSpec("peak_longitudinal_deceleration", "m/s^2", "episodes with a defined value"),
    _MeanSpec("peak_longitudinal_jerk", "m/s^3", "episodes with a defined value"),
    _MeanSpec("peak_deceleration_2s", "m/s^2", "episodes of at least 2 s"),
    _MeanSpec("min_ttc", "s", "episodes with a finite minimum TTC"),
    _MeanSpec("min_gap", "m", "episodes with a laterally overlapping vehicle"),
    _MeanSpec("min_centre_distance", "m", "episodes with another vehicle"),
    _MeanSpec("mean_speed", "m/s", "all episodes"),
    _MeanSpec("episode_length", "s", "all episodes"),
    _MeanSpec("episode_return", "-", "all episodes"),
)


def _exceeds(value: float, limit: float) -> bool | None:
    return None if math.isnan(value) else value > limit


def _hard_braking(m: EpisodeMetrics, demanded: bool | None) -> bool | None:
    """Hard braking (of the kind ``demanded``; None: either); None for an episode shorter than the
    window (its ``peak_deceleration_2s`` is NaN)."""
    if math.isnan(m.peak_deceleration_2s):
        return None
    if demanded is None:
        return m.hard_braking_2s
    return m.hard_braking_2s and m.hard_braking_2s_demanded == demanded


def _rate_specs(ttc_threshold: float) -> tuple[_RateSpec, ...]:
    return (
        _RateSpec("collision_rate", lambda m: m.collision, "all episodes"),
        _RateSpec(
            "at_fault_collision_rate",
            lambda m: m.at_fault_collision,
            "all episodes (collisions the fault rule puts on the ego)",
        ),
        _RateSpec(
            "traffic_collision_rate",
            lambda m: m.traffic_collision,
            "all episodes (the traffic crashed among itself, the ego not involved)",
        ),
        _RateSpec("lane_change_completion_rate", lambda m: m.lane_change_completed, "all episodes"),
        _RateSpec(
            "lane_change_success_rate",
            lambda m: m.lane_change_success,
            "all episodes (completed, no collision)",
        ),
        _RateSpec("abort_rate", lambda m: m.aborts > 0, "all episodes (at least one abort)"),
        _RateSpec("reached_end_rate", lambda m: m.reached_end, "all episodes"),
        _RateSpec("truncation_rate", lambda m: m.truncated, "all episodes"),
        _RateSpec(
            "ttc_below_threshold_rate",
            lambda m: m.min_ttc < ttc_threshold,
            f"all episodes (min TTC < {ttc_threshold:g} s)",
        ),
        _RateSpec(
            "lateral_acceleration_above_iso_rate",
            lambda m: _exceeds(m.peak_lateral_acceleration, ISO_LATERAL_ACCELERATION),
            f"episodes with a defined value (peak > {ISO_LATERAL_ACCELERATION:g} m/s^2)",
        ),
        _RateSpec(
            "lateral_jerk_above_iso_rate",
            lambda m: _exceeds(m.peak_lateral_jerk, ISO_LATERAL_JERK),
            f"episodes with a defined value (peak > {ISO_LATERAL_JERK:g} m/s^3)",
        ),
        _RateSpec(
            "deceleration_above_iso_rate",
            lambda m: _exceeds(m.peak_longitudinal_deceleration, ISO_LONGITUDINAL_DECELERATION),
            f"episodes with a defined value (peak > {ISO_LONGITUDINAL_DECELERATION:g} m/s^2)",
        ),
        _RateSpec(
            "hard_braking_rate",
            lambda m: _hard_braking(m, None),
            f"episodes of at least {HARD_BRAKING_WINDOW:g} s (mean deceleration over "
            f"{HARD_BRAKING_WINDOW:g} s > {ISO_HARD_BRAKING_DECELERATION:g} m/s^2)",
        ),
        _RateSpec(
            "hard_braking_undemanded_rate",
            lambda m: _hard_braking(m, False),
            f"episodes of at least {HARD_BRAKING_WINDOW:g} s (hard braking in a window where the safety "
            "layer did not act)",
        ),
        _RateSpec(
            "hard_braking_demanded_rate",
            lambda m: _hard_braking(m, True),
            f"episodes of at least {HARD_BRAKING_WINDOW:g} s (hard braking, the safety layer acting in "
            "every such window; successes = their count)",
        ),
    )


def aggregate(
    episodes: Sequence[EpisodeMetrics],
    confidence: float = 0.95,
    ttc_threshold: float = DEFAULT_TTC_THRESHOLD,
) -> dict[str, Any]:
    """Aggregate episodes: rates with Wilson intervals, means with Student t intervals.

    Each mean is over the episodes where the value is finite (NaN marks "undefined"; e.g. the
    lane-change duration counts completed episodes only; a min TTC of ``inf`` is left out of its
    mean and counted by ``ttc_below_threshold_rate`` as not below). Every entry says which
    episodes it is over (``over``) and how many (``n``).

    :param episodes: the episodes.
    :param confidence: interval coverage in (0, 1).
    :param ttc_threshold: critical TTC of ``ttc_below_threshold_rate`` [s].
    :return: a strict-JSON-serialisable dict (NaN replaced by ``None``)::

            {"n_episodes": N, "confidence": 0.95, "ttc_threshold": 1.5,
             "metrics": {name: {"kind": "rate", "estimate", "successes", "n", "ci_low", "ci_high",
                                "method": "wilson", "unit": "fraction", "over"}
                         | {"kind": "mean", "estimate", "std", "median", "min", "max", "n", "ci_low",
                            "ci_high", "method": "student_t", "unit", "over"}}}
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    result: dict[str, Any] = {
        "n_episodes": len(episodes),
        "confidence": confidence,
        "ttc_threshold": ttc_threshold,
        "metrics": {},
    }
    table: dict[str, Any] = result["metrics"]
    for rate in _rate_specs(ttc_threshold):
        outcomes = [o for o in (rate.predicate(m) for m in episodes) if o is not None]
        n, k = len(outcomes), sum(bool(o) for o in outcomes)
        low, high = wilson_interval(k, n, confidence)
        table[rate.name] = {
            "kind": "rate",
            "estimate": k / n if n else _NAN,
            "successes": k,
            "n": n,
            "ci_low": low,
            "ci_high": high,
            "method": "wilson",
            "unit": "fraction",
            "over": rate.over,
        }
    for spec in _MEANS:
        values = [float(getattr(m, spec.field)) for m in episodes]
        est = mean_confidence_interval(values, confidence)
        finite = [v for v in values if math.isfinite(v)]
        table[spec.field] = {
            "kind": "mean",
            "estimate": est.mean,
            "std": est.std,
            "median": float(np.median(finite)) if finite else _NAN,
            "min": min(finite) if finite else _NAN,
            "max": max(finite) if finite else _NAN,
            "n": est.n,
            "ci_low": est.low,
            "ci_high": est.high,
            "method": "student_t",
            "unit": spec.unit,
            "over": spec.over,
        }
    safe: dict[str, Any] = json_safe(result)
    return safe


def format_markdown_table(summary: Mapping[str, Any], digits: int = 3) -> str:
    """Markdown table of an :func:`aggregate` result: metric, estimate, CI, n, unit, over.

    Rates are shown in percent.

    :param summary: the output of :func:`aggregate`.
    :param digits: significant digits of the numbers.
    """
    confidence = float(summary.get("confidence", 0.95))
    ci_header = f"{100 * confidence:g} % CI"

    def number(value: Any, scale: float = 1.0) -> str:
        if value is None:
            return "n/a"
        return f"{float(value) * scale:.{digits}g}"

    lines = [
        f"| metric | estimate | {ci_header} | n | unit | over |",
        "|---|---|---|---|---|---|",
    ]
    for name, entry in summary["metrics"].items():
        scale, unit = (100.0, "%") if entry["kind"] == "rate" else (1.0, entry["unit"])
        estimate = number(entry["estimate"], scale)
        if entry["ci_low"] is None or entry["ci_high"] is None:
            ci = "n/a"
        else:
            ci = f"[{number(entry['ci_low'], scale)}, {number(entry['ci_high'], scale)}]"
        lines.append(f"| {name} | {estimate} | {ci} | {entry['n']} | {unit} | {entry['over']} |")
    return "\n".join(lines) + "\n"
