"""Idempotent registration of the package's environments with gymnasium."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

#: Registered ids mapped to their entry points.
ENV_IDS: dict[str, str] = {
    "car-following-v0": "highway_lc_hrl.envs:CarFollowingEnv",
    "gap-adjustment-v0": "highway_lc_hrl.envs:GapAdjustmentEnv",
    "lane-change-decision-v0": "highway_lc_hrl.hierarchy.macro_step:LaneChangeDecisionEnv",
    "lane-change-v0": "highway_lc_hrl.envs:LaneChangeEnv",
}


def register_envs() -> None:
    """Register every env id once; calling it again is a no-op."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id in registry:
            continue
        register(id=env_id, entry_point=entry_point)
