"""Float geometry of a network's straight lanes, and the vectorised lane queries of
:class:`~highway_lc_hrl.road.fast_road.FastRoad`: which entities are on which lane (highway-env's
``on_lane`` rule, sorted along the lane) and the closest lane of many points at once
(highway-env's ``get_closest_lane_index``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from highway_env.road.lane import AbstractLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

__all__ = ["LaneIndexEntry", "LaneTable", "wrap_to_pi"]

_TWO_PI = 2.0 * math.pi


def wrap_to_pi(x: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to ``[-pi, pi)``, element-wise."""
    return np.remainder(x + math.pi, _TWO_PI) - math.pi


class LaneIndexEntry:
    """Entities on one lane, sorted by (longitudinal coordinate, position in ``vehicles + objects``).

    :param s: their longitudinal coordinates [m] on the lane, sorted.
    :param order: their positions in the list the index was built from, in the same order.
    """

    __slots__ = ("order", "s", "s_list")

    def __init__(self, s: np.ndarray, order: np.ndarray) -> None:
        self.s = s
        self.order = order
        self.s_list: list[float] = s.tolist()


class LaneTable:
    """Float geometry of the straight lanes of a network, in ``RoadNetwork.graph`` order.

    :param network: the road network (its lanes are read once, at construction).
    """

    def __init__(self, network: RoadNetwork) -> None:
        self.network = network
        self.indexes: list[LaneIndex] = []
        self.lanes: list[Any] = []
        for _from, to_dict in network.graph.items():
            for _to, lanes in to_dict.items():
                for _id, lane in enumerate(lanes):
                    self.indexes.append((_from, _to, _id))
                    self.lanes.append(lane)
        self.all_straight = all(type(lane) is StraightLane for lane in self.lanes)
        self.straight_position: dict[LaneIndex, int] = {
            index: k
            for k, (index, lane) in enumerate(zip(self.indexes, self.lanes, strict=True))
            if type(lane) is StraightLane
        }
        # Float parameters of each straight lane: start, direction, length, heading, half width.
        self.params: list[tuple[float, float, float, float, float, float, float]] = []
        for lane in self.lanes:
            if type(lane) is StraightLane:
                self.params.append(
                    (
                        float(lane.start[0]),
                        float(lane.start[1]),
                        float(lane.direction[0]),
                        float(lane.direction[1]),
                        float(lane.length),
                        float(lane.heading),
                        float(lane.width) / 2,
                    )
                )
            else:
                self.params.append((math.nan,) * 7)
        self.straight_indexes: list[LaneIndex] = list(self.straight_position)
        columns = [self.straight_position[i] for i in self.straight_indexes]
        p = np.array([self.params[k] for k in columns], dtype=np.float64).reshape(-1, 7)
        #: (start x, start y, dir x, dir y, length, half width) rows of shape (1, n_straight).
        self.straight_arrays = tuple(p[:, i][None, :] for i in (0, 1, 2, 3, 4, 6))
        self.vehicle_length = float(AbstractLane.VEHICLE_LENGTH)
        #: :attr:`params` as (1, n_lanes) rows: start x, start y, dir x, dir y, length, heading.
        every = np.array(self.params, dtype=np.float64).reshape(-1, 7)
        self.param_arrays = tuple(every[:, i][None, :] for i in range(6))

    def sorted_on_lanes(self, positions: np.ndarray) -> dict[LaneIndex, LaneIndexEntry]:
        """For every straight lane, the entities at ``positions`` (shape (n, 2) [m]) on it by
        highway-env's ``on_lane`` rule (1 m lateral margin, a vehicle length past either end), sorted
        by longitudinal coordinate; ties keep the order of ``positions``, as the parent's scan sees them.
        """
        index: dict[LaneIndex, LaneIndexEntry] = {}
        # All straight lanes at once: (entities, lanes) longitudinal and lateral coordinates.
        sx, sy, d0, d1, length, half_width = self.straight_arrays
        dx = positions[:, 0:1] - sx
        dy = positions[:, 1:2] - sy
        s_all = dx * d0 + dy * d1
        lat_all = dx * -d1 + dy * d0
        vehicle_length = self.vehicle_length
        near = np.abs(lat_all) <= half_width + 1
        on_all = near & (-vehicle_length <= s_all) & (s_all < length + vehicle_length)
        for column, lane_index in enumerate(self.straight_indexes):
            members = np.flatnonzero(on_all[:, column])
            s_on = s_all[members, column]
            order = np.argsort(s_on, kind="stable")
            index[lane_index] = LaneIndexEntry(s_on[order], members[order])
        return index

    def closest_lanes(self, x: np.ndarray, y: np.ndarray, heading: np.ndarray) -> list[Any]:
        """highway-env's ``get_closest_lane_index`` (with the heading term) of many points [m, rad]
        at once; ``None`` entries where the parent's code must decide (a lane that is not straight)."""
        if not self.all_straight or not self.params:
            return [None] * len(x)
        sx, sy, d0, d1, length, lane_heading = self.param_arrays
        dx = x[:, None] - sx
        dy = y[:, None] - sy
        s = dx * d0 + dy * d1
        r = dx * -d1 + dy * d0
        distance = np.abs(r) + np.maximum(s - length, 0.0) + np.maximum(0.0 - s, 0.0)
        distance = distance + 1.0 * np.abs(wrap_to_pi(heading[:, None] - lane_heading))
        best = np.argmin(distance, axis=1)
        indexes = self.indexes
        return [indexes[b] for b in best.tolist()]
