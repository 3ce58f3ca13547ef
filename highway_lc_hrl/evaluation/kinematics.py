"""Comfort kinematics from sampled signals (pure functions): finite differences, the ISO 11270 lateral
jerk (0.5 s moving average, the package's one definition, also used for the longitudinal jerk), peaks,
the ISO 15622 deceleration averaged over 2 s windows, and time averages.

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
#: ISO 15622 (adaptive cruise control): the automatic deceleration, averaged over 2 s, stays at most
#: 3.5 m/s^2. Window [s] and limit [m/s^2] of the "hard braking" metrics.
HARD_BRAKING_WINDOW = 2.0
ISO_HARD_BRAKING_DECELERATION = 3.5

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


def _piecewise_constant(
    boundaries: Sequence[float] | FloatArray, values: Sequence[float] | FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Checked arrays of a piecewise-constant signal: ``values[i]`` holds on ``(b[i], b[i+1]]``."""
    b = np.asarray(boundaries, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if b.ndim != 1 or v.ndim != 1 or b.size != v.size + 1:
        raise ValueError(f"need one more boundary than values, got {b.shape} boundaries and {v.shape} values")
    if b.size and not (np.all(np.isfinite(b)) and np.all(np.diff(b) > 0.0)):
        raise ValueError("boundaries must be finite and strictly increasing")
    return b, v


def _tolerance(times: FloatArray) -> float:
    return 1e-9 * max(1.0, float(np.max(np.abs(times)))) if times.size else 1e-9


def windowed_mean_deceleration(
    boundaries: Sequence[float] | FloatArray,
    acceleration: Sequence[float] | FloatArray,
    window: float = HARD_BRAKING_WINDOW,
    extra_times: Sequence[float] | FloatArray = (),
) -> tuple[FloatArray, FloatArray]:
    """Mean deceleration ``-(1/w) int_s^{s+w} a dt`` of a piecewise-constant acceleration over the
    windows ``[s, s + w]`` inside the record that start or end on a boundary (or on an ``extra_times``).

    The mean is piecewise linear in ``s`` with its breaks exactly at those starts, so its maximum
    over *every* window position is the maximum over these.

    :param boundaries: times [s] of the pieces, strictly increasing, one more than ``acceleration``.
    :param acceleration: acceleration [m/s^2] held on ``(boundaries[i], boundaries[i+1]]`` (negative =
        braking; NaN where undefined).
    :param window: window length w [s], > 0.
    :param extra_times: more times [s] at which windows start and end (e.g. the ends of intervals
        that are compared with the windows).
    :return: ``(starts, deceleration)``: window starts [s], increasing, and the mean deceleration
        [m/s^2] over each (negative for a net acceleration; NaN for a window overlapping an
        undefined piece). Empty when the record is shorter than ``w``.
    :raises ValueError: for a window that is not > 0 or malformed boundaries.
    """
    if not window > 0.0:
        raise ValueError(f"window must be > 0, got {window!r}")
    b, a = _piecewise_constant(boundaries, acceleration)
    empty = np.empty(0)
    if b.size < 2:
        return empty, empty.copy()
    tolerance = _tolerance(b)
    if b[-1] - b[0] < window - tolerance:
        return empty, empty.copy()
    widths = np.diff(b)
    finite = np.isfinite(a)
    integral = np.concatenate([[0.0], np.cumsum(np.where(finite, a, 0.0) * widths)])
    undefined = np.concatenate([[0.0], np.cumsum(np.where(finite, 0.0, widths))])
    extra = np.asarray(extra_times, dtype=np.float64).ravel()
    extra = extra[np.isfinite(extra)]
    last = max(float(b[0]), float(b[-1]) - window)
    starts = np.unique(np.clip(np.concatenate([b, b - window, extra, extra - window]), b[0], last))
    starts = starts[np.concatenate([[True], np.diff(starts) > tolerance])]  # rounding duplicates
    ends = starts + window

    def integrate(cumulative: FloatArray) -> FloatArray:
        result: FloatArray = np.interp(ends, b, cumulative) - np.interp(starts, b, cumulative)
        return result

    deceleration = -integrate(integral) / window
    deceleration[integrate(undefined) > tolerance] = np.nan
    return starts, deceleration


def peak_windowed_deceleration(
    boundaries: Sequence[float] | FloatArray,
    acceleration: Sequence[float] | FloatArray,
    window: float = HARD_BRAKING_WINDOW,
) -> float:
    """Largest deceleration averaged over any window of length ``window`` (ISO 15622's 2 s mean):
    ``max(0, max_s -(1/w) int_s^{s+w} a dt)``, by :func:`windowed_mean_deceleration`.

    :param boundaries: times [s] of the pieces, strictly increasing, one more than ``acceleration``.
    :param acceleration: acceleration [m/s^2] held on ``(boundaries[i], boundaries[i+1]]``.
    :param window: window length w [s], > 0.
    :return: the peak mean deceleration [m/s^2]; 0 if no window has a net deceleration; NaN if the
        record is shorter than ``w`` (or no window is defined).
    """
    _, deceleration = windowed_mean_deceleration(boundaries, acceleration, window)
    deceleration = deceleration[np.isfinite(deceleration)]
    return max(0.0, float(np.max(deceleration))) if deceleration.size else _NAN


def hard_braking_demanded(
    boundaries: Sequence[float] | FloatArray,
    acceleration: Sequence[float] | FloatArray,
    interventions: Sequence[Sequence[float]] | FloatArray,
    window: float = HARD_BRAKING_WINDOW,
    threshold: float = ISO_HARD_BRAKING_DECELERATION,
) -> bool:
    """Whether every hard braking was demanded: at least one window of length ``window`` has a mean
    deceleration above ``threshold``, and every such window overlaps, for a positive time, one of
    the ``interventions`` (the intervals in which the safety layer acted).

    Windows at every position count, not only those :func:`windowed_mean_deceleration` returns:
    with the interventions' ends among its starts, a hard window at any other position lies between
    two of them, one of which is hard too (the mean is linear in between) and overlaps only
    intervals that the window in between overlaps as well; checking those windows is enough.

    :param boundaries: times [s] of the pieces, strictly increasing, one more than ``acceleration``.
    :param acceleration: acceleration [m/s^2] held on ``(boundaries[i], boundaries[i+1]]``.
    :param interventions: ``(start, end)`` times [s] of the intervals in which the safety layer acted.
    :param window: window length w [s], > 0.
    :param threshold: mean deceleration [m/s^2] above which a window is hard braking.
    :return: ``False`` without hard braking (or with a record shorter than ``w``).
    """
    spans = np.asarray(interventions, dtype=np.float64).reshape(-1, 2)
    starts, deceleration = windowed_mean_deceleration(boundaries, acceleration, window, spans.ravel())
    hard = np.nan_to_num(deceleration, nan=-np.inf) > threshold
    if not np.any(hard):
        return False
    low, high = starts[hard, None], starts[hard, None] + window
    overlap = np.minimum(high, spans[None, :, 1]) - np.maximum(low, spans[None, :, 0])
    tolerance = _tolerance(np.asarray(boundaries, dtype=np.float64))
    return bool(np.all(np.any(overlap > tolerance, axis=1)))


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
