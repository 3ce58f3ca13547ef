"""The safety layer: who can enter the ego's corridor, RSS safe distances, the lane-change
executor that applies them, and fault attribution of collisions.

- :mod:`~highway_lc_hrl.safety.rss`: RSS closed forms (pure functions).
- :mod:`~highway_lc_hrl.safety.corridor`: lane claims of every vehicle over a short prediction.
- :mod:`~highway_lc_hrl.safety.rules`: :class:`SafetyRules`, the tracked scene, the start / continue /
  return rules and the guard.
- :mod:`~highway_lc_hrl.safety.executor`: :class:`LaneChangeExecutor`, decisions, gaps and phases over them.
- :mod:`~highway_lc_hrl.safety.settings`: :class:`ExecutorSettings`, :class:`GuardParameters`, :class:`Phase`.
- :mod:`~highway_lc_hrl.safety.fault`: :func:`classify_collision`.
"""

from highway_lc_hrl.safety.corridor import Corridor, TrackedVehicle, nearest_in_lane
from highway_lc_hrl.safety.executor import LaneChangeExecutor
from highway_lc_hrl.safety.fault import Collision, classify_collision, contact_kind
from highway_lc_hrl.safety.rss import (
    RSSParameters,
    lateral_safe_distance,
    longitudinal_safe_distance,
)
from highway_lc_hrl.safety.rules import SafetyRules
from highway_lc_hrl.safety.settings import PHASES, ExecutorSettings, GuardParameters, Phase

__all__ = [
    "PHASES",
    "Collision",
    "Corridor",
    "ExecutorSettings",
    "GuardParameters",
    "LaneChangeExecutor",
    "Phase",
    "RSSParameters",
    "SafetyRules",
    "TrackedVehicle",
    "classify_collision",
    "contact_kind",
    "lateral_safe_distance",
    "longitudinal_safe_distance",
    "nearest_in_lane",
]
