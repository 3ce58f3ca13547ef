"""``gap-adjustment-v0``: the ego was told "change lane now" (reward R_A, eq. (11)-(13))."""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

from highway_lc_hrl.envs.action import AccelerationAction
from highway_lc_hrl.envs.base import LaneChangeBaseEnv


class GapAdjustmentEnv(LaneChangeBaseEnv):
    """Gap-adjustment module's task: action ``Box(1)`` acceleration [m/s^2]; reward
    ``R_A = r_dis + R_dv`` (+ the comfort term, + ``collision_reward``, + ``lane_change_reward`` on
    completion).

    The episode starts in the ``adjusting`` phase: the lane change starts by itself as soon as the
    gap is safe (:meth:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv.gap_is_safe`) and is executed by
    the ego's quintic + Pure Pursuit controller while the agent keeps controlling the acceleration;
    the episode ends when it completes (``terminate_on_lane_change``).
    """

    ACTION_TYPE = AccelerationAction
    INITIAL_PHASE: ClassVar[str] = "adjusting"

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        return terms["gap_adjustment"] + terms["comfort"] + terms["collision"] + terms["lane_change"]
