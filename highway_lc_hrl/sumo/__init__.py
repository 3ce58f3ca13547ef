"""The hierarchy in SUMO: ``sumo-lane-change-v0``, ``lane-change-v0`` on SUMO's own traffic models.

An optional part (``pip install 'highway-lc-hrl[sumo]'``: eclipse-sumo, libsumo, sumolib): importing
it needs nothing, making the env needs SUMO (:func:`sumo_available` tells).

- :mod:`~highway_lc_hrl.sumo.network`: the road as a SUMO network, the map between the frames;
- :mod:`~highway_lc_hrl.sumo.traffic`: SUMO's car-following and lane-change models, the route file;
- :mod:`~highway_lc_hrl.sumo.bridge`: the process's libsumo simulation;
- :mod:`~highway_lc_hrl.sumo.road`: highway-env's road with SUMO-driven vehicles;
- :mod:`~highway_lc_hrl.sumo.env`: the env.
"""

from highway_lc_hrl.sumo.bridge import sumo_available
from highway_lc_hrl.sumo.env import SumoLaneChangeEnv
from highway_lc_hrl.sumo.traffic import SUMO_DEFAULTS

__all__ = ["SUMO_DEFAULTS", "SumoLaneChangeEnv", "sumo_available"]
