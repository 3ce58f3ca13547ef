"""Comfort kinematics from sampled signals (pure functions): finite differences, the ISO 11270 lateral
jerk (0.5 s moving average, the package's one definition), peaks and time averages.

Undefined values are NaN (the first and last sample of a finite difference, a window reaching before the
record). Definitions: ``docs/paper-mapping.md``, section "Evaluation metrics".
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: ISO 11270 comfort limits (see ``platform-notes.md``): lateral acceleration [m/s^2], lateral jerk
#: (0.5 s moving average) [m/s^3], longitudinal deceleration [m/s^2].
ISO_LATERAL_ACCELERATION = 3.0
ISO_LATERAL_JERK = 5.0
ISO_LONGITUDINAL_DECELERATION = 3.0
#: ISO 11270 moving-average window of the lateral jerk [s].
JERK_WINDOW = 0.5

_NAN = float("nan")
FloatArray = np.ndarray


def finite_difference_acceleration(
    times: Sequence[float] | FloatArray, positions: Sequence[float] | FloatArray
) -> FloatArray:
    """Second derivative of sampled positions by the centred three-point difference.

    For samples ``k-1, k, k+1`` with spacings ``h1 = t_k - t_{k-1}``, ``h2 = t_{k+1} - t_k``:
    ``2 ((y_{k+1} - y_k) / h2 - (y_k - y_{k-1}) / h1) / (h1 + h2)`` (exact for a parabola; second
    order for equal spacings). The spacing need not be uniform.

    :param times: sample times [s], strictly increasing.
    :param positions: positions [m] at those times.
    :return: acceleration [m/s^2] per sample; NaN at the first and the last sample.
    """
    t = np.asarray(times, dtype=np.float64)
    y = np.asarray(positions, dtype=np.float64)
    out = np.full(y.shape, np.nan)
    if y.size >= 3:
        h1 = t[1:-1] - t[:-2]
        h2 = t[2:] - t[1:-1]
        out[1:-1] = 2.0 * ((y[2:] - y[1:-1]) / h2 - (y[1:-1] - y[:-2]) / h1) / (h1 + h2)
    return out


def lateral_acceleration_from_positions(
    times: Sequence[float] | FloatArray,
    x: Sequence[float] | FloatArray,
    y: Sequence[float] | FloatArray,
    heading: Sequence[float] | FloatArray,
) -> FloatArray:
    """Vehicle-frame lateral acceleration from sampled centre positions.

    The acceleration vector ``(x'', y'')`` by :func:`finite_difference_acceleration`, projected on
    the normal to the heading: ``-x'' sin(h) + y'' cos(h)`` (the telemetry's definition, estimated
    from positions instead of the model's velocities).

    :param times: sample times [s], strictly increasing.
    :param x: centre x per sample [m].
    :param y: centre y per sample [m].
    :param heading: heading per sample [rad].
    :return: lateral acceleration [m/s^2]; NaN at the first and the last sample.
    """
    h = np.asarray(heading, dtype=np.float64)
    ax = finite_difference_acceleration(times, x)
    ay = finite_difference_acceleration(times, y)
    result: FloatArray = -ax * np.sin(h) + ay * np.cos(h)
    return result


def moving_average_jerk(
    times: Sequence[float] | FloatArray,
    acceleration: Sequence[float] | FloatArray,
    window: float = JERK_WINDOW,
) -> FloatArray:
    """Jerk averaged over the trailing ``window``, as ISO 11270 specifies it for the lateral jerk.

    The mean of ``da/dt`` over ``[t - w, t]`` is ``(a(t) - a(t - w)) / w``; ``a(t - w)`` is linearly
    interpolated between the finite samples. With equally spaced samples and ``w`` a whole number
    of spacings this is :func:`highway_lc_hrl.vehicle.telemetry.moving_average_jerk`. When the
    samples are further apart than ``w`` the value is the mean jerk over the sample interval that
    contains ``t - w``.

    :param times: sample times [s], strictly increasing.
    :param acceleration: acceleration per sample [m/s^2] (NaN where undefined).
    :param window: averaging window w [s], > 0.
    :return: averaged jerk [m/s^3] per sample; NaN where ``a(t)`` is NaN or ``t - w`` is before the
        first finite sample.
    :raises ValueError: for a window that is not > 0.
    """
    if not window > 0.0:
        raise ValueError(f"window must be > 0, got {window!r}")
    t = np.asarray(times, dtype=np.float64)
    a = np.asarray(acceleration, dtype=np.float64)
    out = np.full(a.shape, np.nan)
    finite = np.isfinite(a) & np.isfinite(t)
    if np.count_nonzero(finite) < 2:
        return out
    tf, af = t[finite], a[finite]
    start = t - window
    tolerance = 1e-9 * max(1.0, float(np.max(np.abs(tf))))
    ok = finite & (start >= tf[0] - tolerance)
    past = np.interp(start[ok], tf, af)
    out[ok] = (a[ok] - past) / window
    return out


def peak_abs(values: Sequence[float] | FloatArray) -> float:
    """Largest absolute finite value; NaN if there is none.

    :param values: any numbers.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(np.max(np.abs(v))) if v.size else _NAN


def peak_deceleration(acceleration: Sequence[float] | FloatArray) -> float:
    """Largest braking as a positive number: ``max(0, -min(a))`` over the finite values [m/s^2].

    :param acceleration: longitudinal accelerations [m/s^2] (negative = braking).
    :return: 0 if the vehicle never braked; NaN if there is no finite value.
    """
    v = np.asarray(acceleration, dtype=np.float64)
    v = v[np.isfinite(v)]
    return max(0.0, -float(np.min(v))) if v.size else _NAN


def time_average(times: Sequence[float] | FloatArray, values: Sequence[float] | FloatArray) -> float:
    """Time average by the trapezoidal rule (exact for a piecewise-linear signal).

    :param times: sample times [s], increasing.
    :param values: values at those times.
    :return: the average; the value itself for a single sample; NaN for none.
    """
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return _NAN
    span = float(t[-1] - t[0])
    if v.size == 1 or span <= 0.0:
        return float(np.mean(v))
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)) / span)
