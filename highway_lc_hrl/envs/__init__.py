"""The lane-change envs (registered ids in :data:`highway_lc_hrl.ENV_IDS`)."""

from highway_lc_hrl.envs.base import PHASES, LaneChangeBaseEnv
from highway_lc_hrl.envs.car_following import CarFollowingEnv
from highway_lc_hrl.envs.config import TYPICAL_INITIAL_CONDITION, default_config
from highway_lc_hrl.envs.gap_adjustment import GapAdjustmentEnv
from highway_lc_hrl.envs.lane_change import LaneChangeEnv
from highway_lc_hrl.envs.observation import LaneChangeObservation, Measurements
from highway_lc_hrl.envs.policies import GapSeekingPolicy, IDMFollowingPolicy
from highway_lc_hrl.envs.scenarios import SCENARIOS, scenario_config

__all__ = [
    "PHASES",
    "SCENARIOS",
    "TYPICAL_INITIAL_CONDITION",
    "CarFollowingEnv",
    "GapAdjustmentEnv",
    "GapSeekingPolicy",
    "IDMFollowingPolicy",
    "LaneChangeBaseEnv",
    "LaneChangeEnv",
    "LaneChangeObservation",
    "Measurements",
    "default_config",
    "scenario_config",
]
