"""Named scenario presets: each is an env config (merge it into ``config=``), so one can train on it too.

``nominal`` is the paper's distribution (section IV.A). The stress scenarios probe the "irrational
and unforeseen behaviours" of the paper's introduction:

- ``dense``: twice the traffic, shorter headways and smaller gaps.
- ``leader-hard-brake``: the leader brakes at 6 m/s^2 for up to 4 s at a random time in [2, 20] s.
- ``gap-closing``: the target follower accelerates at 2.5 m/s^2 (capped by its IDM) while the ego
  executes its lane change.
- ``cut-in``: three lanes, the target lane in the middle and the ego on either side of it (at
  random, ``mirror_lanes``); a vehicle in the lane beyond the target lane, beside the gap, moves
  into the gap at a random time in [1, 8] s.
- ``cut-in-front``: from a random time in [1, 15] s, the first target-lane vehicle 10-30 m ahead
  of the ego (centre to centre) while the ego keeps its lane moves into the ego's lane.
- ``aggressive-follower``: once the ego adjusts to the gap, the target follower accelerates at
  2 m/s^2 (capped by its IDM) with a 0.5 s time headway: it denies the gap.
- ``leader-brake-during-lane-change``: the leader brakes at 6 m/s^2 for up to 4 s, 0-2 s after the
  ego starts executing.
- ``stalled-vehicle``: the ego's leader is a stopped car 150-400 m ahead.
- ``mixed``: the layout of ``cut-in``; each episode draws one or two of the five events above.
- ``sensor-noise``: Gaussian noise of 2 % of each feature's scale on the observation (6 m on the
  distances, 0.8 m/s on the speeds); the env's safety rules still see the true state.
- ``slow-traffic``: every vehicle starts at (and wants) 8-16 m/s (29-58 km/h), below the paper's
  75-136 km/h that every module and decision layer was trained on.
- ``lane-changing-traffic``: the traffic is highway-env's own ``IDMVehicle``, which changes lane
  by MOBIL whenever it pays, into the gap, out of it or in front of the ego, unscripted (the
  lane-keeping traffic of the other scenarios never does).

The events are described in :mod:`highway_lc_hrl.envs.events`.

>>> import gymnasium as gym
>>> env = gym.make("highway_lc_hrl:lane-change-v0", config=scenario_config("gap-closing"))
"""

from __future__ import annotations

import copy
from typing import Any

_THREE_LANES: dict[str, Any] = {"lanes_count": 3, "ego_lane": 2, "target_lane": 1, "mirror_lanes": True}
_CUT_IN: dict[str, Any] = {"time_range": [1.0, 8.0], "offset_range": [-5.0, 5.0]}
_CUT_IN_FRONT: dict[str, Any] = {"time_range": [1.0, 15.0], "distance_range": [10.0, 30.0]}
_AGGRESSIVE_FOLLOWER: dict[str, Any] = {"acceleration": 2.0, "time_headway": 0.5}
_EXECUTION_BRAKE: dict[str, Any] = {"deceleration": 6.0, "duration": 4.0, "delay_range": [0.0, 2.0]}
_STALLED: dict[str, Any] = {"distance_range": [150.0, 400.0]}

SCENARIOS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "dense": {
        "vehicles_count": 16,
        "traffic_headway_range": [0.8, 1.6],
        "gap_length_range": [20.0, 50.0],
    },
    "leader-hard-brake": {"leader_brake": {"deceleration": 6.0, "time_range": [2.0, 20.0], "duration": 4.0}},
    "gap-closing": {"gap_closing": {"acceleration": 2.5}},
    "cut-in": {**_THREE_LANES, "cut_in": _CUT_IN},
    "cut-in-front": {"cut_in_front": _CUT_IN_FRONT},
    "aggressive-follower": {"aggressive_follower": _AGGRESSIVE_FOLLOWER},
    "leader-brake-during-lane-change": {"execution_brake": _EXECUTION_BRAKE},
    "stalled-vehicle": {"stalled_vehicle": _STALLED},
    "mixed": {
        **_THREE_LANES,
        "cut_in": _CUT_IN,
        "cut_in_front": _CUT_IN_FRONT,
        "aggressive_follower": _AGGRESSIVE_FOLLOWER,
        "execution_brake": _EXECUTION_BRAKE,
        "stalled_vehicle": _STALLED,
        "stress_mix": {"count_range": [1, 2]},
    },
    "sensor-noise": {"observation": {"noise_std": 0.02}},
    "slow-traffic": {"initial_speed_range": [8.0, 16.0]},
    "lane-changing-traffic": {
        "other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle",
        "traffic_lane_changes": True,
    },
}


def scenario_config(name: str, noise_std: float | None = None) -> dict[str, Any]:
    """The env config of a named scenario (a fresh copy).

    :param name: one of :data:`SCENARIOS`.
    :param noise_std: for ``sensor-noise``, the noise level in units of each feature's scale.
    :raises ValueError: for an unknown name.
    """
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {sorted(SCENARIOS)}")
    config = copy.deepcopy(SCENARIOS[name])
    if noise_std is not None:
        if name != "sensor-noise":
            raise ValueError(f"noise_std applies to the 'sensor-noise' scenario, not {name!r}")
        config["observation"] = {"noise_std": float(noise_std)}
    return config
