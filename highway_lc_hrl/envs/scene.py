"""The scene of an episode, as functions of the config: this episode's config, the road, where each
scenario vehicle starts. :class:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv` builds its episodes
with them (its ``_reset``); the vehicles themselves are made by the env's hooks (``_make_ego``,
``_make_traffic``), which a baseline env overrides.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from highway_env.road.road import LaneIndex, Road

from highway_lc_hrl.envs.config_types import LaneChangeConfig
from highway_lc_hrl.envs.events import STRESS_EVENTS, active_events
from highway_lc_hrl.envs.scenario import Scenario
from highway_lc_hrl.road import FastRoad, straight_road_network
from highway_lc_hrl.road.network import SEGMENT_NODES

#: Speed [m/s] above any vehicle's, for the length of road the episode may need.
MAX_TRAVEL_SPEED = 50.0


def episode_config(config: LaneChangeConfig, rng: np.random.Generator) -> LaneChangeConfig:
    """This episode's config: ``config`` with the lanes mirrored (``mirror_lanes``, with probability
    1/2) and only the events of this episode on (``stress_mix``). Draws from ``rng`` only when those
    keys are set.

    :param config: the env's (validated) config.
    :param rng: the env's generator.
    """
    result: dict[str, Any] = dict(config)
    if result["mirror_lanes"] and rng.random() < 0.5:
        result["ego_lane"] = 2 * result["target_lane"] - result["ego_lane"]
    events = active_events(result, rng)
    for name in STRESS_EVENTS:
        if name not in events:
            result[name] = None
    return cast(LaneChangeConfig, result)


def segment_lane_index(lane: int) -> LaneIndex:
    """Road-network index of lane ``lane`` of the segment."""
    return (SEGMENT_NODES[0], SEGMENT_NODES[1], int(lane))


def road_extent(config: LaneChangeConfig, scenario: Scenario) -> tuple[float, float]:
    """Where the lanes start and end along x [m]: a perception distance behind the rearmost
    vehicle, and past every vehicle's travel over the episode (at :data:`MAX_TRAVEL_SPEED`) beyond
    the segment's end or the foremost vehicle, a perception distance further.

    :param config: the episode's config.
    :param scenario: the sampled initial scene.
    :return: (start, end) [m].
    """
    perception = config["observation"]["perception_distance"]
    xs = [spec.x for spec in scenario.vehicles]
    start = min(xs) - perception
    travel = MAX_TRAVEL_SPEED * config["duration"]
    end = max(config["segment_length"], max(xs)) + perception + travel
    return start, end


def build_road(config: LaneChangeConfig, scenario: Scenario, rng: np.random.Generator) -> Road:
    """The straight road of the paper's scenario, long enough for the episode.

    The lanes span :func:`road_extent`, so that nobody drives off a lane.
    :class:`~highway_lc_hrl.road.FastRoad` with ``fast_simulation``, highway-env's ``Road`` otherwise.

    :param config: the episode's config.
    :param scenario: the sampled initial scene.
    :param rng: the env's generator (highway-env's road keeps it).
    """
    start, end = road_extent(config, scenario)
    network = straight_road_network(
        lanes_count=config["lanes_count"],
        lane_width=float(config["lane_width"]),
        length=end - start,
        speed_limit=config["speed_limit"],
        x_start=start,
    )
    road_class = FastRoad if config["fast_simulation"] else Road
    return road_class(
        network=network,
        np_random=rng,
        record_history=config["show_trajectories"],
        neighbour_vehicles_connected_lanes=config["neighbour_vehicles_connected_lanes"],
    )


def spawn_pose(road: Road, lane: int, x: float) -> tuple[np.ndarray, float]:
    """Where a scenario vehicle starts: the centre of lane ``lane`` at ``x`` and the lane's heading.

    :param road: the road.
    :param lane: the lane number on the segment.
    :param x: the longitudinal position [m].
    :return: (position [m], heading [rad]).
    """
    lane_geometry = road.network.get_lane(segment_lane_index(lane))
    s = lane_geometry.local_coordinates(np.array([x, 0.0]))[0]
    return lane_geometry.position(s, 0.0), float(lane_geometry.heading_at(s))
