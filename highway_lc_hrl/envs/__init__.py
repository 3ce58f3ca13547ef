"""The lane-change envs (registered ids in :data:`highway_lc_hrl.ENV_IDS`), the baseline envs
(:data:`highway_lc_hrl.registration.BASELINE_ENV_IDS`) and the rule-based policies."""

from highway_lc_hrl.envs.base import PHASES, LaneChangeBaseEnv
from highway_lc_hrl.envs.baselines import FlatLaneChangeEnv, IDMMobilLaneChangeEnv
from highway_lc_hrl.envs.car_following import CarFollowingEnv
from highway_lc_hrl.envs.config import TYPICAL_INITIAL_CONDITION, default_config
from highway_lc_hrl.envs.gap_acceptance import GapAcceptancePolicy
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
    "FlatLaneChangeEnv",
    "GapAcceptancePolicy",
    "GapAdjustmentEnv",
    "GapSeekingPolicy",
    "IDMFollowingPolicy",
    "IDMMobilLaneChangeEnv",
    "LaneChangeBaseEnv",
    "LaneChangeEnv",
    "LaneChangeObservation",
    "Measurements",
    "default_config",
    "scenario_config",
]
