"""Confidence intervals of the aggregated metrics: Student t quantiles and intervals of a mean, the
Wilson score interval of a proportion (no scipy).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

_NAN = float("nan")


def normal_quantile(p: float) -> float:
    """Quantile of the standard normal distribution (``statistics.NormalDist``).

    :param p: probability in (0, 1).
    """
    return statistics.NormalDist().inv_cdf(p)


def student_t_central_probability(t: float, df: int) -> float:
    """``P(|T| <= t)`` for Student's t with an integer number of degrees of freedom.

    The closed forms of Abramowitz & Stegun 26.7.3-26.7.4, with ``theta = atan(t / sqrt(df))``,
    ``c = cos(theta)``: for even df, ``sin(theta) (1 + 1/2 c^2 + 1*3/(2*4) c^4 + ... )`` (up to
    ``c^(df-2)``); for odd df, ``2/pi (theta + sin(theta) c (1 + 2/3 c^2 + 2*4/(3*5) c^4 + ...))``
    (up to ``c^(df-3)`` inside the bracket; just ``2 theta / pi`` for df = 1).

    :param t: the bound, >= 0.
    :param df: degrees of freedom, >= 1.
    """
    theta = math.atan(abs(t) / math.sqrt(df))
    s, c = math.sin(theta), math.cos(theta)
    c2 = c * c
    if df % 2 == 0:
        term = total = 1.0
        for k in range(1, (df - 2) // 2 + 1):
            term *= (2 * k - 1) / (2 * k) * c2
            total += term
        return s * total
    if df == 1:
        return 2.0 * theta / math.pi
    term = total = 1.0
    for k in range(1, (df - 3) // 2 + 1):
        term *= (2 * k) / (2 * k + 1) * c2
        total += term
    return 2.0 / math.pi * (theta + s * c * total)


#: Above this many degrees of freedom :func:`student_t_quantile` uses the Cornish-Fisher expansion.
_T_EXPANSION_DF = 300


def student_t_quantile(p: float, df: int) -> float:
    """Quantile of Student's t distribution (no scipy).

    For ``df <= 300``: bisection (to 1e-12 relative) on the exact closed form
    :func:`student_t_central_probability`. Above: the Cornish-Fisher expansion in ``1/df`` around the
    normal quantile z (Abramowitz & Stegun 26.7.5, four terms), whose error there is below 1e-10
    for ``p <= 0.9995``.

    :param p: probability in (0, 1).
    :param df: degrees of freedom, an integer >= 1.
    :raises ValueError: for p outside (0, 1) or df < 1.
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be in (0, 1), got {p!r}")
    if isinstance(df, bool) or int(df) != df or df < 1:
        raise ValueError(f"df must be an integer >= 1, got {df!r}")
    df = int(df)
    if p == 0.5:
        return 0.0
    if p < 0.5:
        return -student_t_quantile(1.0 - p, df)
    if df > _T_EXPANSION_DF:
        z = normal_quantile(p)
        g1 = (z**3 + z) / 4.0
        g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96.0
        g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384.0
        g4 = (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160.0
        return z + g1 / df + g2 / df**2 + g3 / df**3 + g4 / df**4
    target = 2.0 * p - 1.0
    low, high = 0.0, 1.0
    while student_t_central_probability(high, df) < target:
        low, high = high, 2.0 * high
    for _ in range(200):
        mid = 0.5 * (low + high)
        if student_t_central_probability(mid, df) < target:
            low = mid
        else:
            high = mid
        if high - low <= 1e-12 * high:
            break
    return 0.5 * (low + high)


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
    z the normal quantile of ``(1 + c) / 2``.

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
    z = normal_quantile(0.5 + confidence / 2.0)
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n))
    return max(0.0, centre - half), min(1.0, centre + half)
