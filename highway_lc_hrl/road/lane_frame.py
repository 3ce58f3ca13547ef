"""A vehicle's view of the lanes it steers by: lane frames in floats, a fast path on straight lanes.

:class:`LaneFrames` answers, for a lane index of a road network, the lane's frame of a point
(longitudinal, lateral, heading), the point at a longitudinal coordinate, and the lane's centre
``y`` for lane changes planned in world coordinates. A straight lane is computed from its origin
and direction in Python floats (no numpy on scalars in the vehicle's per-frame loop); any other lane
falls back to its own ``local_coordinates`` / ``position`` / ``heading_at``. The last lane asked for
is cached (a vehicle asks for the same lane frame after frame).
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import AbstractLane, SineLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

__all__ = ["LaneFrames"]

#: (origin x [m], origin y [m], direction x, direction y, heading [rad]) of a straight lane.
StraightGeometry = tuple[float, float, float, float, float]


class LaneFrames:
    """The lane frames of one road network's lanes (see the module docstring).

    :param network: the road network whose lanes are asked for.
    """

    def __init__(self, network: RoadNetwork) -> None:
        self.network = network
        self._index: LaneIndex | None = None
        self._lane: AbstractLane | None = None
        self._straight: StraightGeometry | None = None

    def lane(self, index: LaneIndex) -> AbstractLane:
        """The lane of ``index``.

        :raises ValueError: for an index that is not in the network.
        """
        try:
            return self.network.get_lane(index)
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise ValueError(f"no lane {index!r} in the road network") from exc

    def geometry(self, index: LaneIndex) -> tuple[AbstractLane, StraightGeometry | None]:
        """The lane of ``index`` and, for a straight lane (a ``SineLane`` is not), its
        :data:`StraightGeometry` as floats, else ``None``."""
        if index != self._index:
            lane = self.lane(index)
            straight = None
            if isinstance(lane, StraightLane) and not isinstance(lane, SineLane):
                straight = (
                    float(lane.start[0]),
                    float(lane.start[1]),
                    float(lane.direction[0]),
                    float(lane.direction[1]),
                    float(lane.heading),
                )
            self._index, self._lane, self._straight = index, lane, straight
        assert self._lane is not None
        return self._lane, self._straight

    def frame(self, index: LaneIndex, x: float, y: float) -> tuple[float, float, float]:
        """(longitudinal [m], lateral [m], lane heading [rad]) of the point ``(x, y)`` [m] in the
        frame of lane ``index``."""
        lane, g = self.geometry(index)
        if g is not None:
            px, py = x - g[0], y - g[1]
            return px * g[2] + py * g[3], -px * g[3] + py * g[2], g[4]
        s, r = lane.local_coordinates(np.array([x, y]))
        return s, r, float(lane.heading_at(s))

    def point(self, index: LaneIndex, s: float) -> tuple[float, float]:
        """(x [m], y [m]) of the centre line of lane ``index`` at longitudinal coordinate ``s`` [m]."""
        lane, g = self.geometry(index)
        if g is not None:
            return g[0] + s * g[2], g[1] + s * g[3]
        p = lane.position(s, 0.0)
        return float(p[0]), float(p[1])

    def centre_y(self, index: LaneIndex) -> float:
        """The world ``y`` [m] of the centre line of lane ``index``, a straight lane along +x.

        :raises ValueError: for any other lane (lane changes are planned in world coordinates).
        """
        _, g = self.geometry(index)
        if g is None or abs(g[3]) > 1e-9 or g[2] <= 0.0:
            raise ValueError(
                f"lane {index!r}: lane changes are planned in world coordinates and need a straight lane "
                "along +x (the project's road)"
            )
        return g[1]
