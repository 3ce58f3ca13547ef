"""Road networks for the lane-change scenario."""

from __future__ import annotations

import math

import numpy as np
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import RoadNetwork

#: Node names of the straight segment, in the direction of travel.
SEGMENT_NODES: tuple[str, str] = ("0", "1")


def straight_road_network(
    lanes_count: int = 2,
    lane_width: float = 3.75,
    length: float = 1000.0,
    speed_limit: float | None = 40.0,
    x_start: float = 0.0,
) -> RoadNetwork:
    """A straight segment along +x with ``lanes_count`` parallel lanes.

    highway-env's ``RoadNetwork.straight_road_network`` spaces lanes by 4 m and takes no width;
    this one places lane ``i`` centred on ``y = i * lane_width`` (y points down on screen, so lane 0
    is the leftmost lane in the direction of travel).

    :param lanes_count: number of lanes [-], at least 1.
    :param lane_width: lane width [m], > 0.
    :param length: segment length [m], > 0.
    :param speed_limit: lane speed limit [m/s] read by highway-env's IDM; ``None`` for no limit.
    :param x_start: x of the lanes' start [m]; they end at ``x_start + length``.
    :return: the road network, lanes indexed ``("0", "1", i)``.
    """
    if lanes_count < 1:
        raise ValueError(f"lanes_count must be >= 1, got {lanes_count!r}")
    if not (math.isfinite(lane_width) and lane_width > 0):
        raise ValueError(f"lane_width must be > 0, got {lane_width!r}")
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"length must be > 0, got {length!r}")
    net = RoadNetwork()
    for lane in range(lanes_count):
        y = lane * lane_width
        line_types = (
            LineType.CONTINUOUS_LINE if lane == 0 else LineType.STRIPED,
            LineType.CONTINUOUS_LINE if lane == lanes_count - 1 else LineType.NONE,
        )
        net.add_lane(
            *SEGMENT_NODES,
            StraightLane(
                np.array([x_start, y]),
                np.array([x_start + length, y]),
                width=lane_width,
                line_types=line_types,
                speed_limit=speed_limit,
            ),
        )
    return net
