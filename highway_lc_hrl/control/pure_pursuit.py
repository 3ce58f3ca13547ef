"""Pure Pursuit path tracking, eq. (17)-(18) of Shi et al. (2019).

Geometry (Fig. 4 of the paper): the circle through the rear axle, tangent to the vehicle heading,
and through a target point at distance ``l_d`` seen under the angle ``alpha`` from the heading has
radius ``R`` with ``l_d / sin(alpha) = 2 R`` (17). A kinematic bicycle of wheelbase ``L`` drives its
rear axle on that circle with the front steering angle ``delta = atan(2 L sin(alpha) / l_d)`` (18).

Pure math on floats: no highway-env import.
"""

from __future__ import annotations

import math
from collections.abc import Callable

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """:param angle: angle [rad]. :return: the same angle in ``[-pi, pi)`` [rad]."""
    return (angle + math.pi) % _TWO_PI - math.pi


def pure_pursuit_steering(alpha: float, lookahead: float, wheelbase: float) -> float:
    """Front steering angle of eq. (18): ``delta = atan(2 L sin(alpha) / l_d)``.

    :param alpha: angle between the vehicle heading and the chord from the rear axle to the
        target point [rad], positive towards positive heading rotation.
    :param lookahead: length ``l_d`` of that chord [m], > 0.
    :param wheelbase: wheelbase ``L`` [m], > 0.
    :return: steering angle ``delta`` [rad], in ``(-pi/2, pi/2)``; 0 for ``alpha = 0``.
    :raises ValueError: for a non-finite input or a non-positive look-ahead or wheelbase.
    """
    if not (math.isfinite(alpha) and math.isfinite(lookahead) and math.isfinite(wheelbase)):
        raise ValueError(f"inputs must be finite, got {alpha!r}, {lookahead!r}, {wheelbase!r}")
    if lookahead <= 0.0 or wheelbase <= 0.0:
        raise ValueError(f"lookahead and wheelbase must be > 0, got {lookahead!r}, {wheelbase!r}")
    return pure_pursuit_steering_sin(math.sin(alpha), lookahead, wheelbase)


def pure_pursuit_steering_sin(sin_alpha: float, lookahead: float, wheelbase: float) -> float:
    """Eq. (18) from ``sin(alpha)``: ``delta = atan(2 L sin(alpha) / l_d)``, unchecked.

    The form the ego calls every frame: it has ``sin(alpha)`` from a cross product (no angle to
    take the sine of) and a chord that is > 0 by construction. :func:`pure_pursuit_steering` is the
    checked form from ``alpha``.

    :param sin_alpha: sine of the angle from the heading to the chord [-], in ``[-1, 1]``.
    :param lookahead: chord length ``l_d`` [m], > 0.
    :param wheelbase: wheelbase ``L`` [m], > 0.
    :return: steering angle ``delta`` [rad].
    """
    return math.atan(2.0 * wheelbase * sin_alpha / lookahead)


def pursuit_radius(alpha: float, lookahead: float) -> float:
    """Radius of the pursuit circle of eq. (17), ``R = l_d / (2 sin(alpha))``.

    :param alpha: angle to the target point [rad].
    :param lookahead: chord length ``l_d`` [m], > 0.
    :return: signed radius [m] (``inf`` for ``alpha = 0``).
    """
    s = math.sin(alpha)
    return math.inf if s == 0.0 else lookahead / (2.0 * s)


def lookahead_distance(speed: float, *, gain: float, minimum: float, maximum: float) -> float:
    """Speed-dependent look-ahead ``l_d = clip(gain * |v|, minimum, maximum)``.

    With ``l_d = k v`` the linearised Pure Pursuit error dynamics about a straight path are
    ``e'' + (2 v / l_d) e' + (2 v^2 / l_d^2) e = 0``: damping ratio ``1/sqrt(2)`` and natural
    frequency ``sqrt(2) / k`` at every speed, so a time gain keeps the tracking behaviour uniform.

    :param speed: vehicle speed [m/s].
    :param gain: look-ahead time ``k`` [s], >= 0.
    :param minimum: smallest look-ahead [m], > 0.
    :param maximum: largest look-ahead [m], >= ``minimum``.
    :return: look-ahead distance [m].
    """
    d = gain * abs(speed)
    if d < minimum:
        return minimum
    if d > maximum:
        return maximum
    return d


def rear_axle_position(x: float, y: float, heading: float, rear_distance: float) -> tuple[float, float]:
    """The point ``rear_distance`` behind ``(x, y)`` along the heading.

    :param x: reference point x [m] (highway-env: the vehicle centre).
    :param y: reference point y [m].
    :param heading: heading [rad].
    :param rear_distance: distance from the reference point to the rear axle [m].
    :return: rear axle (x [m], y [m]).
    """
    return x - rear_distance * math.cos(heading), y - rear_distance * math.sin(heading)


def target_angle(x: float, y: float, heading: float, target_x: float, target_y: float) -> tuple[float, float]:
    """Angle ``alpha`` and distance from a pose to a target point.

    :param x: rear axle x [m].
    :param y: rear axle y [m].
    :param heading: heading [rad].
    :param target_x: target point x [m].
    :param target_y: target point y [m].
    :return: (alpha [rad] in ``[-pi, pi)``, chord length [m]).
    """
    dx = target_x - x
    dy = target_y - y
    return wrap_angle(math.atan2(dy, dx) - heading), math.hypot(dx, dy)


def lookahead_point(
    path_y: Callable[[float], float],
    rear_x: float,
    rear_y: float,
    lookahead: float,
    *,
    tolerance: float = 1e-9,
    max_iterations: int = 20,
) -> tuple[float, float]:
    """The point of a path ``y(x)`` at Euclidean distance ``lookahead`` ahead of the rear axle.

    Solves ``(x - rear_x)^2 + (y(x) - rear_y)^2 = lookahead^2`` with ``x > rear_x`` by the fixed-point
    iteration ``x <- rear_x + sqrt(lookahead^2 - (y(x) - rear_y)^2)``, which contracts for the small
    path slopes of a lane change (factor ``|slope * offset| / lookahead``). If the path lies farther
    than ``lookahead`` from the rear axle (no intersection), the point of the path ``lookahead``
    ahead *longitudinally* is returned; its chord is then longer than ``lookahead``, and eq. (18) is
    applied with the actual chord length.

    :param path_y: the path, lateral position [m] as a function of longitudinal position [m].
    :param rear_x: rear axle x [m].
    :param rear_y: rear axle y [m].
    :param lookahead: look-ahead distance ``l_d`` [m], > 0.
    :param tolerance: convergence tolerance on x [m].
    :param max_iterations: iteration cap [-].
    :return: target point (x [m], y [m]).
    """
    if not lookahead > 0.0:
        raise ValueError(f"lookahead must be > 0, got {lookahead!r}")
    l2 = lookahead * lookahead
    x = rear_x + lookahead
    y = path_y(x)
    for _ in range(max_iterations):
        dy = y - rear_y
        rem = l2 - dy * dy
        if rem <= 0.0:
            x = rear_x + lookahead
            return x, path_y(x)
        x_new = rear_x + math.sqrt(rem)
        y = path_y(x_new)
        if abs(x_new - x) <= tolerance:
            return x_new, y
        x = x_new
    return x, y
