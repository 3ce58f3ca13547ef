"""Float geometry of a network's straight lanes, and the lane query behind
:class:`~highway_lc_hrl.road.fast_road.FastRoad`'s neighbour index: which entities are on which
lane (highway-env's ``on_lane`` rule), sorted along the lane.
"""

from __future__ import annotations

import math
from typing import Any

from highway_env.road.lane import AbstractLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

__all__ = ["LaneIndexEntry", "LaneTable"]


class LaneIndexEntry:
    """Entities on one lane, sorted by (longitudinal coordinate, position in ``vehicles + objects``).

    :param s_list: their longitudinal coordinates [m] on the lane, sorted.
    :param order_list: their positions in the list the index was built from, in the same order.
    """

    __slots__ = ("order_list", "s_list")

    def __init__(self, s_list: list[float], order_list: list[int]) -> None:
        self.s_list = s_list
        self.order_list = order_list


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
        #: Per straight lane, as float tuples: (start x, start y, dir x, dir y, length, half width).
        self.straight_params: list[tuple[float, float, float, float, float, float]] = [
            (*self.params[k][:5], self.params[k][6]) for k in columns
        ]
        self.vehicle_length = float(AbstractLane.VEHICLE_LENGTH)

    def sorted_on_lanes(self, positions: list[list[float]]) -> dict[LaneIndex, LaneIndexEntry]:
        """For every straight lane, the entities at ``positions`` (n (x, y) pairs [m]) on it by
        highway-env's ``on_lane`` rule (1 m lateral margin, a vehicle length past either end), sorted
        by longitudinal coordinate; ties keep the order of ``positions``, as the parent's scan sees them.

        In Python floats: at the tens of entities of a scene, numpy's per-call overhead costs more
        than the arithmetic (the operations are the same, so are the numbers).
        """
        index: dict[LaneIndex, LaneIndexEntry] = {}
        vehicle_length = self.vehicle_length
        low = -vehicle_length
        for lane_index, (sx, sy, d0, d1, length, half_width) in zip(
            self.straight_indexes, self.straight_params, strict=True
        ):
            lateral_bound = half_width + 1
            high = length + vehicle_length
            members: list[tuple[float, int]] = []
            for e, (x, y) in enumerate(positions):
                dx = x - sx
                dy = y - sy
                s = dx * d0 + dy * d1
                if abs(dx * -d1 + dy * d0) <= lateral_bound and low <= s < high:
                    members.append((s, e))
            members.sort()  # by s, then by position in the list: numpy's stable argsort's order
            index[lane_index] = LaneIndexEntry([m[0] for m in members], [m[1] for m in members])
        return index
