"""The decision layer's semi-Markov view: one decision a_I held for up to ``decision_period`` steps.

:class:`MacroStepWrapper` wraps a control-rate ``lane-change-v0`` env. Each of its steps takes a
decision (``Discrete(2)`` in the paper's decision space: 0 not now, 1 now; ``Discrete(4)`` in
``gaps``: 0 keep the lane, 1-3 the gap behind / beside / ahead) and drives the inner env for up to
``decision_period`` control steps with frozen longitudinal policies choosing the acceleration: the
one the decision selects, as in the paper (0: the car-following module, any other: the
gap-adjustment module; the lane change itself is started, executed and aborted by the env's
executor). Macro steps start on the env's decision clock (every ``decision_period`` control steps),
so a gap decision is resolved at its first control step and held for the rest. The macro step stops
early on termination or truncation. :class:`~highway_lc_hrl.hierarchy.HierarchicalAgent` applies
the same rule at control rate, so training and evaluation see the same closed loop.

Its reward is the discounted sum ``sum_{i<k} gamma^i r_i`` of the inner rewards (r_safe of eq. (4)
plus the collision and lane-change terms), with ``gamma`` from the env config; ``info`` adds
``macro_steps`` (k, the control steps actually taken), ``discount`` (``gamma^k``, what a learner
must bootstrap with: :class:`~highway_lc_hrl.hierarchy.SMDPReplayBuffer` reads it) and
``step_rewards``.

**Failures inside a macro step.** A longitudinal policy is called on each control step's fresh
observation, so its output cannot be validated before the macro step starts, and highway-env has no
snapshot/restore of a running simulation. The wrapper therefore keeps this contract:

- a failure before the first control step (the policy raises, or returns something that is not an
  acceleration in ``acceleration_range``) propagates unchanged and leaves everything as it was: the
  inner env has not moved, and ``step`` may be called again;
- a failure after ``k >= 1`` control steps (or inside the inner env's ``step``) raises
  :class:`MacroStepError`, chained to the original exception, carrying the partial transition
  (``control_steps``, the last ``observation``, ``step_rewards``, the discounted ``reward``,
  ``info``). The inner env has advanced ``k`` control steps and cannot be rewound, so the wrapper
  marks the episode as failed: every later ``step`` raises ``RuntimeError`` until ``reset``. No
  stale observation is ever used.

:class:`LaneChangeDecisionEnv` is the registered ``lane-change-decision-v0``: the wrapper around a
freshly built ``lane-change-v0``, constructed from a config dict like every highway-env env.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np

from highway_lc_hrl.envs.action import LaneChangeAction
from highway_lc_hrl.envs.base import LaneChangeBaseEnv
from highway_lc_hrl.envs.highway import HighwayLaneChangeEnv
from highway_lc_hrl.envs.lane_change import LaneChangeEnv
from highway_lc_hrl.envs.policies import GapSeekingPolicy, IDMFollowingPolicy

#: A longitudinal policy: observation (as the env returns it) -> acceleration [m/s^2].
LongitudinalPolicy = Callable[[np.ndarray], Any]


class MacroStepError(RuntimeError):
    """A macro step failed after the inner env had advanced; the episode cannot go on (see the module).

    :param message: what failed, and after how many control steps.
    :param control_steps: control steps the inner env advanced before the failure (k >= 1, or 0 when
        the inner env's own ``step`` failed on the first one).
    :param observation: the inner env's last observation (after those ``control_steps``).
    :param step_rewards: the inner rewards of those control steps.
    :param reward: their discounted sum ``sum_i gamma^i r_i``.
    :param info: the inner env's last ``info`` (empty if none).
    """

    def __init__(
        self,
        message: str,
        control_steps: int,
        observation: np.ndarray,
        step_rewards: list[float],
        reward: float,
        info: dict[str, Any],
    ) -> None:
        super().__init__(message)
        self.control_steps = control_steps
        self.observation = observation
        self.step_rewards = step_rewards
        self.reward = reward
        self.info = info


class MacroStepWrapper(gym.Wrapper):
    """Turn ``lane-change-v0`` (control rate, ``Dict`` action) into the decision layer's SMDP.

    :param env: a ``lane-change-v0`` env (possibly wrapped), or ``highway-lane-change-v0``.
    :param car_following_policy: drives the ego after decision 0; default
        :class:`~highway_lc_hrl.envs.policies.IDMFollowingPolicy`.
    :param gap_adjustment_policy: drives it after any other decision; default
        :class:`~highway_lc_hrl.envs.policies.GapSeekingPolicy`.
    :raises ValueError: for a non-callable policy or an inner env whose action is not a decision and
        an acceleration (``lane-change-v0``, ``highway-lane-change-v0``).
    """

    def __init__(
        self,
        env: gym.Env,
        car_following_policy: LongitudinalPolicy | None = None,
        gap_adjustment_policy: LongitudinalPolicy | None = None,
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not (isinstance(base, LaneChangeBaseEnv) and issubclass(base.ACTION_TYPE, LaneChangeAction)):
            raise ValueError(
                "MacroStepWrapper wraps an env whose action is a decision and an acceleration "
                f"(lane-change-v0, highway-lane-change-v0), got {type(base).__name__}"
            )
        for name, policy in (
            ("car_following_policy", car_following_policy),
            ("gap_adjustment_policy", gap_adjustment_policy),
        ):
            if policy is not None and not callable(policy):
                raise ValueError(f"{name} must be a callable observation -> acceleration, got {policy!r}")
        self.base: LaneChangeBaseEnv = base
        self.car_following_policy: LongitudinalPolicy = car_following_policy or IDMFollowingPolicy(base)
        self.gap_adjustment_policy: LongitudinalPolicy = gap_adjustment_policy or GapSeekingPolicy(base)
        self.action_space = gym.spaces.Discrete(base.action_type.decision_count)
        self._obs: np.ndarray | None = None
        #: why the episode cannot go on (a macro step failed part-way), or None.
        self._failed: str | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.action_space = gym.spaces.Discrete(self.base.action_type.decision_count)
        self._obs = obs
        self._failed = None
        return obs, info

    def policy_for(self, decision: int) -> LongitudinalPolicy:
        """The module a decision selects: 0 the car-following policy, any other the gap-adjustment policy."""
        return self.car_following_policy if decision == 0 else self.gap_adjustment_policy

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """One decision: up to ``decision_period`` control steps (see the module docstring).

        :param action: the decision, an integer in ``[0, action_space.n)``.
        :raises ValueError: for an invalid decision, or a policy output outside ``acceleration_range``
            on the first control step (nothing has moved; see the module docstring).
        :raises MacroStepError: when a policy or the inner env fails after the inner env has started
            to advance; the episode must then be reset.
        :raises RuntimeError: before ``reset``, and after a :class:`MacroStepError` until ``reset``.
        """
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        if self._failed is not None:
            raise RuntimeError(f"{self._failed}; call reset() before step()")
        decision = self.base.action_type.parse_decision(action)
        config = self.base.config
        gamma = float(config["gamma"])
        period = int(config["decision_period"])
        obs = self._obs
        total, discount = 0.0, 1.0
        step_rewards: list[float] = []
        terminated = truncated = False
        info: dict[str, Any] = {}
        role = "car-following" if decision == 0 else "gap-adjustment"
        for _ in range(period):
            policy = self.policy_for(decision)
            stage = f"{type(policy).__name__} (the {role} policy)"
            try:
                acceleration = self.base.action_type.parse_acceleration(policy(obs), f"output of {stage}")
                stage = "the inner env's step"
                obs, reward, terminated, truncated, info = self.env.step(
                    {"decision": decision, "acceleration": np.array([acceleration], dtype=np.float32)}
                )
            except Exception as exc:
                if not step_rewards and stage != "the inner env's step":
                    raise  # nothing has moved: the macro step is atomic
                self._obs = obs
                self._failed = (
                    f"the last macro step failed in {stage} after {len(step_rewards)} of {period} "
                    "control steps"
                )
                raise MacroStepError(
                    f"{self._failed} ({type(exc).__name__}: {exc}); the inner env has advanced and "
                    "cannot be rewound: call reset()",
                    control_steps=len(step_rewards),
                    observation=obs,
                    step_rewards=step_rewards,
                    reward=total,
                    info=info,
                ) from exc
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

    #: The control-rate env it builds and wraps.
    INNER_ENV: ClassVar[type[LaneChangeBaseEnv]] = LaneChangeEnv

    def __init__(
        self,
        config: dict | None = None,
        render_mode: str | None = None,
        car_following_policy: LongitudinalPolicy | None = None,
        gap_adjustment_policy: LongitudinalPolicy | None = None,
    ) -> None:
        super().__init__(
            self.INNER_ENV(config=config, render_mode=render_mode),
            car_following_policy=car_following_policy,
            gap_adjustment_policy=gap_adjustment_policy,
        )


class HighwayLaneChangeDecisionEnv(LaneChangeDecisionEnv):
    """``highway-lane-change-decision-v0``: :class:`MacroStepWrapper` around a new
    ``highway-lane-change-v0`` (7 decisions: keep, or a gap on either side); the same parameters."""

    INNER_ENV: ClassVar[type[LaneChangeBaseEnv]] = HighwayLaneChangeEnv
