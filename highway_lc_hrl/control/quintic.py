"""Fifth-degree polynomial lane-change references, eq. (14)-(16) of Shi et al. (2019).

The paper writes the reference as ``x(t) = a5 t^5 + ... + a0`` (14), ``y(t) = b5 t^5 + ... + b0`` (15)
and obtains the coefficients from the boundary states at ``t_i`` and ``t_t`` through the time matrix
of eq. (16). Solving eq. (16) as written is ill conditioned as soon as ``t_i`` is not small (the
matrix mixes ``t^5`` and ``1``; at ``t_i = 1000 s`` its condition number exceeds 1e30). Here the same
system is solved in the normalised time ``tau = (t - t_i) / (t_t - t_i)``, where it has a closed-form
solution, and the result is expanded into powers of ``t - time_origin``. The boundary conditions
are the same six equations, so the polynomial is the one eq. (16) defines.

Pure math on floats: no highway-env import.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

#: (position [m], velocity [m/s], acceleration [m/s^2]) of one coordinate at one instant.
BoundaryState = tuple[float, float, float]

#: Peak ``|d^2 p / d tau^2|`` of the rest-to-rest quintic ``10 tau^3 - 15 tau^4 + 6 tau^5``: 10 / sqrt(3).
REST_TO_REST_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
#: Peak ``|d^3 p / d tau^3|`` of the rest-to-rest quintic, reached at both ends.
REST_TO_REST_PEAK_JERK = 60.0


def _as_state(name: str, state: Sequence[float]) -> BoundaryState:
    """Validate a (position, velocity, acceleration) triple and return it as floats."""
    try:
        values = tuple(float(v) for v in state)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be three finite numbers (position, velocity, acceleration)") from exc
    if len(values) != 3:
        raise ValueError(f"{name} must have 3 entries (position, velocity, acceleration), got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be finite, got {values!r}")
    return values[0], values[1], values[2]


def _check_times(t_i: float, t_t: float) -> tuple[float, float]:
    try:
        ti, tt = float(t_i), float(t_t)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"t_i and t_t must be numbers, got {t_i!r}, {t_t!r}") from exc
    if not (math.isfinite(ti) and math.isfinite(tt)):
        raise ValueError(f"t_i and t_t must be finite, got {ti!r}, {tt!r}")
    if not tt > ti:
        raise ValueError(f"t_t must be > t_i, got t_i={ti!r}, t_t={tt!r}")
    if not math.isfinite(tt - ti) or (tt - ti) <= 0.0:
        raise ValueError(f"t_t - t_i must be a finite positive duration, got {tt - ti!r}")
    return ti, tt


def local_quintic_coefficients(
    duration: float, start: BoundaryState, end: BoundaryState
) -> tuple[float, float, float, float, float, float]:
    """Coefficients ``(c0, ..., c5)``, lowest power first, of ``p(s) = sum c_k s^k`` with ``s = t - t_i``.

    Closed form of eq. (16) in normalised time ``tau = s / duration``: with ``h = duration``,
    ``c0 = p_i``, ``c1 = v_i``, ``c2 = a_i / 2`` and the remaining three from the end conditions
    (``P``, ``V``, ``A`` are the residual end position, velocity and acceleration in tau units)::

        tau^3: 10 P - 4 V + A / 2,   tau^4: -15 P + 7 V - A,   tau^5: 6 P - 3 V + A / 2

    :param duration: ``t_t - t_i`` [s], > 0 (not re-validated here).
    :param start: (position [m], velocity [m/s], acceleration [m/s^2]) at ``t_i``.
    :param end: (position [m], velocity [m/s], acceleration [m/s^2]) at ``t_t``.
    :return: six floats, the coefficient of ``s^k`` at index ``k`` [m / s^k].
    """
    h = duration
    p0, v0, a0 = start
    p1, v1, a1 = end
    d1 = v0 * h
    d2 = 0.5 * a0 * h * h
    big_p = (p1 - p0) - d1 - d2
    big_v = v1 * h - d1 - 2.0 * d2
    big_a = a1 * h * h - 2.0 * d2
    d3 = 10.0 * big_p - 4.0 * big_v + 0.5 * big_a
    d4 = -15.0 * big_p + 7.0 * big_v - big_a
    d5 = 6.0 * big_p - 3.0 * big_v + 0.5 * big_a
    h2 = h * h
    h3 = h2 * h
    return p0, v0, 0.5 * a0, d3 / h3, d4 / (h3 * h), d5 / (h3 * h2)


def _shift(coefficients: Sequence[float], offset: float) -> list[float]:
    """Re-expand ``sum c_k (u - offset)^k`` in powers of ``u``; lowest power first."""
    n = len(coefficients)
    out = [0.0] * n
    for j, c in enumerate(coefficients):
        if c == 0.0:
            continue
        for k in range(j + 1):
            out[k] += c * math.comb(j, k) * (-offset) ** (j - k)
    return out


def quintic_coefficients(
    t_i: float,
    t_t: float,
    start: Sequence[float],
    end: Sequence[float],
    *,
    time_origin: float = 0.0,
) -> np.ndarray:
    """Solve eq. (16): the quintic with the given boundary states, highest power first as in (14)/(15).

    The six conditions are ``p(t_i), p'(t_i), p''(t_i) = start`` and ``p(t_t), p'(t_t), p''(t_t) = end``.
    The system is solved in normalised time (closed form, well conditioned for any ``t_i``) and
    expanded in powers of ``t - time_origin``. The default ``time_origin = 0`` gives the paper's
    absolute-time coefficients ``[a5, a4, a3, a2, a1, a0]``; evaluating those at a large ``t`` is
    itself subject to cancellation (terms of size ``|a_k| t^k``), so ``time_origin = t_i`` is the
    accurate choice for evaluation, and is what :class:`QuinticTrajectory` uses.

    :param t_i: initial time [s], finite.
    :param t_t: terminal time [s], finite, > ``t_i``.
    :param start: (position [m], velocity [m/s], acceleration [m/s^2]) at ``t_i``.
    :param end: (position [m], velocity [m/s], acceleration [m/s^2]) at ``t_t``.
    :param time_origin: time [s] the powers refer to: ``p(t) = sum a_k (t - time_origin)^k``.
    :return: array of shape (6,), ``[a5, a4, a3, a2, a1, a0]``.
    :raises ValueError: if ``t_t <= t_i`` or any input is not finite.
    """
    ti, tt = _check_times(t_i, t_t)
    s0 = _as_state("start", start)
    s1 = _as_state("end", end)
    origin = float(time_origin)
    if not math.isfinite(origin):
        raise ValueError(f"time_origin must be finite, got {time_origin!r}")
    local = local_quintic_coefficients(tt - ti, s0, s1)
    shifted = _shift(local, ti - origin) if origin != ti else list(local)
    return np.array(shifted[::-1], dtype=np.float64)


def _horner(c: Sequence[float], s: float) -> float:
    """``sum c_k s^k`` for coefficients lowest power first."""
    acc = 0.0
    for coefficient in reversed(c):
        acc = acc * s + coefficient
    return acc


def _derivative(c: Sequence[float]) -> tuple[float, ...]:
    return tuple(k * c[k] for k in range(1, len(c)))


def _peak_abs(c: Sequence[float], s_end: float, s_start: float = 0.0) -> float:
    """Exact ``max |p(s)|`` over ``[s_start, s_end]`` for a polynomial of degree <= 5 (lowest power first)."""
    candidates = [s_start, s_end]
    d = _derivative(c)
    if any(v != 0.0 for v in d):
        coeffs = list(d[::-1])
        while coeffs and coeffs[0] == 0.0:
            coeffs.pop(0)
        if len(coeffs) > 1:
            for r in np.roots(coeffs):
                if abs(r.imag) <= 1e-9 * max(1.0, abs(r.real)) and s_start < r.real < s_end:
                    candidates.append(float(r.real))
    return max(abs(_horner(c, s)) for s in candidates)


class QuinticTrajectory:
    """A planar quintic reference ``(x(t), y(t))`` on ``[t_i, t_t]``, eq. (14) and (15).

    Both coordinates are stored in powers of ``s = t - t_i`` (accurate for any ``t_i``); the paper's
    absolute-time coefficients are available as :attr:`x_coefficients` / :attr:`y_coefficients`.
    Values outside ``[t_i, t_t]`` are the polynomials' extrapolation; the *path* queries
    (:meth:`time_at_x`, :meth:`y_at_x`) instead continue the path along its end tangents.

    :param t_i: initial time [s].
    :param t_t: terminal time [s], > ``t_i``.
    :param x_start: (x [m], dx/dt [m/s], d2x/dt2 [m/s^2]) at ``t_i``.
    :param x_end: (x [m], dx/dt [m/s], d2x/dt2 [m/s^2]) at ``t_t``.
    :param y_start: (y [m], dy/dt [m/s], d2y/dt2 [m/s^2]) at ``t_i``.
    :param y_end: (y [m], dy/dt [m/s], d2y/dt2 [m/s^2]) at ``t_t``.
    :raises ValueError: for ``t_t <= t_i`` or non-finite input.
    """

    __slots__ = ("_cx", "_cy", "_dcx", "_dcy", "_x_increasing", "duration", "t_i", "t_t")

    def __init__(
        self,
        t_i: float,
        t_t: float,
        x_start: Sequence[float],
        x_end: Sequence[float],
        y_start: Sequence[float],
        y_end: Sequence[float],
    ) -> None:
        ti, tt = _check_times(t_i, t_t)
        self.t_i: float = ti
        self.t_t: float = tt
        self.duration: float = tt - ti
        self._cx = local_quintic_coefficients(
            self.duration, _as_state("x_start", x_start), _as_state("x_end", x_end)
        )
        self._cy = local_quintic_coefficients(
            self.duration, _as_state("y_start", y_start), _as_state("y_end", y_end)
        )
        self._dcx = _derivative(self._cx)
        self._dcy = _derivative(self._cy)
        # x must increase strictly along the whole manoeuvre for the path y(x) to exist.
        min_vx = min(_horner(self._dcx, 0.0), _horner(self._dcx, self.duration))
        ddx = _derivative(self._dcx)
        coeffs = list(ddx[::-1])
        while coeffs and coeffs[0] == 0.0:
            coeffs.pop(0)
        if len(coeffs) > 1:
            for r in np.roots(coeffs):
                if abs(r.imag) <= 1e-9 * max(1.0, abs(r.real)) and 0.0 < r.real < self.duration:
                    min_vx = min(min_vx, _horner(self._dcx, float(r.real)))
        self._x_increasing: bool = min_vx > 0.0

    # ----------------------------------------------------------------------------------- coefficients
    @property
    def x_coefficients(self) -> np.ndarray:
        """``[a5, ..., a0]`` of eq. (14) in absolute time ``t`` (see :func:`quintic_coefficients`)."""
        return np.array(_shift(self._cx, self.t_i)[::-1], dtype=np.float64)

    @property
    def y_coefficients(self) -> np.ndarray:
        """``[b5, ..., b0]`` of eq. (15) in absolute time ``t``."""
        return np.array(_shift(self._cy, self.t_i)[::-1], dtype=np.float64)

    @property
    def local_x_coefficients(self) -> np.ndarray:
        """Coefficients of ``x`` in powers of ``t - t_i``, highest power first."""
        return np.array(self._cx[::-1], dtype=np.float64)

    @property
    def local_y_coefficients(self) -> np.ndarray:
        """Coefficients of ``y`` in powers of ``t - t_i``, highest power first."""
        return np.array(self._cy[::-1], dtype=np.float64)

    # ------------------------------------------------------------------------------------- evaluation
    def _eval(self, order: int, t: float) -> tuple[float, float]:
        s = float(t) - self.t_i
        cx: Sequence[float] = self._cx
        cy: Sequence[float] = self._cy
        for _ in range(order):
            cx, cy = _derivative(cx), _derivative(cy)
        return _horner(cx, s), _horner(cy, s)

    def position(self, t: float) -> tuple[float, float]:
        """:param t: time [s]. :return: (x [m], y [m])."""
        s = float(t) - self.t_i
        return _horner(self._cx, s), _horner(self._cy, s)

    def velocity(self, t: float) -> tuple[float, float]:
        """:param t: time [s]. :return: (dx/dt [m/s], dy/dt [m/s])."""
        s = float(t) - self.t_i
        return _horner(self._dcx, s), _horner(self._dcy, s)

    def acceleration(self, t: float) -> tuple[float, float]:
        """:param t: time [s]. :return: (d2x/dt2 [m/s^2], d2y/dt2 [m/s^2])."""
        return self._eval(2, t)

    def jerk(self, t: float) -> tuple[float, float]:
        """:param t: time [s]. :return: (d3x/dt3 [m/s^3], d3y/dt3 [m/s^3])."""
        return self._eval(3, t)

    def sample(self, times: Sequence[float] | np.ndarray, order: int = 0) -> np.ndarray:
        """Vectorised evaluation.

        :param times: times [s], any shape ``S``.
        :param order: derivative order, 0 (position) to 5.
        :return: array of shape ``S + (2,)``: (x, y) or their ``order``-th time derivative [m/s^order].
        """
        if order not in range(6):
            raise ValueError(f"order must be in 0..5, got {order!r}")
        s = np.asarray(times, dtype=np.float64) - self.t_i
        cx = np.polyder(self.local_x_coefficients, order) if order else self.local_x_coefficients
        cy = np.polyder(self.local_y_coefficients, order) if order else self.local_y_coefficients
        return np.stack([np.polyval(cx, s), np.polyval(cy, s)], axis=-1)

    def waypoints(self, count: int = 50) -> np.ndarray:
        """Positions at ``count`` instants equally spaced in time, both ends included.

        :param count: number of waypoints [-], >= 2.
        :return: array of shape ``(count, 2)``: (x [m], y [m]).
        """
        if count < 2:
            raise ValueError(f"count must be >= 2, got {count!r}")
        return self.sample(np.linspace(self.t_i, self.t_t, count))

    def peak_abs(self, coordinate: str, order: int, t_from: float | None = None) -> float:
        """Exact ``max |d^order p/dt^order|`` over ``[t_i, t_t]`` (or over what remains of it from
        ``t_from``) for ``p`` = x or y.

        :param coordinate: ``"x"`` or ``"y"``.
        :param order: derivative order, 0 to 5.
        :param t_from: start of the interval [s], clipped to ``[t_i, t_t]``; ``None``: ``t_i``.
        :return: the peak magnitude [m/s^order].
        """
        if coordinate not in ("x", "y"):
            raise ValueError(f"coordinate must be 'x' or 'y', got {coordinate!r}")
        if order not in range(6):
            raise ValueError(f"order must be in 0..5, got {order!r}")
        c: Sequence[float] = self._cx if coordinate == "x" else self._cy
        for _ in range(order):
            c = _derivative(c)
        start = 0.0 if t_from is None else min(max(float(t_from) - self.t_i, 0.0), self.duration)
        return _peak_abs(c, self.duration, start)

    # ------------------------------------------------------------------------------------ path queries
    @property
    def x_increasing(self) -> bool:
        """Whether ``x(t)`` increases strictly on ``[t_i, t_t]`` (required by the path queries)."""
        return self._x_increasing

    @property
    def end_x(self) -> float:
        """``x(t_t)`` [m]."""
        return _horner(self._cx, self.duration)

    @property
    def start_x(self) -> float:
        """``x(t_i)`` [m]."""
        return self._cx[0]

    @property
    def end_y(self) -> float:
        """``y(t_t)`` [m]."""
        return _horner(self._cy, self.duration)

    @property
    def planned_speed(self) -> float:
        """``dx/dt(t_i)`` [m/s]: the longitudinal speed the reference starts with."""
        return self._dcx[0]

    def time_at_x(self, x: float) -> float:
        """The time at which the reference passes longitudinal position ``x``.

        Newton's method on the quintic, safeguarded by bisection; outside ``[x(t_i), x(t_t)]`` the
        end tangents are continued (``t = t_t + (x - x(t_t)) / x'(t_t)``).

        :param x: longitudinal position [m].
        :return: time [s].
        :raises ValueError: if ``x(t)`` is not strictly increasing on the manoeuvre.
        """
        if not self._x_increasing:
            raise ValueError("the reference's x(t) is not strictly increasing: no path y(x)")
        cx, dcx, h = self._cx, self._dcx, self.duration
        x = float(x)
        x0 = cx[0]
        if x <= x0:
            return self.t_i + (x - x0) / dcx[0]
        x1 = _horner(cx, h)
        if x >= x1:
            return self.t_t + (x - x1) / _horner(dcx, h)
        lo, hi = 0.0, h
        s = (x - x0) / (x1 - x0) * h
        for _ in range(30):
            f = _horner(cx, s) - x
            if f > 0.0:
                hi = s
            else:
                lo = s
            step = f / _horner(dcx, s)
            s_new = s - step
            if not lo <= s_new <= hi:
                s_new = 0.5 * (lo + hi)
            if abs(s_new - s) <= 1e-13 * h:
                s = s_new
                break
            s = s_new
        return self.t_i + s

    def y_at_x(self, x: float) -> float:
        """Lateral position of the reference *path* at longitudinal position ``x``.

        Inside the manoeuvre this is ``y(t(x))``; before ``x(t_i)`` and after ``x(t_t)`` the path is
        continued along the end tangents (slope ``y'/x'`` at that end: 0 for a lane change that ends
        at rest laterally, so the path continues as the target lane centre line).

        :param x: longitudinal position [m].
        :return: lateral position [m].
        :raises ValueError: if ``x(t)`` is not strictly increasing on the manoeuvre.
        """
        if not self._x_increasing:
            raise ValueError("the reference's x(t) is not strictly increasing: no path y(x)")
        x = float(x)
        cx, cy, h = self._cx, self._cy, self.duration
        if x <= cx[0]:
            return cy[0] + (x - cx[0]) * (cy[1] / cx[1])
        x1 = _horner(cx, h)
        if x >= x1:
            y1 = _horner(cy, h)
            return y1 + (x - x1) * (_horner(self._dcy, h) / _horner(self._dcx, h))
        return _horner(cy, self.time_at_x(x) - self.t_i)

    def path_function(self) -> Callable[[float], float]:
        """The path as a function ``x [m] -> y [m]`` (:meth:`y_at_x`), for :func:`lookahead_point`."""
        return self.y_at_x

    def __repr__(self) -> str:
        x0, y0 = self.position(self.t_i)
        x1, y1 = self.position(self.t_t)
        return (
            f"QuinticTrajectory(t=[{self.t_i:.3f}, {self.t_t:.3f}] s, "
            f"({x0:.2f}, {y0:.2f}) -> ({x1:.2f}, {y1:.2f}) m)"
        )


def comfortable_duration(
    start: Sequence[float],
    end_position: float,
    *,
    max_acceleration: float,
    max_jerk: float,
    min_duration: float,
    max_duration: float,
    resolution: float = 0.05,
) -> float:
    """Shortest duration on a grid for which a lateral quintic stays within comfort bounds.

    The quintic runs from ``start`` (lateral position, velocity, acceleration) to ``end_position``
    at rest (velocity and acceleration 0). Candidate durations are ``min_duration + k * resolution``
    up to ``max_duration``; the first whose exact peak ``|d2y/dt2|`` is ``<= max_acceleration`` and
    exact peak ``|d3y/dt3|`` is ``<= max_jerk`` is returned, ``max_duration`` if none is. For a
    rest-to-rest change of width ``W`` the peaks are ``10/sqrt(3) W/T^2`` and ``60 W/T^3``.

    :param start: (y [m], dy/dt [m/s], d2y/dt2 [m/s^2]) at the start.
    :param end_position: terminal lateral position [m].
    :param max_acceleration: design bound on the planned lateral acceleration [m/s^2], > 0.
    :param max_jerk: design bound on the planned lateral jerk [m/s^3], > 0.
    :param min_duration: shortest admissible duration [s], > 0.
    :param max_duration: longest admissible duration [s], >= ``min_duration``.
    :param resolution: grid step [s], > 0.
    :return: the duration [s].
    """
    s0 = _as_state("start", start)
    yt = float(end_position)
    for name, value in (
        ("end_position", yt),
        ("max_acceleration", max_acceleration),
        ("max_jerk", max_jerk),
        ("min_duration", min_duration),
        ("max_duration", max_duration),
        ("resolution", resolution),
    ):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if max_acceleration <= 0 or max_jerk <= 0 or min_duration <= 0 or resolution <= 0:
        raise ValueError("max_acceleration, max_jerk, min_duration and resolution must be > 0")
    if max_duration < min_duration:
        raise ValueError(f"max_duration ({max_duration}) must be >= min_duration ({min_duration})")
    steps = math.floor((max_duration - min_duration) / resolution + 1e-9)
    for k in range(steps + 1):
        duration = min_duration + k * resolution
        c = local_quintic_coefficients(duration, s0, (yt, 0.0, 0.0))
        dc = _derivative(c)
        ddc = _derivative(dc)
        if _peak_abs(ddc, duration) <= max_acceleration and _peak_abs(_derivative(ddc), duration) <= max_jerk:
            return duration
    return float(max_duration)


def path_speed_limit(planned_speed: float, planned_lateral_acceleration: float, limit: float) -> float:
    """Highest speed [m/s] at which a path planned for ``planned_speed`` keeps ``limit``.

    The ego tracks the path ``y(x)`` whatever its speed, and the lateral acceleration of a path
    scales with the square of the speed (``a_lat = v^2 y''(x)``, to first order in the heading): a
    path whose lateral acceleration is ``planned_lateral_acceleration`` at ``planned_speed`` gives
    ``limit`` at ``planned_speed sqrt(limit / planned_lateral_acceleration)``. Never below
    ``planned_speed`` (a path planned above ``limit``, an evasive abort, may be driven at its own
    speed); ``inf`` for a straight path.

    :param planned_speed: the longitudinal speed the path was planned with [m/s], >= 0.
    :param planned_lateral_acceleration: its peak lateral acceleration at that speed [m/s^2], >= 0.
    :param limit: the lateral acceleration not to exceed [m/s^2], > 0.
    :raises ValueError: for a negative speed or acceleration, or a limit <= 0.
    """
    if not planned_speed >= 0.0 or not planned_lateral_acceleration >= 0.0:
        raise ValueError(
            f"planned_speed ({planned_speed!r}) and planned_lateral_acceleration "
            f"({planned_lateral_acceleration!r}) must be >= 0"
        )
    if not limit > 0.0:
        raise ValueError(f"limit must be > 0 m/s^2, got {limit!r}")
    if planned_lateral_acceleration <= 1e-12:
        return math.inf
    return planned_speed * max(1.0, math.sqrt(limit / planned_lateral_acceleration))


def rest_to_rest_progress_time(fraction: float) -> float:
    """The normalised time ``tau`` in [0, 1] at which the rest-to-rest quintic
    ``10 tau^3 - 15 tau^4 + 6 tau^5`` (eq. (16) from rest to rest) has covered ``fraction`` of its
    width; over a path of length ``L`` in x that is the point ``tau L`` (bisection to 1e-12).

    :param fraction: the covered part of the width, in [0, 1].
    :raises ValueError: for a fraction outside [0, 1] (or NaN).
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must be in [0, 1], got {fraction!r}")
    low, high = 0.0, 1.0
    while high - low > 1e-12:
        tau = 0.5 * (low + high)
        if tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau) < fraction:
            low = tau
        else:
            high = tau
    return 0.5 * (low + high)
