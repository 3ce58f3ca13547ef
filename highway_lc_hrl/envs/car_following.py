"""``car-following-v0``: the ego keeps its lane behind its leader (reward R_C, eq. (8)-(10))."""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

from highway_lc_hrl.envs.action import AccelerationAction
from highway_lc_hrl.envs.base import LaneChangeBaseEnv


class CarFollowingEnv(LaneChangeBaseEnv):
    """Car-following module's task: action ``Box(1)`` acceleration [m/s^2]; reward
    ``R_C = R_dis + R_dv`` (+ the comfort term, + ``collision_reward`` on a crash). The ego never
    changes lane."""

    ACTION_TYPE = AccelerationAction
    INITIAL_PHASE: ClassVar[str] = "following"
    ENDS_ON_LANE_CHANGE: ClassVar[bool] = False

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        return terms["car_following"] + terms["comfort"] + terms["collision"]
