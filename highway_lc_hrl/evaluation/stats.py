"""Confidence intervals of the aggregated metrics, from ``scipy.stats``.

- :func:`mean_confidence_interval`: the Student t interval of a mean (``scipy.stats.t``);
- :func:`wilson_interval`: the Wilson score interval of a proportion
  (``scipy.stats.binomtest(...).proportion_ci(method="wilson")``);
- :func:`paired_binary_comparison`: two agents' binary outcomes on the same episodes (the same seeds,
  hence the same initial scenes): the difference of their rates with Newcombe's interval for paired
  proportions, and the exact McNemar test (``scipy.stats.binomtest`` on the discordant pairs).

Both leave out what marks "undefined" (NaN values, no trials) and say so in their result.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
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


class PairedComparison(NamedTuple):
    """Two agents' binary outcomes on the same episodes.

    :param n: paired episodes.
    :param both: episodes where both succeeded.
    :param only_a: where only agent a did.
    :param only_b: where only agent b did.
    :param neither: where neither did.
    :param difference: ``p_a - p_b``, the difference of the success rates (NaN for ``n = 0``).
    :param low: lower bound of its interval (Newcombe 1998, method 10: from the two Wilson intervals
        and the correlation of the pairs).
    :param high: upper bound.
    :param p_value: two-sided exact McNemar test of ``p_a = p_b`` (a binomial test of ``only_a``
        among the ``only_a + only_b`` discordant pairs at 1/2); 1 without discordant pairs.
    """

    n: int
    both: int
    only_a: int
    only_b: int
    neither: int
    difference: float
    low: float
    high: float
    p_value: float


def paired_binary_comparison(
    a: Sequence[bool], b: Sequence[bool], confidence: float = 0.95
) -> PairedComparison:
    """Compare two agents' outcomes on the same episodes (``a[i]`` and ``b[i]`` share a seed).

    :param a: agent a's outcome per episode.
    :param b: agent b's, in the same order.
    :param confidence: coverage of the interval, in (0, 1).
    :raises ValueError: for sequences of different lengths.
    """
    if len(a) != len(b):
        raise ValueError(f"paired outcomes need equal lengths, got {len(a)} and {len(b)}")
    both = sum(1 for x, y in zip(a, b, strict=True) if x and y)
    only_a = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
    only_b = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
    n = len(a)
    neither = n - both - only_a - only_b
    if n == 0:
        return PairedComparison(0, 0, 0, 0, 0, _NAN, _NAN, _NAN, _NAN)
    discordant = only_a + only_b
    p_value = 1.0 if discordant == 0 else float(stats.binomtest(only_a, discordant, 0.5).pvalue)
    successes_a, successes_b = both + only_a, both + only_b
    pa, pb = successes_a / n, successes_b / n
    la, ua = wilson_interval(successes_a, n, confidence)
    lb, ub = wilson_interval(successes_b, n, confidence)
    # phi, the correlation of the pairs (0 when a margin is empty)
    denominator = math.sqrt(float(successes_a) * (n - successes_a) * float(successes_b) * (n - successes_b))
    phi = (both * neither - only_a * only_b) / denominator if denominator > 0 else 0.0
    d = pa - pb
    low = d - math.sqrt(max(0.0, (pa - la) ** 2 - 2 * phi * (pa - la) * (ub - pb) + (ub - pb) ** 2))
    high = d + math.sqrt(max(0.0, (ua - pa) ** 2 - 2 * phi * (ua - pa) * (pb - lb) + (pb - lb) ** 2))
    return PairedComparison(n, both, only_a, only_b, neither, d, max(-1.0, low), min(1.0, high), p_value)
