"""Legacy path of the baselines: re-exports them from their layers (kept for results, docs and
scripts that name ``highway_lc_hrl.baselines``).

Three ways to do the lane change of Shi et al. (2019) without the paper's learned layers, each
evaluated with :mod:`highway_lc_hrl.metrics` like the hierarchical agent:

- :class:`GapAcceptancePolicy` (``gap-acceptance``), a rule-based ``lane-change-v0`` policy:
  :mod:`highway_lc_hrl.envs.gap_acceptance`, with :func:`critical_lead_gap` and
  :func:`critical_lag_gap`.
- :class:`IDMMobilLaneChangeEnv` (``idm-mobil-lane-change-v0``) and :class:`FlatLaneChangeEnv`
  (``flat-lane-change-v0``), with :class:`ObservedManoeuvre`: :mod:`highway_lc_hrl.envs.baselines`;
  their action types :class:`~highway_lc_hrl.envs.action.NoAction` and
  :class:`~highway_lc_hrl.envs.action.MetaAction`; the extra keys of ``flat-lane-change-v0``
  (:data:`FLAT_KEYS`) are :data:`highway_lc_hrl.envs.config.FLAT_LANE_CHANGE_KEYS`.
- their egos :class:`MobilEgo` and :class:`MetaActionEgo`: :mod:`highway_lc_hrl.vehicle.baseline_egos`.

The env ids are registered with the package's others (:data:`highway_lc_hrl.registration.BASELINE_ENV_IDS`,
on ``import highway_lc_hrl``), so ``gym.make("highway_lc_hrl:flat-lane-change-v0")`` and the
legacy ``gym.make("highway_lc_hrl.baselines:flat-lane-change-v0")`` make the same env.
"""

from __future__ import annotations

from highway_lc_hrl.envs.baselines import FlatLaneChangeEnv, IDMMobilLaneChangeEnv, ObservedManoeuvre
from highway_lc_hrl.envs.config import FLAT_LANE_CHANGE_KEYS
from highway_lc_hrl.envs.gap_acceptance import GapAcceptancePolicy, critical_lag_gap, critical_lead_gap
from highway_lc_hrl.registration import BASELINE_ENV_IDS, register_envs
from highway_lc_hrl.vehicle.baseline_egos import MetaActionEgo, MobilEgo

__all__ = [
    "BASELINE_ENV_IDS",
    "FLAT_KEYS",
    "FlatLaneChangeEnv",
    "GapAcceptancePolicy",
    "IDMMobilLaneChangeEnv",
    "MetaActionEgo",
    "MobilEgo",
    "ObservedManoeuvre",
    "critical_lag_gap",
    "critical_lead_gap",
    "register_baseline_envs",
]

#: Legacy name of :data:`highway_lc_hrl.envs.config.FLAT_LANE_CHANGE_KEYS`.
FLAT_KEYS = FLAT_LANE_CHANGE_KEYS


def register_baseline_envs() -> None:
    """Legacy name of :func:`highway_lc_hrl.registration.register_envs` (which registers the
    baseline ids with the others); calling it again is a no-op."""
    register_envs()
