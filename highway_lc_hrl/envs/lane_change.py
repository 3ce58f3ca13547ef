"""``lane-change-v0``: the whole system at control rate, for evaluation."""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

from highway_lc_hrl.envs.action import LaneChangeAction
from highway_lc_hrl.envs.base import LaneChangeBaseEnv


class LaneChangeEnv(LaneChangeBaseEnv):
    """Both layers' outputs every control step: action
    ``Dict(decision=Discrete(n), acceleration=Box(1))`` (``n`` = 4 in the ``gaps`` decision space:
    0 keep the lane, 1-3 the gap behind / beside / ahead; 2 in ``paper``: 0 not now, 1 now).

    The reward is the decision layer's r_safe (eq. (4)) for the decision given (every decision other
    than 0 is eq. (4)'s a_I = 1, towards the chosen gap), plus
    ``collision_reward`` and ``lane_change_reward``; every term is in ``info["rewards"]``.
    """

    ACTION_TYPE = LaneChangeAction
    INITIAL_PHASE: ClassVar[str] = "following"

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        r_safe = terms["decision_not_now"] if self.decision == 0 else terms["decision_now"]
        return r_safe + terms["collision"] + terms["lane_change"]
