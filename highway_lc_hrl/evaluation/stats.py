"""Confidence intervals of the aggregated metrics, from ``scipy.stats``.

- :func:`mean_confidence_interval`: the Student t interval of a mean (``scipy.stats.t``);
- :func:`wilson_interval`: the Wilson score interval of a proportion
  (``scipy.stats.binomtest(...).proportion_ci(method="wilson")``).

Both leave out what marks "undefined" (NaN values, no trials) and say so in their result.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np
from scipy import stats

_NAN = float("nan")


def student_t_quantile(p: float, df: int) -> float:
    """Quantile of Student's t distribution (``scipy.stats.t.ppf``).

    :param p: probability in (0, 1).
    :param df: degrees of freedom, an integer >= 1.
    :raises ValueError: for p outside (0, 1) or df < 1.
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be in (0, 1), got {p!r}")
    if isinstance(df, bool) or int(df) != df or df < 1:
        raise ValueError(f"df must be an integer >= 1, got {df!r}")
    return float(stats.t.ppf(p, int(df)))


class MeanEstimate(NamedTuple):
    """A sample mean with its confidence interval.

    :param mean: sample mean (NaN for no value).
    :param low: lower bound of the interval (NaN for fewer than two values).
    :param high: upper bound.
    :param n: number of finite values used.
    :param std: sample standard deviation (``ddof=1``; NaN for fewer than two values).
    """

    mean: float
    low: float
    high: float
    n: int
    std: float


def mean_confidence_interval(values: Iterable[float], confidence: float = 0.95) -> MeanEstimate:
    """Mean of the finite values and its Student t interval ``mean +- t_{(1+c)/2, n-1} s / sqrt(n)``.

    NaN (and infinite) values are left out: they mark episodes where the quantity is undefined.

    :param values: per-episode values.
    :param confidence: coverage c in (0, 1).
    """
    v = np.asarray([float(x) for x in values], dtype=np.float64)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return MeanEstimate(_NAN, _NAN, _NAN, 0, _NAN)
    mean = float(np.mean(v))
    if n == 1:
        return MeanEstimate(mean, _NAN, _NAN, 1, _NAN)
    std = float(np.std(v, ddof=1))
    half = student_t_quantile(0.5 + confidence / 2.0, n - 1) * std / math.sqrt(n)
    return MeanEstimate(mean, mean - half, mean + half, n, std)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    ``(p + z^2/(2n) -+ z sqrt(p (1-p)/n + z^2/(4 n^2))) / (1 + z^2/n)`` with ``p = successes / n`` and
    z the normal quantile of ``(1 + c) / 2``, as ``scipy.stats.binomtest`` computes it, clipped to
    [0, 1] (rounding can leave the bound a hair outside at 0 or n successes).

    :param successes: number of successes, ``0 <= successes <= n``.
    :param n: number of trials.
    :param confidence: coverage c in (0, 1).
    :return: (low, high) within [0, 1]; (NaN, NaN) for ``n = 0``.
    :raises ValueError: for counts out of range.
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes!r}, n={n!r}")
    if n == 0:
        return _NAN, _NAN
    interval = stats.binomtest(int(successes), int(n)).proportion_ci(
        confidence_level=confidence, method="wilson"
    )
    return max(0.0, float(interval.low)), min(1.0, float(interval.high))
