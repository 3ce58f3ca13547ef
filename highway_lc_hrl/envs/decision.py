"""``lane-change-decision-v0``: the decision layer's task, a semi-Markov decision process.

One env step is one *decision* a_I (``Discrete(2)``: 0 not now, 1 now) held for up to
``decision_period`` control steps, while frozen longitudinal policies drive the ego: the
car-following policy in the ``following`` phase, the gap-adjustment policy otherwise. The macro
step stops early on termination or truncation.

The reward is the discounted sum of the per-control-step r_safe (eq. (4), plus
``collision_reward`` and ``lane_change_reward``): ``sum_i gamma^i r_i`` with ``gamma`` from the
config (set it to the learner's discount). ``info`` carries ``macro_steps`` (k, the control steps
actually taken), ``discount`` (``gamma^k``, what the learner must use to bootstrap; see
:class:`highway_lc_hrl.hierarchy.SMDPReplayBuffer`) and ``step_rewards``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from highway_lc_hrl.envs.action import DecisionAction, ParsedAction
from highway_lc_hrl.envs.base import LaneChangeBaseEnv
from highway_lc_hrl.envs.policies import GapSeekingPolicy, IDMFollowingPolicy

#: A longitudinal policy: observation (as the env returns it) -> acceleration [m/s^2].
LongitudinalPolicy = Callable[[np.ndarray], Any]


class LaneChangeDecisionEnv(LaneChangeBaseEnv):
    """Decision layer's task (see the module docstring).

    :param config: env config.
    :param render_mode: as for every highway-env env.
    :param car_following_policy: drives the ego after decision 0; default
        :class:`~highway_lc_hrl.envs.policies.IDMFollowingPolicy`.
    :param gap_adjustment_policy: drives the ego after decision 1; default
        :class:`~highway_lc_hrl.envs.policies.GapSeekingPolicy`.
    """

    ACTION_TYPE = DecisionAction
    INITIAL_PHASE: ClassVar[str] = "following"

    def __init__(
        self,
        config: dict | None = None,
        render_mode: str | None = None,
        car_following_policy: LongitudinalPolicy | None = None,
        gap_adjustment_policy: LongitudinalPolicy | None = None,
    ) -> None:
        for name, policy in (
            ("car_following_policy", car_following_policy),
            ("gap_adjustment_policy", gap_adjustment_policy),
        ):
            if policy is not None and not callable(policy):
                raise ValueError(f"{name} must be a callable observation -> acceleration, got {policy!r}")
        self.car_following_policy: LongitudinalPolicy = car_following_policy or IDMFollowingPolicy(self)
        self.gap_adjustment_policy: LongitudinalPolicy = gap_adjustment_policy or GapSeekingPolicy(self)
        super().__init__(config, render_mode)

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        r_safe = terms["decision_now"] if self.decision == 1 else terms["decision_not_now"]
        return r_safe + terms["collision"] + terms["lane_change"]

    def longitudinal_policy(self) -> LongitudinalPolicy:
        """The module driving the ego in the current phase."""
        return (
            self.car_following_policy
            if self.phase in ("following", "completed")
            else self.gap_adjustment_policy
        )

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One decision: up to ``decision_period`` control steps (see the module docstring)."""
        if self.road is None or self.vehicle is None:
            raise RuntimeError("call reset() before step()")
        decision = self.action_type.parse(action).decision
        assert decision is not None
        gamma = float(self.config["gamma"])
        total, discount = 0.0, 1.0
        step_rewards: list[float] = []
        terminated = truncated = False
        obs = self.observation_type.observe()
        for _ in range(int(self.config["decision_period"])):
            self._apply_decision(decision)
            policy = self.longitudinal_policy()
            acceleration = self.action_type._acceleration(policy(obs), f"output of {type(policy).__name__}")
            self._control_step(ParsedAction(decision, acceleration))
            obs = self.observation_type.observe()
            r = self._reward(action)
            total += discount * r
            discount *= gamma
            step_rewards.append(r)
            terminated = self._is_terminated()
            truncated = self._is_truncated() and not terminated
            if terminated or truncated:
                break
        info = self._info(obs, action)
        info["macro_steps"] = len(step_rewards)
        info["discount"] = discount
        info["step_rewards"] = step_rewards
        if self.render_mode == "human":
            self.render()
        return obs, total, terminated, truncated, info
