"""LaneFrames: the straight-lane fast path against highway-env's own lane methods, the fallback on
other lanes, and the errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from highway_env.road.lane import CircularLane, SineLane, StraightLane
from highway_env.road.road import RoadNetwork

from highway_lc_hrl.road.lane_frame import LaneFrames


def _network() -> RoadNetwork:
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 4.0], [300.0, 4.0]))
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [100.0, 60.0]))  # oblique
    net.add_lane("c", "d", SineLane([0.0, 8.0], [300.0, 8.0], amplitude=2.0, pulsation=0.05, phase=0.3))
    net.add_lane("d", "e", CircularLane([0.0, 0.0], 50.0, 0.0, math.pi / 2))
    return net


@pytest.mark.parametrize("index", [("a", "b", 0), ("a", "b", 1), ("c", "d", 0), ("d", "e", 0)])
def test_frames_match_the_lanes_own_methods(index: tuple[str, str, int]) -> None:
    net = _network()
    frames = LaneFrames(net)
    lane = net.get_lane(index)
    for x, y in [(12.0, 3.0), (70.5, 9.25), (40.0, 30.0)]:
        s, r, heading = frames.frame(index, x, y)
        s_ref, r_ref = lane.local_coordinates(np.array([x, y]))
        assert (s, r) == pytest.approx((s_ref, r_ref), abs=1e-9)
        assert heading == pytest.approx(float(lane.heading_at(s_ref)), abs=1e-12)
        assert frames.point(index, s) == pytest.approx(tuple(lane.position(s_ref, 0.0)), abs=1e-9)


def test_fast_path_only_on_straight_lanes() -> None:
    frames = LaneFrames(_network())
    assert frames.geometry(("a", "b", 0))[1] == (0.0, 4.0, 1.0, 0.0, 0.0)
    assert frames.geometry(("c", "d", 0))[1] is None  # a SineLane is a StraightLane subclass
    assert frames.geometry(("d", "e", 0))[1] is None


def test_centre_y_and_errors() -> None:
    frames = LaneFrames(_network())
    assert frames.centre_y(("a", "b", 0)) == 4.0
    for index in [("a", "b", 1), ("c", "d", 0)]:
        with pytest.raises(ValueError, match="straight lane"):
            frames.centre_y(index)
    with pytest.raises(ValueError, match="no lane"):
        frames.lane(("x", "y", 0))
