"""Responsibility-Sensitive Safety (RSS): closed-form safe distances, as pure functions.

After Shalev-Shwartz, Shammah and Shashua, "On a Formal Model of Safe and Scalable Self-driving
Cars" (2017, arXiv 1708.06374), Definitions 1 (longitudinal), 7 (lateral) and 8-11 (dangerous
situation, proper response). Numbers in, numbers out: no highway-env, no env. The parameters and
their defaults are :class:`RSSParameters` (config key ``rss``); ``docs/paper-mapping.md`` has the
sensitivity check behind the defaults.

Conventions: longitudinal speeds are along the lane [m/s], >= 0 for same-direction traffic.
Lateral positions and speeds are along one lateral axis that points **from car 1 to car 2**
(car 1 is the one on the negative side): a positive lateral speed of car 1, or a negative one of
car 2, closes the lateral distance. Distances are between footprints (bumper to bumper, side to
side), not between centres.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True, slots=True)
class RSSParameters:
    """The RSS parameters (config ``rss``; every value > 0 except the margin, >= 0).

    :param response_time: rho [s]: how long a car may keep accelerating before it responds.
    :param max_acceleration: a_max,accel [m/s^2]: longitudinal acceleration during rho.
    :param min_braking: a_min,brake [m/s^2]: braking the rear car guarantees after rho (and the
        deceleration of the ego's proper response).
    :param max_braking: a_max,brake [m/s^2]: the hardest braking of the front car.
    :param lateral_fluctuation_margin: mu [m]: lateral margin for lateral fluctuation.
    :param lateral_max_acceleration: a^lat_max,accel [m/s^2]: lateral acceleration during rho.
    :param lateral_min_braking: a^lat_min,brake [m/s^2]: lateral braking after rho.
    """

    response_time: float = 0.5
    max_acceleration: float = 2.0
    min_braking: float = 5.0
    max_braking: float = 5.0
    lateral_fluctuation_margin: float = 0.2
    lateral_max_acceleration: float = 0.5
    lateral_min_braking: float = 1.0

    @classmethod
    def from_config(cls, values: Mapping[str, Any]) -> RSSParameters:
        """The parameters of a validated ``rss`` config dict."""
        return cls(**{k: float(v) for k, v in values.items()})


def longitudinal_safe_distance(v_rear: float, v_front: float, p: RSSParameters) -> float:
    """RSS Definition 1: the smallest safe gap [m] between a rear and a front car, same direction.

    ``[v_r rho + a_acc rho^2 / 2 + (v_r + rho a_acc)^2 / (2 b_min) - v_f^2 / (2 b_max)]_+``: the rear
    car accelerates at ``a_acc`` for ``rho`` and then brakes at ``b_min``, the front car brakes at
    ``b_max`` from the start; both stop without contact.

    :param v_rear: longitudinal speed of the rear car [m/s], >= 0.
    :param v_front: longitudinal speed of the front car [m/s], >= 0.
    :param p: the RSS parameters.
    """
    return max(0.0, _unclipped_safe_distance(max(0.0, v_rear), max(0.0, v_front), p))


def _unclipped_safe_distance(v_r: float, v_f: float, p: RSSParameters) -> float:
    """Definition 1's expression before ``[.]_+`` [m] (negative when the front car is much faster)."""
    rho = p.response_time
    v_after = v_r + rho * p.max_acceleration
    return (
        v_r * rho
        + 0.5 * p.max_acceleration * rho * rho
        + v_after * v_after / (2.0 * p.min_braking)
        - v_f * v_f / (2.0 * p.max_braking)
    )


def _lateral_travel(v: float, v_rho: float, p: RSSParameters) -> float:
    # Signed lateral displacement of a car that moves at v, accelerates (towards the other car) for
    # rho to v_rho and then brakes its lateral speed to zero at a_lat_min_brake.
    return 0.5 * (v + v_rho) * p.response_time + v_rho * abs(v_rho) / (2.0 * p.lateral_min_braking)


def lateral_safe_distance(v1: float, v2: float, p: RSSParameters) -> float:
    """RSS Definition 7: the smallest safe lateral distance [m] between car 1 and car 2.

    ``mu + [(v1 + v1r) rho / 2 + v1r |v1r| / (2 b) - ((v2 + v2r) rho / 2 - v2r |v2r| / (2 b))]_+``
    with ``v1r = v1 + rho a_lat_acc``, ``v2r = v2 - rho a_lat_acc`` and ``b = a_lat_min_brake``: both
    cars move towards each other at up to ``a_lat_acc`` during rho, then brake laterally to zero.
    The paper writes ``v1r^2`` and ``v2r^2``; the signed ``v |v|`` (the displacement of the braking
    phase) is the same when each car closes in, and does not count a car moving away as closing.

    :param v1: lateral speed of car 1 [m/s], positive towards car 2.
    :param v2: lateral speed of car 2 [m/s], positive away from car 1.
    :param p: the RSS parameters.
    """
    v1_rho = v1 + p.response_time * p.lateral_max_acceleration
    v2_rho = v2 - p.response_time * p.lateral_max_acceleration
    closing = _lateral_travel(v1, v1_rho, p) - _lateral_travel(v2, v2_rho, p)
    return p.lateral_fluctuation_margin + max(0.0, closing)


def longitudinal_gap(s_a: float, length_a: float, s_b: float, length_b: float) -> float:
    """Bumper-to-bumper gap [m] between two cars on one lane axis; negative when they overlap.

    :param s_a: longitudinal centre of car a [m].
    :param length_a: length of car a [m].
    :param s_b: longitudinal centre of car b [m].
    :param length_b: length of car b [m].
    """
    return abs(s_b - s_a) - 0.5 * (length_a + length_b)


def lateral_gap(y_a: float, width_a: float, y_b: float, width_b: float) -> float:
    """Side-to-side gap [m] between two cars on one lateral axis; negative when they overlap.

    :param y_a: lateral centre of car a [m].
    :param width_a: width of car a [m].
    :param y_b: lateral centre of car b [m].
    :param width_b: width of car b [m].
    """
    return abs(y_b - y_a) - 0.5 * (width_a + width_b)


def is_dangerous(lon_gap: float, d_lon: float, lat_gap: float, d_lat: float) -> bool:
    """RSS Definition 8: a situation is dangerous when both distances are below their safe values.

    :param lon_gap: longitudinal gap [m] (negative when the cars are side by side).
    :param d_lon: longitudinal safe distance [m].
    :param lat_gap: lateral gap [m].
    :param d_lat: lateral safe distance [m].
    """
    return lon_gap < d_lon and lat_gap < d_lat


def required_deceleration(gap: float, v_rear: float, v_front: float, front_deceleration: float) -> float:
    """The constant deceleration [m/s^2] the rear car needs to avoid a front car that keeps its
    present deceleration (no response time: what an automatic emergency brake compares with).

    The larger of: stopping behind the front car once both stopped,
    ``v_r^2 / (2 (gap + v_f^2 / (2 d_f)))`` (when the front car brakes, ``d_f > 0``), and not
    touching it while both still move, ``d_f + (v_r - v_f)^2 / (2 gap)`` (when closing in). ``inf``
    when the cars already touch (``gap <= 0``) and the rear car is closing in.

    :param gap: bumper-to-bumper gap [m].
    :param v_rear: rear car speed [m/s], >= 0.
    :param v_front: front car speed [m/s], >= 0.
    :param front_deceleration: the front car's present deceleration d_f [m/s^2] (negative when it
        accelerates).
    """
    v_r, v_f = max(0.0, v_rear), max(0.0, v_front)
    closing = v_r - v_f
    if gap <= 0.0:
        return math.inf if closing > 0.0 or v_r > 0.0 else 0.0
    needed = 0.0
    d_f = front_deceleration
    if d_f > 0.0:
        needed = v_r * v_r / (2.0 * (gap + v_f * v_f / (2.0 * d_f)))
    if closing > 0.0:
        needed = max(needed, max(d_f, 0.0) + closing * closing / (2.0 * gap))
    return needed


def proper_response_acceleration(p: RSSParameters, lowest: float) -> float:
    """The rear car's longitudinal proper response (Definition 9) [m/s^2]: brake at ``b_min``.

    :param p: the RSS parameters.
    :param lowest: the lowest acceleration the actuator can command [m/s^2].
    :raises ValueError: if the actuator cannot brake at ``b_min`` (``lowest > -b_min``).
    """
    if lowest > -p.min_braking:
        raise ValueError(
            f"rss.min_braking {p.min_braking} m/s^2 exceeds the actuator's braking {-lowest} m/s^2 "
            "(acceleration_range): the proper response would be unachievable"
        )
    return -p.min_braking


def braking_onset_keeps_distance(
    gap: float,
    v_rear: float,
    v_front: float,
    acceleration: float,
    rate: float,
    step: float,
    p: RSSParameters,
    front_deceleration: float = 0.0,
    margin: float = 0.0,
) -> bool:
    """Whether a rear car that applies ``acceleration`` for one ``step`` and then lowers it at
    ``rate`` down to the proper response ``-b_min`` stays at least ``margin`` beyond the RSS
    longitudinal distance (:func:`longitudinal_safe_distance`) behind a front car that keeps its
    present deceleration (down to rest).

    The test of a braking onset that never needs the proper response's step to ``-b_min``: an ACC
    that eases into its braking at ``rate`` (ISO 15622) can still keep RSS's distance from here.
    The prediction advances in steps of ``step`` (the control period) with the acceleration held
    over each, to the rear car's rest (the ramp reaches ``-b_min`` and rest in finite time), and
    ends early, holding, where the rest cannot fail. With ``b_min <= b_max`` the gap can only shrink
    where ``D > 0`` (``D`` Definition 1's expression before ``[.]_+``), so keeping ``u = gap - D >=
    0`` keeps the clipped distance too; along the ramp, with the front car braking at ``d_f <=
    b_max``, ``u`` has the rate ``v_f - v - k a - v_f d_f / b_max`` (``k = rho + (v + rho a_acc) /
    b_min``, J = ``rate``) and the curvature ``k J - a (1 + a / b_min) - d_f (1 - d_f / b_max)``
    (``d_f`` counted while the front car moves). Once ``u`` stops shrinking on a step where that
    curvature is >= 0 and ``d_f (1 - d_f / b_max)`` is within ``k J`` at rest, it never shrinks
    again (``a`` only falls, which keeps the curvature >= 0); at ``-b_min`` its rate
    ``v_f (1 - d_f / b_max) + rho (b_min + a_acc)`` is positive. ``tests/test_safety.py`` checks
    these early ends against the full ramp.

    :param gap: bumper-to-bumper gap [m].
    :param v_rear: rear car speed [m/s].
    :param v_front: front car speed [m/s].
    :param acceleration: the rear car's acceleration over the first step [m/s^2].
    :param rate: the rate [m/s^3] at which it lowers its acceleration afterwards, > 0.
    :param step: the prediction step [s], > 0.
    :param p: the RSS parameters.
    :param front_deceleration: the front car's present deceleration [m/s^2], held (clipped at 0
        below: an accelerating front car is predicted at constant speed).
    :param margin: the distance [m] to keep beyond the RSS distance, >= 0.
    :return: False as soon as a predicted step is closer than the RSS distance plus ``margin``
        (including now).
    """
    v = max(0.0, v_rear)
    v_f = max(0.0, v_front)
    d_f = max(0.0, front_deceleration)
    a = acceleration
    floor = -p.min_braking
    gap -= margin
    raw = _unclipped_safe_distance(v, v_f, p)  # D
    if gap < max(0.0, raw):
        return False
    ordered = p.min_braking <= p.max_braking  # a shrinking gap then means D > 0
    rho, a_acc, b_min = p.response_time, p.max_acceleration, p.min_braking
    lowest_slope = rho + rho * a_acc / b_min  # k at rest
    unclipped = gap - raw  # u
    while True:
        if d_f > 0.0 and v_f <= d_f * step:  # the front car comes to rest within the step
            front_travel = 0.5 * v_f * v_f / d_f
        else:
            front_travel = v_f * step - 0.5 * d_f * step * step
        v_f = max(0.0, v_f - d_f * step)
        if v + a * step <= 0.0:  # comes to rest within the step
            travel = -v * v / (2.0 * a) if a < 0.0 else 0.0
            return gap - travel + front_travel - longitudinal_safe_distance(0.0, v_f, p) >= 0.0
        gap -= v * step + 0.5 * a * step * step - front_travel
        v += a * step
        raw = _unclipped_safe_distance(v, v_f, p)
        if gap < max(0.0, raw):
            return False
        before, unclipped = unclipped, gap - raw
        if ordered and unclipped >= before and d_f <= p.max_braking:
            braking = d_f * (1.0 - d_f / p.max_braking) if v_f > 0.0 else 0.0
            curvature = (rho + (v + rho * a_acc) / b_min) * rate - a * (1.0 + a / b_min) - braking
            if curvature >= 0.0 and braking <= lowest_slope * rate:
                return True  # u convex from here
            if a <= floor:
                return True  # at b_min, u' = v_f (1 - d_f / b_max) + rho (b_min + a_acc) > 0
        a = max(a - rate * step, floor)


#: Resolution [m/s^2] of :func:`braking_onset_bound`'s bisection.
ONSET_RESOLUTION = 0.01


def braking_onset_bound(
    gap: float,
    v_rear: float,
    v_front: float,
    high: float,
    low: float,
    rate: float,
    step: float,
    p: RSSParameters,
    front_deceleration: float = 0.0,
    margin: float = 0.0,
) -> float:
    """The largest acceleration in ``[low, high]`` [m/s^2] from which the braking onset of
    :func:`braking_onset_keeps_distance` keeps the RSS distance (``high`` when it does from there;
    ``low`` when it does from nowhere in the interval), found by bisection to
    :data:`ONSET_RESOLUTION` below the exact value. The other arguments are
    :func:`braking_onset_keeps_distance`'s.

    :raises ValueError: when ``low > high``.
    """
    if low > high:
        raise ValueError(f"braking_onset_bound: low {low} m/s^2 above high {high} m/s^2")

    def holds(a: float) -> bool:
        return braking_onset_keeps_distance(
            gap, v_rear, v_front, a, rate, step, p, front_deceleration, margin
        )

    if holds(high):
        return high
    if not holds(low):
        return low
    lo, hi = low, high  # invariant: holds at lo, not at hi
    while hi - lo > ONSET_RESOLUTION:
        mid = 0.5 * (lo + hi)
        if holds(mid):
            lo = mid
        else:
            hi = mid
    return lo
