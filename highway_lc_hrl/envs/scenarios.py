"""Named scenario presets: each is an env config (merge it into ``config=``), so one can train on it too.

``nominal`` is the paper's distribution (section IV.A). The stress scenarios probe the "irrational
and unforeseen behaviours" of the paper's introduction:

- ``dense``: twice the traffic, shorter headways and smaller gaps.
- ``leader-hard-brake``: the leader brakes at 6 m/s^2 for up to 4 s at a random time in [2, 20] s.
- ``gap-closing``: the target follower accelerates at 2.5 m/s^2 (capped by its IDM) while the ego
  executes its lane change.
- ``cut-in``: three lanes; a vehicle in the lane beyond the target lane, beside the gap, moves into
  the gap at a random time in [1, 8] s.
- ``sensor-noise``: Gaussian noise of 2 % of each feature's scale on the observation (6 m on the
  distances, 0.8 m/s on the speeds); the env's safety rules still see the true state.

>>> import gymnasium as gym
>>> env = gym.make("highway_lc_hrl:lane-change-v0", config=scenario_config("gap-closing"))
"""

from __future__ import annotations

import copy
from typing import Any

SCENARIOS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "dense": {
        "vehicles_count": 16,
        "traffic_headway_range": [0.8, 1.6],
        "gap_length_range": [20.0, 50.0],
    },
    "leader-hard-brake": {"leader_brake": {"deceleration": 6.0, "time_range": [2.0, 20.0], "duration": 4.0}},
    "gap-closing": {"gap_closing": {"acceleration": 2.5}},
    "cut-in": {
        "lanes_count": 3,
        "ego_lane": 2,
        "target_lane": 1,
        "cut_in": {"time_range": [1.0, 8.0], "offset_range": [-5.0, 5.0]},
    },
    "sensor-noise": {"observation": {"noise_std": 0.02}},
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
