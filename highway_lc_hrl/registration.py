"""Idempotent registration of the package's environments with gymnasium: the one list of ids."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

#: The paper's envs: registered ids mapped to their entry points.
ENV_IDS: dict[str, str] = {
    "car-following-v0": "highway_lc_hrl.envs:CarFollowingEnv",
    "gap-adjustment-v0": "highway_lc_hrl.envs:GapAdjustmentEnv",
    "lane-change-decision-v0": "highway_lc_hrl.hierarchy.macro_step:LaneChangeDecisionEnv",
    "lane-change-v0": "highway_lc_hrl.envs:LaneChangeEnv",
}

#: The baseline envs (:mod:`highway_lc_hrl.envs.baselines`), registered alongside: registered ids
#: mapped to their entry points. ``gym.make("highway_lc_hrl:<id>")`` and the legacy
#: ``gym.make("highway_lc_hrl.baselines:<id>")`` both reach them.
BASELINE_ENV_IDS: dict[str, str] = {
    "idm-mobil-lane-change-v0": "highway_lc_hrl.envs.baselines:IDMMobilLaneChangeEnv",
    "flat-lane-change-v0": "highway_lc_hrl.envs.baselines:FlatLaneChangeEnv",
}

#: highway-env's own highway with our ego and discretionary lane changes to both sides
#: (:mod:`highway_lc_hrl.envs.highway`): registered id mapped to its entry point.
HIGHWAY_ENV_IDS: dict[str, str] = {
    "highway-lane-change-v0": "highway_lc_hrl.envs.highway:HighwayLaneChangeEnv",
    "highway-lane-change-decision-v0": "highway_lc_hrl.hierarchy.macro_step:HighwayLaneChangeDecisionEnv",
}

#: The SUMO co-simulation (:mod:`highway_lc_hrl.sumo`, extra ``sumo``): registered id mapped to its
#: entry point (making it needs SUMO installed).
SUMO_ENV_IDS: dict[str, str] = {
    "sumo-lane-change-v0": "highway_lc_hrl.sumo.env:SumoLaneChangeEnv",
}


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS`, :data:`BASELINE_ENV_IDS`, :data:`HIGHWAY_ENV_IDS` and
    :data:`SUMO_ENV_IDS`
    once; calling it again is a no-op."""
    for env_id, entry_point in {**ENV_IDS, **BASELINE_ENV_IDS, **HIGHWAY_ENV_IDS, **SUMO_ENV_IDS}.items():
        if env_id in registry:
            continue
        register(id=env_id, entry_point=entry_point)
