"""Road networks and the fast highway-env ``Road`` subclass."""

from highway_lc_hrl.road.fast_road import FastRoad
from highway_lc_hrl.road.network import SEGMENT_NODES, straight_road_network

__all__ = ["SEGMENT_NODES", "FastRoad", "straight_road_network"]
