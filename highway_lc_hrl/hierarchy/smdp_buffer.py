"""A replay buffer for semi-Markov (macro-step) transitions, for SB3's off-policy learners.

SB3 bootstraps with ``replay_data.discounts`` in place of ``gamma`` when the buffer provides them
(DQN, TD3, SAC). :class:`SMDPReplayBuffer` stores ``gamma^k`` for each transition, where k is the
number of control steps the macro step lasted (``info["macro_steps"]``, written by
:class:`~highway_lc_hrl.hierarchy.MacroStepWrapper`), so that the target is
``R + (1 - done) gamma^k max_a' Q(s', a')`` with ``R`` the macro step's discounted reward sum.

Use it through the learner's arguments::

    DQN("MlpPolicy", env, gamma=0.99, replay_buffer_class=SMDPReplayBuffer,
        replay_buffer_kwargs={"gamma": 0.99})
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


class SMDPReplayBuffer(ReplayBuffer):
    """SB3 ``ReplayBuffer`` that also stores each transition's bootstrap discount ``gamma^k``.

    :param buffer_size: capacity [transitions].
    :param observation_space: observation space.
    :param action_space: action space.
    :param device: torch device.
    :param n_envs: number of parallel envs.
    :param optimize_memory_usage: unsupported (must be ``False``).
    :param handle_timeout_termination: bootstrap through truncations, as SB3's buffer does.
    :param gamma: the learner's per-control-step discount; must equal the one the env used to sum
        the macro step's rewards (``info["discount"]`` is checked against ``gamma^k``).
    """

    discounts: np.ndarray

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        gamma: float = 0.99,
    ) -> None:
        if optimize_memory_usage:
            raise ValueError("SMDPReplayBuffer does not support optimize_memory_usage=True")
        if not (math.isfinite(gamma) and 0.0 <= gamma <= 1.0):
            raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=False,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.gamma = float(gamma)
        self.discounts = np.ones((self.buffer_size, self.n_envs), dtype=np.float32)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store a batch of macro-step transitions (one per env) with their discounts.

        :raises ValueError: when an info lacks ``macro_steps`` or its ``discount`` disagrees with
            the learner's ``gamma``.
        """
        discounts = []
        for i, info in enumerate(infos):
            k = info.get("macro_steps")
            if not isinstance(k, int | np.integer) or k < 1:
                raise ValueError(
                    f"env {i}: info['macro_steps'] missing or invalid ({k!r}); SMDPReplayBuffer needs "
                    "macro-step transitions (lane-change-decision-v0 / MacroStepWrapper)"
                )
            discount = self.gamma ** int(k)
            reported = info.get("discount")
            if reported is not None and not math.isclose(
                float(reported), discount, rel_tol=1e-6, abs_tol=1e-9
            ):
                raise ValueError(
                    f"env {i}: the env discounted its macro step with gamma^k = {reported!r} but the "
                    f"learner's gamma^{k} = {discount!r}; set the env config 'gamma' to the learner's gamma"
                )
            discounts.append(discount)
        self.discounts[self.pos] = np.asarray(discounts, dtype=np.float32)
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        # SB3 draws batch and env indices from numpy's global generator (seeded by set_random_seed).
        env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))  # noqa: NPY002
        not_timeout = 1.0 - self.timeouts[batch_inds, env_indices]
        obs = self._normalize_obs(self.observations[batch_inds, env_indices, :], env)
        next_obs = self._normalize_obs(self.next_observations[batch_inds, env_indices, :], env)
        assert isinstance(obs, np.ndarray) and isinstance(next_obs, np.ndarray)
        return ReplayBufferSamples(
            observations=self.to_torch(obs),
            actions=self.to_torch(self.actions[batch_inds, env_indices, :]),
            next_observations=self.to_torch(next_obs),
            dones=self.to_torch((self.dones[batch_inds, env_indices] * not_timeout).reshape(-1, 1)),
            rewards=self.to_torch(
                self._normalize_reward(self.rewards[batch_inds, env_indices].reshape(-1, 1), env)
            ),
            discounts=self.to_torch(self.discounts[batch_inds, env_indices].reshape(-1, 1)),
        )
