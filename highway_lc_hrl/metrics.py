"""Episode metrics (safety, comfort, lane-change timing) and their aggregation over episodes.

Three layers, each usable on its own:

1. **Pure functions on numbers and arrays** (the definitions, testable on hand-built values):
   :func:`time_to_collision`, :func:`footprint_half_extents`, :func:`longitudinal_gap`,
   :func:`lateral_overlap`, :func:`instant_safety`, :func:`finite_difference_acceleration`,
   :func:`lateral_acceleration_from_positions`, :func:`moving_average_jerk`, :func:`peak_abs`,
   :func:`peak_deceleration`, :func:`time_average`,
   and the statistics :func:`student_t_quantile`, :func:`mean_confidence_interval`,
   :func:`wilson_interval`.
2. **Recording one episode**: :class:`EpisodeRecorder` reads the unwrapped env's state after
   ``reset`` and after every ``step`` (and, with ``per_frame=True``, after every simulation frame)
   and produces an :class:`EpisodeMetrics`; :func:`run_episode` drives a whole episode with a policy.
3. **Aggregation**: :func:`aggregate` (mean with a Student t interval, rates with a Wilson interval,
   NaN-aware), :func:`format_markdown_table`, :meth:`EpisodeMetrics.as_row` / :func:`write_csv`, and
   :func:`json_safe` for a strict-JSON ``metrics.json``.

Every definition (units, resolution, which episodes a mean is taken over) is in
``docs/paper-mapping.md`` (section "Evaluation metrics"); the short version:

- The road is the project's straight road along +x: the world x is the longitudinal and the world y
  the lateral coordinate.
- Safety (TTC, gaps) uses the vehicles' footprints: each rectangle (length L, width W, heading h) is
  replaced by its axis-aligned bounding box, half extents ``L/2 |cos h| + W/2 |sin h|`` (x) and
  ``L/2 |sin h| + W/2 |cos h|`` (y). Two vehicles *overlap laterally* when their boxes' y intervals
  overlap, so during a lane change the ego is in conflict with the vehicles of both lanes.
- Safety is sampled after every env step (control steps; macro-step boundaries in the decision
  env) or, with ``per_frame=True``, after every simulation frame.
- Comfort peaks come from the ego telemetry (per simulation frame, any env) when the env config has
  ``record_trajectory=True``, else from the recorder's own samples of the ego's centre (identical
  at frame resolution, smoothed at macro-step spacing).
- Undefined values are NaN (e.g. the lane-change duration of an episode without a completed lane
  change); a minimum TTC without any closing, laterally overlapping vehicle is ``inf``.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, SupportsFloat

import numpy as np

if TYPE_CHECKING:
    import gymnasium as gym

#: ISO 11270 comfort limits (see ``platform-notes.md``): lateral acceleration [m/s^2], lateral jerk
#: (0.5 s moving average) [m/s^3], longitudinal deceleration [m/s^2].
ISO_LATERAL_ACCELERATION = 3.0
ISO_LATERAL_JERK = 5.0
ISO_LONGITUDINAL_DECELERATION = 3.0
#: ISO 11270 moving-average window of the lateral jerk [s].
JERK_WINDOW = 0.5
#: Default critical time-to-collision of the ``ttc_below_threshold_rate`` [s].
DEFAULT_TTC_THRESHOLD = 1.5

_NAN = float("nan")
_INF = float("inf")
FloatArray = np.ndarray


# ====================================================================================== safety


def time_to_collision(gap: float, v_rear: float, v_front: float) -> float:
    """Time to collision of two vehicles in the same lane (or overlapping laterally) [s].

    ``gap / (v_rear - v_front)`` when the rear vehicle closes in, ``inf`` when it does not, and 0 when
    the footprints already touch or overlap (``gap <= 0``).

    :param gap: bumper-to-bumper distance [m] (front of the rear vehicle to the rear of the front one).
    :param v_rear: longitudinal speed of the rear vehicle [m/s].
    :param v_front: longitudinal speed of the front vehicle [m/s].
    :return: TTC [s], in ``[0, inf]``.
    """
    if gap <= 0.0:
        return 0.0
    closing = v_rear - v_front
    return gap / closing if closing > 0.0 else _INF


def footprint_half_extents(length: float, width: float, heading: float) -> tuple[float, float]:
    """Half extents of the axis-aligned box around a rotated rectangle.

    :param length: vehicle length [m].
    :param width: vehicle width [m].
    :param heading: heading relative to the road (+x) [rad].
    :return: (half extent along x [m], half extent along y [m]).
    """
    c, s = abs(math.cos(heading)), abs(math.sin(heading))
    return 0.5 * length * c + 0.5 * width * s, 0.5 * length * s + 0.5 * width * c


def longitudinal_gap(x_a: float, half_x_a: float, x_b: float, half_x_b: float) -> float:
    """Bumper-to-bumper distance along x between two boxes [m]; negative when they overlap along x.

    :param x_a: centre x of box a [m].
    :param half_x_a: half extent of box a along x [m].
    :param x_b: centre x of box b [m].
    :param half_x_b: half extent of box b along x [m].
    """
    return abs(x_b - x_a) - half_x_a - half_x_b


def lateral_overlap(y_a: float, half_y_a: float, y_b: float, half_y_b: float) -> bool:
    """Whether two boxes' y intervals overlap (touching edges do not count).

    :param y_a: centre y of box a [m].
    :param half_y_a: half extent of box a along y [m].
    :param y_b: centre y of box b [m].
    :param half_y_b: half extent of box b along y [m].
    """
    return abs(y_a - y_b) < half_y_a + half_y_b


class VehicleState(NamedTuple):
    """What the safety measures need of one vehicle (road frame: x along the road, y lateral).

    :param x: centre x [m].
    :param y: centre y [m].
    :param speed: speed [m/s].
    :param heading: heading [rad].
    :param length: length [m].
    :param width: width [m].
    """

    x: float
    y: float
    speed: float
    heading: float
    length: float = 5.0
    width: float = 2.0

    @property
    def vx(self) -> float:
        """Longitudinal speed ``speed cos(heading)`` [m/s] (highway-env's velocity, no slip angle)."""
        return self.speed * math.cos(self.heading)


class SafetySample(NamedTuple):
    """Safety measures of the ego at one instant.

    :param ttc: minimum TTC to a laterally overlapping vehicle ahead or behind [s] (``inf`` if none
        is closing).
    :param gap: minimum bumper-to-bumper distance to a laterally overlapping vehicle [m] (NaN if none
        overlaps laterally; negative when the boxes overlap).
    :param centre_distance: minimum Euclidean centre-to-centre distance to any vehicle [m] (NaN if
        there is no other vehicle).
    """

    ttc: float
    gap: float
    centre_distance: float


def instant_safety(ego: VehicleState, others: Iterable[VehicleState]) -> SafetySample:
    """TTC, gap and centre distance of the ego to the other vehicles at one instant.

    For every other vehicle whose footprint box overlaps the ego's laterally: the bumper-to-bumper
    gap along x, and the TTC with the vehicle behind as the rear one (the ego if the other is ahead,
    i.e. has the larger centre x). The centre distance is taken over all vehicles.

    :param ego: the ego.
    :param others: every other vehicle.
    """
    ego_hx, ego_hy = footprint_half_extents(ego.length, ego.width, ego.heading)
    ego_vx = ego.vx
    ttc, gap, centre = _INF, _INF, _INF
    for other in others:
        centre = min(centre, math.hypot(other.x - ego.x, other.y - ego.y))
        hx, hy = footprint_half_extents(other.length, other.width, other.heading)
        if not lateral_overlap(ego.y, ego_hy, other.y, hy):
            continue
        g = longitudinal_gap(ego.x, ego_hx, other.x, hx)
        gap = min(gap, g)
        if other.x >= ego.x:
            ttc = min(ttc, time_to_collision(g, ego_vx, other.vx))
        else:
            ttc = min(ttc, time_to_collision(g, other.vx, ego_vx))
    return SafetySample(ttc, gap if math.isfinite(gap) else _NAN, centre if math.isfinite(centre) else _NAN)


# ==================================================================================== kinematics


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


# ==================================================================================== statistics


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


# ===================================================================================== episodes


@dataclass(frozen=True)
class EpisodeMetrics:
    """The metrics of one episode (definitions in ``docs/paper-mapping.md`` (section "Evaluation metrics")).

    :param seed: the reset seed, if known.
    :param env_id: the env's registered id, if known.
    :param steps: env steps taken (decisions in the decision env).
    :param control_steps: control steps simulated.
    :param episode_length: simulated time [s] (control steps / policy_frequency).
    :param episode_return: sum of the rewards the env returned (undiscounted over env steps).
    :param terminated: the last step's ``terminated``.
    :param truncated: the last step's ``truncated``.
    :param collision: whether the ego crashed.
    :param reached_end: whether the ego's centre passed the end of the segment.
    :param lane_change_started: whether a lane-change execution started.
    :param lane_change_completed: whether the lane change completed.
    :param lane_change_success: completed and no collision.
    :param aborts: number of aborted lane-change executions.
    :param lane_change_start_time: time of the first execution start [s]; NaN if none.
    :param lane_change_duration: start of the execution that completed to its completion [s];
        NaN if not completed.
    :param lane_change_total_duration: first execution start to completion [s], aborted attempts
        included; NaN if not completed.
    :param time_to_complete: episode start to completion [s]; NaN if not completed.
    :param peak_lateral_acceleration: peak |lateral acceleration| [m/s^2].
    :param peak_lateral_jerk: peak |lateral jerk|, 0.5 s moving average [m/s^3].
    :param peak_longitudinal_deceleration: maximum braking [m/s^2] (positive; 0 if never braked).
    :param min_ttc: minimum TTC to a laterally overlapping vehicle [s]; ``inf`` if never closing.
    :param min_gap: minimum bumper-to-bumper gap to a laterally overlapping vehicle [m]; negative
        when footprints overlap; NaN if no vehicle ever overlapped laterally.
    :param min_centre_distance: minimum centre-to-centre distance to any vehicle [m].
    :param mean_speed: time-averaged ego speed [m/s].
    :param comfort_source: where the comfort peaks come from: ``telemetry`` (per frame, vehicle
        frame), ``frames`` or ``steps`` (recorder samples of the centre, road frame).
    :param safety_interval: median interval between the safety samples [s] (their resolution).
    :param at_fault_collision: the ego crashed and the fault rule
        (:mod:`highway_lc_hrl.safety.fault`) puts it at fault.
    :param collision_role: role of the vehicle the ego collided with ("" without a collision).
    :param collision_kind: ``front``, ``rear``, ``lateral`` or ``stopped_ego`` ("" without one).
    """

    seed: int | None
    env_id: str | None
    steps: int
    control_steps: int
    episode_length: float
    episode_return: float
    terminated: bool
    truncated: bool
    collision: bool
    reached_end: bool
    lane_change_started: bool
    lane_change_completed: bool
    lane_change_success: bool
    aborts: int
    lane_change_start_time: float
    lane_change_duration: float
    lane_change_total_duration: float
    time_to_complete: float
    peak_lateral_acceleration: float
    peak_lateral_jerk: float
    peak_longitudinal_deceleration: float
    min_ttc: float
    min_gap: float
    min_centre_distance: float
    mean_speed: float
    comfort_source: str
    safety_interval: float
    at_fault_collision: bool = False
    collision_role: str = ""
    collision_kind: str = ""

    def as_row(self) -> dict[str, Any]:
        """Flat dict in field order, for a CSV row (NaN and inf kept as floats)."""
        return asdict(self)

    def as_json_dict(self) -> dict[str, Any]:
        """Strict-JSON dict (see :func:`json_safe`)."""
        result: dict[str, Any] = json_safe(asdict(self))
        return result


#: Column order of :meth:`EpisodeMetrics.as_row`.
CSV_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(EpisodeMetrics))


def json_safe(value: Any) -> Any:
    """Copy of a nested dict / list structure that ``json.dumps(..., allow_nan=False)`` accepts.

    NaN becomes ``None``; ``+inf`` / ``-inf`` become the strings ``"inf"`` / ``"-inf"``; numpy
    scalars become Python numbers; tuples become lists.

    :param value: the structure.
    """
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        if math.isnan(value):
            return None
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
    return value


def write_csv(path: str | Path, episodes: Iterable[EpisodeMetrics]) -> Path:
    """Write one row per episode (header :data:`CSV_FIELDS`; NaN as ``nan``, inf as ``inf``).

    :param path: output file.
    :param episodes: the episodes.
    :return: the path written.
    """
    out = Path(path)
    with out.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(CSV_FIELDS))
        writer.writeheader()
        for episode in episodes:
            writer.writerow(episode.as_row())
    return out


class EpisodeRecorder:
    """Collects what :class:`EpisodeMetrics` needs while an episode of a lane-change env runs.

    Usage::

        recorder = EpisodeRecorder(env)
        obs, info = env.reset(seed=seed)
        recorder.reset(obs, info)
        while not recorder.done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            recorder.step(obs, reward, terminated, truncated, info)
        metrics = recorder.metrics()

    It reads ``env.unwrapped`` (any registered id, through any wrappers, the decision env's macro
    step included). A *sample* (time, ego centre and speed, TTC / gap / centre distance) is taken
    after ``reset`` and after every ``step``: at control rate in the control-rate envs, at
    macro-step boundaries (every ``decision_period`` control steps) in ``lane-change-decision-v0``.
    With ``per_frame=True`` a sample is taken after every simulation frame instead, through a
    per-instance hook on ``env.unwrapped.road.step`` (installed at :meth:`reset`, removed when the
    episode ends or by :meth:`detach`; the class is not modified).

    Lane-change times are read from the ego (``lane_change_start_time`` / ``lane_change_end_time``,
    frame resolution) and the env (``lane_change_start_step``), so they are exact at any sampling.

    :param env: a lane-change env, possibly wrapped.
    :param per_frame: sample after every simulation frame.
    :param jerk_window: moving-average window of the lateral jerk [s].
    :param seed: stored in the metrics.
    :raises TypeError: if ``env.unwrapped`` is not a lane-change env of this package.
    """

    def __init__(
        self,
        env: gym.Env,
        *,
        per_frame: bool = False,
        jerk_window: float = JERK_WINDOW,
        seed: int | None = None,
    ) -> None:
        from highway_lc_hrl.envs.base import LaneChangeBaseEnv

        base = env.unwrapped
        if not isinstance(base, LaneChangeBaseEnv):
            raise TypeError(
                f"EpisodeRecorder needs a highway_lc_hrl lane-change env, got {type(base).__name__}"
            )
        if not jerk_window > 0.0:
            raise ValueError(f"jerk_window must be > 0, got {jerk_window!r}")
        self.env = env
        self.base: Any = base
        self.per_frame = bool(per_frame)
        self.jerk_window = float(jerk_window)
        self.seed = seed
        spec = getattr(env, "spec", None) or getattr(base, "spec", None)
        self.env_id: str | None = spec.id if spec is not None else None
        self._hooked_road: Any = None
        self._started = False
        self._clear()

    # ----------------------------------------------------------------------------------- recording
    def _clear(self) -> None:
        self.times: list[float] = []
        self.xs: list[float] = []
        self.ys: list[float] = []
        self.headings: list[float] = []
        self.speeds: list[float] = []
        self.ttcs: list[float] = []
        self.gaps: list[float] = []
        self.centre_distances: list[float] = []
        self._crash_sample: int | None = None
        self._ego: Any = None
        self._road: Any = None
        self.steps = 0
        self.episode_return = 0.0
        self.terminated = False
        self.truncated = False
        self._completion: tuple[float, float] | None = None  # (attempt start, end) [s]

    @property
    def done(self) -> bool:
        """Whether the episode ended (terminated or truncated)."""
        return self.terminated or self.truncated

    def reset(self, obs: Any = None, info: Mapping[str, Any] | None = None) -> None:
        """Start a new episode; call it right after ``env.reset``.

        :param obs: the reset observation (unused; for symmetry with ``env.reset``).
        :param info: the reset info (unused).
        """
        self.detach()
        self._clear()
        self._started = True
        self._ego = self.base.vehicle
        self._road = self.base.road
        self._sample()
        if self.per_frame:
            self._install_hook(self._road)

    def step(
        self,
        obs: Any = None,
        reward: SupportsFloat = 0.0,
        terminated: bool = False,
        truncated: bool = False,
        info: Mapping[str, Any] | None = None,
    ) -> None:
        """Record one env step; call it right after ``env.step`` with what it returned.

        :param obs: the observation (unused).
        :param reward: the reward (summed into ``episode_return``).
        :param terminated: the step's ``terminated``.
        :param truncated: the step's ``truncated``.
        :param info: the step's info (unused: the recorder reads the env).
        :raises RuntimeError: before :meth:`reset`, after the episode ended, or if the env was reset
            without calling :meth:`reset`.
        """
        if not self._started:
            raise RuntimeError("call EpisodeRecorder.reset() after env.reset() first")
        if self.done:
            raise RuntimeError("the episode already ended; call EpisodeRecorder.reset() for a new one")
        if self.base.vehicle is not self._ego or self.base.road is not self._road:
            raise RuntimeError("the env was reset without EpisodeRecorder.reset()")
        self.steps += 1
        self.episode_return += float(reward)
        self.terminated, self.truncated = bool(terminated), bool(truncated)
        if not self.per_frame:
            self._sample()
        if self._completion is None and self.base.lane_change_completed:
            ego = self._ego
            end = ego.lane_change_end_time
            start = ego.lane_change_start_time
            self._completion = (
                self._snap(float(start)) if start is not None else _NAN,
                self._snap(float(end)) if end is not None else _NAN,
            )
        if self.done:
            self.detach()

    def _sample(self) -> None:
        ego = self._ego
        state = VehicleState(
            float(ego.position[0]),
            float(ego.position[1]),
            float(ego.speed),
            float(ego.heading),
            float(ego.LENGTH),
            float(ego.WIDTH),
        )
        others = [
            VehicleState(
                float(v.position[0]),
                float(v.position[1]),
                float(v.speed),
                float(v.heading),
                float(v.LENGTH),
                float(v.WIDTH),
            )
            for v in self._road.vehicles
            if v is not ego
        ]
        safety = instant_safety(state, others)
        self.times.append(self._snap(float(ego.time)))
        self.xs.append(state.x)
        self.ys.append(state.y)
        self.headings.append(state.heading)
        self.speeds.append(state.speed)
        self.ttcs.append(safety.ttc)
        self.gaps.append(safety.gap)
        self.centre_distances.append(safety.centre_distance)
        if self._crash_sample is None and bool(ego.crashed):
            self._crash_sample = len(self.times) - 1

    def _snap(self, t: float) -> float:
        """A time on the simulation-frame grid (removes the rounding of the ego's summed ``dt``)."""
        frequency = float(self.base.config["simulation_frequency"])
        return round(t * frequency) / frequency

    def _install_hook(self, road: Any) -> None:
        original = road.step

        def step_then_sample(dt: float) -> None:
            original(dt)
            self._sample()

        road.step = step_then_sample  # instance attribute: shadows the class method on this road only
        self._hooked_road = road

    def detach(self) -> None:
        """Remove the per-frame hook, if installed (idempotent)."""
        if self._hooked_road is not None:
            vars(self._hooked_road).pop("step", None)
            self._hooked_road = None

    def samples(self) -> dict[str, FloatArray]:
        """The recorder's samples, one entry per sample: ``t`` [s], ``x``, ``y`` [m], ``heading``
        [rad], ``speed`` [m/s], ``ttc`` [s], ``gap`` and ``centre_distance`` [m]."""
        return {
            "t": np.asarray(self.times, dtype=np.float64),
            "x": np.asarray(self.xs, dtype=np.float64),
            "y": np.asarray(self.ys, dtype=np.float64),
            "heading": np.asarray(self.headings, dtype=np.float64),
            "speed": np.asarray(self.speeds, dtype=np.float64),
            "ttc": np.asarray(self.ttcs, dtype=np.float64),
            "gap": np.asarray(self.gaps, dtype=np.float64),
            "centre_distance": np.asarray(self.centre_distances, dtype=np.float64),
        }

    # ------------------------------------------------------------------------------------- results
    def _comfort(self, collision: bool) -> tuple[float, float, float, float, str]:
        """(peak lateral acceleration, peak averaged lateral jerk, peak deceleration, mean speed,
        source)."""
        telemetry = getattr(self._ego, "telemetry", None)
        if telemetry is not None and len(telemetry) > 0:
            a = telemetry.as_arrays()
            t, lat, acc, speed = a["t"], a["lateral_acceleration"], a["acceleration"], a["speed"]
            end = len(t)
            if collision:
                end = _pre_crash_frames(acc, speed, a["steering"])
            jerk = moving_average_jerk(t[:end], lat[:end], self.jerk_window)
            frame = 1.0 / float(self.base.config["simulation_frequency"])
            if abs(t[0] - self.times[0] - frame) < 0.5 * frame:  # the reset state, then frame 1
                mean_speed = time_average(
                    np.concatenate([[self.times[0]], t]), np.concatenate([[self.speeds[0]], speed])
                )
            else:
                mean_speed = time_average(t, speed)
            return (
                peak_abs(lat[:end]),
                peak_abs(jerk),
                peak_deceleration(acc[:end]),
                mean_speed,
                "telemetry",
            )
        s = self.samples()
        t, y, v = s["t"], s["y"], s["speed"]
        mean_speed = time_average(t, v)
        end_pos = end_speed = len(t)
        if self._crash_sample is not None:
            c = self._crash_sample
            # The crash sample's position holds highway-env's impact displacement: not a motion.
            end_pos = c
            # Its speed is a real motion if the last interval is one frame; later frames brake a
            # crashed vehicle at -speed.
            frames = int(self.base.config["simulation_frequency"])
            one_frame = c >= 1 and round((t[c] - t[c - 1]) * frames) <= 1
            end_speed = c + 1 if one_frame else c
        lat = lateral_acceleration_from_positions(
            t[:end_pos], s["x"][:end_pos], y[:end_pos], s["heading"][:end_pos]
        )
        jerk = moving_average_jerk(t[:end_pos], lat, self.jerk_window)
        tv, vv = t[:end_speed], v[:end_speed]
        acc = np.diff(vv) / np.diff(tv) if tv.size >= 2 else np.empty(0)
        return (
            peak_abs(lat),
            peak_abs(jerk),
            peak_deceleration(acc),
            mean_speed,
            "frames" if self.per_frame else "steps",
        )

    def metrics(self) -> EpisodeMetrics:
        """The episode's metrics (of the part recorded so far if it has not ended).

        :raises RuntimeError: before :meth:`reset`.
        """
        if not self._started or not self.times:
            raise RuntimeError("call EpisodeRecorder.reset() after env.reset() first")
        base = self.base
        ego = self._ego
        policy_frequency = float(base.config["policy_frequency"])
        collision = bool(ego.crashed)
        completed = bool(base.lane_change_completed)
        start_step = base.lane_change_start_step
        first_start = float(start_step) / policy_frequency if start_step is not None else _NAN
        if self._completion is not None:
            attempt_start, end = self._completion
            duration = self._snap(end - attempt_start)
            total = self._snap(end - first_start)
            to_complete = end
        else:
            duration = total = to_complete = _NAN
        peak_lat, peak_jerk, peak_dec, mean_speed, source = self._comfort(collision)
        record = getattr(base, "collision", None) if collision else None
        ttc = np.asarray(self.ttcs, dtype=np.float64)
        interval = float(np.median(np.diff(self.times))) if len(self.times) >= 2 else _NAN
        return EpisodeMetrics(
            seed=self.seed,
            env_id=self.env_id,
            steps=self.steps,
            control_steps=int(base.control_steps),
            episode_length=float(base.time),
            episode_return=self.episode_return,
            terminated=self.terminated,
            truncated=self.truncated,
            collision=collision,
            reached_end=bool(base.reached_end),
            lane_change_started=bool(base.lane_change_started),
            lane_change_completed=completed,
            lane_change_success=completed and not collision,
            aborts=int(base.lane_change_aborts),
            lane_change_start_time=first_start,
            lane_change_duration=duration,
            lane_change_total_duration=total,
            time_to_complete=to_complete,
            peak_lateral_acceleration=peak_lat,
            peak_lateral_jerk=peak_jerk,
            peak_longitudinal_deceleration=peak_dec,
            min_ttc=float(np.min(ttc)),
            min_gap=_nanmin(self.gaps),
            min_centre_distance=_nanmin(self.centre_distances),
            mean_speed=mean_speed,
            comfort_source=source,
            safety_interval=interval,
            at_fault_collision=bool(collision and record is not None and record.at_fault),
            collision_role="" if record is None else record.role,
            collision_kind="" if record is None else record.kind,
        )


def _nanmin(values: Sequence[float]) -> float:
    v = np.asarray(values, dtype=np.float64)
    v = v[~np.isnan(v)]
    return float(np.min(v)) if v.size else _NAN


def _pre_crash_frames(acceleration: FloatArray, speed: FloatArray, steering: FloatArray) -> int:
    """Number of telemetry frames before the trailing frames of a crashed vehicle.

    highway-env brakes a crashed vehicle with ``acceleration = -speed`` and zero steering
    (``Vehicle.clip_actions``); those frames (after the crash frame, within its control step) are
    dropped from the comfort peaks. Frame ``k`` is such a frame when ``a_k == -v_{k-1}`` exactly
    and ``steering_k == 0``.
    """
    end = len(acceleration)
    while end >= 2 and steering[end - 1] == 0.0 and acceleration[end - 1] == -speed[end - 2]:
        end -= 1
    return end


#: A policy: a callable ``observation -> action`` or an object with SB3-style ``predict``.
Policy = Any


def _act(policy: Policy, obs: Any) -> Any:
    predict = getattr(policy, "predict", None)
    if callable(predict):
        action, _ = predict(obs, deterministic=True)
        return action
    if callable(policy):
        return policy(obs)
    raise TypeError(f"policy must be callable or have predict(obs, deterministic=True), got {policy!r}")


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int | None = None,
    *,
    per_frame: bool = False,
    options: dict[str, Any] | None = None,
) -> EpisodeMetrics:
    """Run one episode with ``policy`` and return its metrics.

    :param env: a lane-change env, possibly wrapped (left open).
    :param policy: a callable ``observation -> action``, or an object with SB3's
        ``predict(observation, deterministic=True) -> (action, state)`` (preferred when both exist).
    :param seed: the reset seed.
    :param per_frame: sample the safety measures every simulation frame (see :class:`EpisodeRecorder`).
    :param options: reset options.
    """
    recorder = EpisodeRecorder(env, per_frame=per_frame, seed=seed)
    obs, info = env.reset(seed=seed, options=options)
    recorder.reset(obs, info)
    try:
        while not recorder.done:
            obs, reward, terminated, truncated, info = env.step(_act(policy, obs))
            recorder.step(obs, float(reward), bool(terminated), bool(truncated), info)
    finally:
        recorder.detach()
    return recorder.metrics()


# =================================================================================== aggregation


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
    _MeanSpec("min_ttc", "s", "episodes with a finite minimum TTC"),
    _MeanSpec("min_gap", "m", "episodes with a laterally overlapping vehicle"),
    _MeanSpec("min_centre_distance", "m", "episodes with another vehicle"),
    _MeanSpec("mean_speed", "m/s", "all episodes"),
    _MeanSpec("episode_length", "s", "all episodes"),
    _MeanSpec("episode_return", "-", "all episodes"),
)


def _exceeds(value: float, limit: float) -> bool | None:
    return None if math.isnan(value) else value > limit


def _rate_specs(ttc_threshold: float) -> tuple[_RateSpec, ...]:
    return (
        _RateSpec("collision_rate", lambda m: m.collision, "all episodes"),
        _RateSpec(
            "at_fault_collision_rate",
            lambda m: m.at_fault_collision,
            "all episodes (collisions the fault rule puts on the ego)",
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
