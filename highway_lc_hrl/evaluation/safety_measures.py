"""Safety measures of the ego at one instant: TTC, bumper-to-bumper gap, centre distance (pure functions).

The road is the project's straight road along +x: the world x is the longitudinal and the world y the
lateral coordinate. Each vehicle's rectangle (length L, width W, heading h) is replaced by its
axis-aligned bounding box, half extents ``L/2 |cos h| + W/2 |sin h|`` (x) and ``L/2 |sin h| + W/2 |cos h|``
(y). Two vehicles *overlap laterally* when their boxes' y intervals overlap, so during a lane change the
ego is in conflict with the vehicles of both lanes. Definitions: ``docs/paper-mapping.md``, section
"Evaluation metrics".
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple

_NAN = float("nan")
_INF = float("inf")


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
