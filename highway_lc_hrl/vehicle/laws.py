"""The physical laws of the simulation, written once: the IDM and the kinematic bicycle.

Every vehicle, policy and fast path computes these laws through the functions here, so that a
change to a law is a change in one place:

- **IDM** (Treiber, Hennecke & Helbing 2000): :func:`idm_desired_gap` (the dynamic desired gap
  ``s*``) and :func:`idm_acceleration`; the traffic (:mod:`highway_lc_hrl.vehicle.traffic`), the
  default longitudinal policies (:mod:`highway_lc_hrl.envs.policies`) and the lane-keeping traffic
  that :class:`~highway_lc_hrl.road.fast_road.FastRoad` acts itself. The callers differ only in
  what they feed in (highway-env's ``not_zero`` on the gap, a floor on ``s*``), never in the law.
- **Braking recovery**: :func:`recovery_travel`, the distance a vehicle braking now covers when
  its acceleration rises back to 0 no faster than a jerk limit (the start rule's prediction of a
  braking ego, :mod:`highway_lc_hrl.safety.rules`).
- **Kinematic bicycle** of highway-env's ``Vehicle.step`` (about the centre, ``l_f = l_r =
  LENGTH / 2``): :func:`bicycle_rates` and :func:`bicycle_step`; :func:`stopping_acceleration`
  keeps a braking step from driving the speed below 0 (highway-env's ``clip_actions`` corrects a
  negative speed only on the next frame).

The functions use ``math`` on Python floats (the hot paths call them per vehicle and per frame).
Pure math: no highway-env import.
"""

from __future__ import annotations

import math

__all__ = [
    "bicycle_rates",
    "bicycle_step",
    "idm_acceleration",
    "idm_desired_gap",
    "recovery_travel",
    "stopping_acceleration",
]


# ============================================================================ IDM


def idm_desired_gap(
    speed: float,
    closing_speed: float,
    equilibrium_gap: float,
    max_acceleration: float,
    comfort_deceleration: float,
) -> float:
    """IDM's desired gap ``s* = (s_0 + v T) + v dv / (2 sqrt(a b))`` [m].

    :param speed: own speed v [m/s].
    :param closing_speed: ``dv = v - v_leader`` [m/s] (positive when closing in).
    :param equilibrium_gap: ``s_0 + v T`` [m], the gap kept at steady state at speed ``v``.
    :param max_acceleration: a [m/s^2], > 0.
    :param comfort_deceleration: b [m/s^2], > 0.
    """
    return equilibrium_gap + speed * closing_speed / (2 * math.sqrt(max_acceleration * comfort_deceleration))


def idm_acceleration(
    speed: float,
    desired_speed: float | None,
    gap: float | None,
    desired_gap: float,
    max_acceleration: float,
    delta: float,
) -> float:
    """IDM acceleration ``a (1 - (v / v_0)^delta) - a (s* / s)^2`` [m/s^2].

    Evaluated as highway-env's ``IDMVehicle.acceleration`` does: the free-road term first, then the
    interaction term subtracted.

    :param speed: own speed v [m/s] (negative speeds count as 0 in the free-road term).
    :param desired_speed: v_0 [m/s], non-zero; ``None`` for an unbounded desired speed (free-road
        term ``a``).
    :param gap: distance s to the leader [m], non-zero; ``None`` for a free road (no interaction
        term).
    :param desired_gap: ``s*`` [m] (:func:`idm_desired_gap`); unused on a free road.
    :param max_acceleration: a [m/s^2].
    :param delta: acceleration exponent [-].
    """
    if desired_speed is None:
        acceleration = max_acceleration
    else:
        acceleration = max_acceleration * (1 - math.pow(max(speed, 0.0) / desired_speed, delta))
    if gap is not None:
        acceleration -= max_acceleration * math.pow(desired_gap / gap, 2)
    return acceleration


# ============================================================================ braking recovery


def recovery_travel(speed: float, acceleration: float, jerk: float | None, horizon: float) -> float:
    """Distance [m] covered in ``horizon`` by a vehicle at ``speed`` whose acceleration, now
    ``acceleration``, rises back to 0 at most at ``jerk``: the most it can travel when it is braking.

    The acceleration is ``min(0, a_0 + J t)``: below zero it recovers at the jerk J, and it is not
    raised beyond 0 (``a_0 >= 0`` or ``J = None``, an instant recovery, gives ``v horizon``). The
    speed stays at least 0 (a vehicle that comes to rest stays there). Before it reaches 0 at
    ``t_1 = -a_0 / J``, the speed is ``v + a_0 t + J t^2 / 2`` and the travel
    ``v t + a_0 t^2 / 2 + J t^3 / 6``; after, the speed ``v - a_0^2 / (2 J)`` holds. The travel is
    concave in ``horizon``.

    :param speed: the speed now [m/s] (a negative one counts as 0).
    :param acceleration: the acceleration now, a_0 [m/s^2].
    :param jerk: the largest rate J [m/s^3] at which the acceleration rises, > 0; ``None``: at once.
    :param horizon: the time ahead [s], >= 0.
    :return: the travel [m], in ``[0, max(v, 0) horizon]``.
    """
    v = max(speed, 0.0)
    if acceleration >= 0.0 or jerk is None:
        return v * horizon
    a0 = acceleration
    t1 = -a0 / jerk
    v_min = v - a0 * a0 / (2.0 * jerk)
    if v_min < 0.0:
        # at rest at the first root of v + a0 t + J t^2 / 2, before t1
        stop = (-a0 - math.sqrt(a0 * a0 - 2.0 * jerk * v)) / jerk
        t = min(horizon, stop)
        return v * t + a0 * t * t / 2.0 + jerk * t**3 / 6.0
    t = min(horizon, t1)
    travel = v * t + a0 * t * t / 2.0 + jerk * t**3 / 6.0
    return travel + v_min * max(0.0, horizon - t1)


# ============================================================================ kinematic bicycle


def bicycle_rates(
    speed: float, heading: float, steering: float, length: float
) -> tuple[float, float, float, float]:
    """highway-env's kinematic bicycle about the centre (``l_f = l_r = length / 2``).

    ``beta = atan(tan(delta) / 2)``, ``(vx, vy) = v (cos(h + beta), sin(h + beta))``,
    ``yaw_rate = v sin(beta) / (length / 2)``. Plain tuples, not named ones: this runs per vehicle
    and per frame, and a named tuple costs as much as the law.

    :param speed: v [m/s].
    :param heading: h [rad].
    :param steering: front steering angle delta [rad].
    :param length: vehicle length [m] (twice the centre-to-axle distance).
    :return: (slip angle beta [rad], vx [m/s], vy [m/s], yaw rate [rad/s]).
    """
    beta = math.atan(1 / 2 * math.tan(steering))
    return (
        beta,
        speed * math.cos(heading + beta),
        speed * math.sin(heading + beta),
        speed * math.sin(beta) / (length / 2),
    )


def bicycle_step(
    x: float,
    y: float,
    heading: float,
    speed: float,
    steering: float,
    acceleration: float,
    length: float,
    dt: float,
) -> tuple[float, float, float, float, float, float, float]:
    """One explicit Euler step of :func:`bicycle_rates`, in ``Vehicle.step``'s order.

    :param x: centre x [m].
    :param y: centre y [m].
    :param heading: heading [rad].
    :param speed: speed [m/s].
    :param steering: front steering angle [rad].
    :param acceleration: longitudinal acceleration [m/s^2].
    :param length: vehicle length [m].
    :param dt: step [s].
    :return: (x [m], y [m], heading [rad], speed [m/s]) after the step, then the rates used for it:
        (vx [m/s], vy [m/s], yaw rate [rad/s]).
    """
    _, vx, vy, yaw_rate = bicycle_rates(speed, heading, steering, length)
    return x + vx * dt, y + vy * dt, heading + yaw_rate * dt, speed + acceleration * dt, vx, vy, yaw_rate


def even_stopping_acceleration(speed: float, distance: float, final_speed: float = 0.0) -> float:
    """The constant acceleration [m/s^2] that brings a vehicle at ``speed`` [m/s] to rest (or to
    ``final_speed``) within ``distance`` [m]: ``-(v^2 - v_f^2) / (2 d)``.

    :param speed: the speed [m/s].
    :param distance: the distance to stop in [m], > 0.
    :param final_speed: the speed [m/s] to reach there (0: rest).
    """
    return -(speed**2 - final_speed**2) / (2.0 * distance)


def stopping_acceleration(acceleration: float, speed: float, dt: float) -> float:
    """A braking command limited so that one Euler step of ``dt`` stops at 0 and never reverses.

    :param acceleration: the commanded acceleration [m/s^2].
    :param speed: the speed before the step [m/s] (a negative one counts as 0).
    :param dt: step [s], > 0.
    :return: ``max(acceleration, -max(speed, 0) / dt)`` for a braking command, else ``acceleration``.
    """
    if acceleration >= 0.0:
        return acceleration
    return max(acceleration, -max(speed, 0.0) / dt)
