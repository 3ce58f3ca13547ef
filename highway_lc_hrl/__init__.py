"""highway_lc_hrl: hierarchical RL for automated lane changes, as a highway-env plugin.

Importing the package registers the environments with gymnasium (idempotently):
``car-following-v0``, ``gap-adjustment-v0``, ``lane-change-decision-v0`` and ``lane-change-v0``
(:data:`ENV_IDS`), the baselines ``idm-mobil-lane-change-v0`` and ``flat-lane-change-v0``
(:data:`BASELINE_ENV_IDS`), highway-env's highway with our ego ``highway-lane-change-v0`` and its
decision layer's ``highway-lane-change-decision-v0`` (:data:`HIGHWAY_ENV_IDS`), and the SUMO
co-simulation ``sumo-lane-change-v0`` (:data:`SUMO_ENV_IDS`, the extra ``sumo``).
``gym.make("highway_lc_hrl:lane-change-v0")`` works without a prior import.

Heavy parts (torch-based learners) are imported lazily, on first attribute access.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from highway_lc_hrl.registration import (
    BASELINE_ENV_IDS,
    ENV_IDS,
    HIGHWAY_ENV_IDS,
    SUMO_ENV_IDS,
    register_envs,
)

__version__ = "0.1.0"

register_envs()

if TYPE_CHECKING:
    from highway_lc_hrl.algos.quadratic_q import QuadraticQ
    from highway_lc_hrl.hierarchy import HierarchicalAgent

_LAZY = {
    "QuadraticQ": "highway_lc_hrl.algos.quadratic_q",
    "HierarchicalAgent": "highway_lc_hrl.hierarchy",
}

__all__ = [
    "BASELINE_ENV_IDS",
    "ENV_IDS",
    "HIGHWAY_ENV_IDS",
    "SUMO_ENV_IDS",
    "HierarchicalAgent",
    "QuadraticQ",
    "__version__",
    "register_envs",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'highway_lc_hrl' has no attribute {name!r}")
