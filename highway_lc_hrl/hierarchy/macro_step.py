"""The decision layer's semi-Markov view: one decision a_I held for up to ``decision_period`` steps.

:class:`MacroStepWrapper` wraps a control-rate ``lane-change-v0`` env. Each of its steps takes a
decision (``Discrete(2)``: 0 not now, 1 now) and drives the inner env for up to ``decision_period``
control steps with frozen longitudinal policies choosing the acceleration: the one the decision
selects, as in the paper (0: the car-following module, 1: the gap-adjustment module; the lane
change itself is started, executed and, on a later 0, withdrawn by the env). The macro step stops
early on termination or truncation. :class:`~highway_lc_hrl.hierarchy.HierarchicalAgent` applies
the same rule at control rate, so training and evaluation see the same closed loop.

Its reward is the discounted sum ``sum_{i<k} gamma^i r_i`` of the inner rewards (r_safe of eq. (4)
plus the collision and lane-change terms), with ``gamma`` from the env config; ``info`` adds
``macro_steps`` (k, the control steps actually taken), ``discount`` (``gamma^k``, what a learner
must bootstrap with: :class:`~highway_lc_hrl.hierarchy.SMDPReplayBuffer` reads it) and
``step_rewards``.

:class:`LaneChangeDecisionEnv` is the registered ``lane-change-decision-v0``: the wrapper around a
freshly built ``lane-change-v0``, constructed from a config dict like every highway-env env.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from highway_lc_hrl.envs.action import _Base
from highway_lc_hrl.envs.lane_change import LaneChangeEnv
from highway_lc_hrl.envs.policies import GapSeekingPolicy, IDMFollowingPolicy

#: A longitudinal policy: observation (as the env returns it) -> acceleration [m/s^2].
LongitudinalPolicy = Callable[[np.ndarray], Any]


class MacroStepWrapper(gym.Wrapper):
    """Turn ``lane-change-v0`` (control rate, ``Dict`` action) into the decision layer's SMDP.

    :param env: a ``lane-change-v0`` env (possibly wrapped).
    :param car_following_policy: drives the ego after decision 0; default
        :class:`~highway_lc_hrl.envs.policies.IDMFollowingPolicy`.
    :param gap_adjustment_policy: drives it after decision 1; default
        :class:`~highway_lc_hrl.envs.policies.GapSeekingPolicy`.
    :raises ValueError: for a non-callable policy or an inner env that is not ``lane-change-v0``.
    """

    def __init__(
        self,
        env: gym.Env,
        car_following_policy: LongitudinalPolicy | None = None,
        gap_adjustment_policy: LongitudinalPolicy | None = None,
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, LaneChangeEnv):
            raise ValueError(f"MacroStepWrapper wraps a lane-change-v0 env, got {type(base).__name__}")
        for name, policy in (
            ("car_following_policy", car_following_policy),
            ("gap_adjustment_policy", gap_adjustment_policy),
        ):
            if policy is not None and not callable(policy):
                raise ValueError(f"{name} must be a callable observation -> acceleration, got {policy!r}")
        self.base: LaneChangeEnv = base
        self.car_following_policy: LongitudinalPolicy = car_following_policy or IDMFollowingPolicy(base)
        self.gap_adjustment_policy: LongitudinalPolicy = gap_adjustment_policy or GapSeekingPolicy(base)
        self.action_space = gym.spaces.Discrete(2)
        self._obs: np.ndarray | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs = obs
        return obs, info

    def policy_for(self, decision: int) -> LongitudinalPolicy:
        """The module a decision selects: 0 the car-following policy, 1 the gap-adjustment policy."""
        return self.gap_adjustment_policy if decision == 1 else self.car_following_policy

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """One decision: up to ``decision_period`` control steps (see the module docstring).

        :param action: the decision, 0 or 1.
        :raises ValueError: for an invalid decision or a policy output outside ``acceleration_range``.
        """
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        decision = _Base._decision(action)
        config = self.base.config
        gamma = float(config["gamma"])
        obs = self._obs
        total, discount = 0.0, 1.0
        step_rewards: list[float] = []
        terminated = truncated = False
        info: dict[str, Any] = {}
        for _ in range(int(config["decision_period"])):
            policy = self.policy_for(decision)
            acceleration = self.base.action_type._acceleration(
                policy(obs), f"output of {type(policy).__name__}"
            )
            obs, reward, terminated, truncated, info = self.env.step(
                {"decision": decision, "acceleration": np.array([acceleration], dtype=np.float32)}
            )
            total += discount * float(reward)
            discount *= gamma
            step_rewards.append(float(reward))
            if terminated or truncated:
                break
        self._obs = obs
        info = {**info, "macro_steps": len(step_rewards), "discount": discount, "step_rewards": step_rewards}
        return obs, total, terminated, truncated, info


class LaneChangeDecisionEnv(MacroStepWrapper):
    """``lane-change-decision-v0``: :class:`MacroStepWrapper` around a new ``lane-change-v0``.

    :param config: the env config (``decision_period`` and ``gamma`` set the macro step).
    :param render_mode: as for every highway-env env.
    :param car_following_policy: see :class:`MacroStepWrapper`.
    :param gap_adjustment_policy: see :class:`MacroStepWrapper`.
    """

    def __init__(
        self,
        config: dict | None = None,
        render_mode: str | None = None,
        car_following_policy: LongitudinalPolicy | None = None,
        gap_adjustment_policy: LongitudinalPolicy | None = None,
    ) -> None:
        super().__init__(
            LaneChangeEnv(config=config, render_mode=render_mode),
            car_following_policy=car_following_policy,
            gap_adjustment_policy=gap_adjustment_policy,
        )
