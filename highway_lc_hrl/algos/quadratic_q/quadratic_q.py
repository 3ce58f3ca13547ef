"""QuadraticQ: Q-learning with the quadratic Q-function of Shi et al. (2019), eq. (7), as an SB3 algorithm."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar, Literal, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import get_parameters_by_name
from torch.nn import functional as F

from highway_lc_hrl.algos.quadratic_q.checks import (
    MAX_ACTION_MAGNITUDE,
    NonFiniteError,
    check_action_space,
    check_hyperparameters,
    is_finite,
)
from highway_lc_hrl.algos.quadratic_q.policies import MlpPolicy, QuadraticQNetwork, QuadraticQPolicy

__all__ = ["MAX_ACTION_MAGNITUDE", "NonFiniteError", "QuadraticQ"]

SelfQuadraticQ = TypeVar("SelfQuadraticQ", bound="QuadraticQ")


def polyak(parameters: Sequence[th.Tensor], targets: Sequence[th.Tensor], tau: float) -> None:
    """``target <- (1 - tau) target + tau parameter`` for every pair, in place: the arithmetic of
    SB3's ``polyak_update`` (multiply, then add with ``alpha=tau``), in two fused list operations.

    :param parameters: the online tensors
    :param targets: the target tensors, in the same order and shapes
    :param tau: the Polyak coefficient in (0, 1]
    """
    if len(parameters) != len(targets):
        raise ValueError(f"polyak: {len(parameters)} parameters for {len(targets)} targets")
    with th.no_grad():
        th._foreach_mul_(list(targets), 1.0 - tau)
        th._foreach_add_(list(targets), list(parameters), alpha=tau)


class QuadraticQ(OffPolicyAlgorithm):
    """Q-learning with a quadratic Q-function: the adjustment layer of Shi et al. (2019), section III.B.

    The action-value is eq. (7), ``Q(s, a) = A(s) (B(s) - a)^2 + C(s)``, with ``A <= 0`` (softplus),
    ``B`` bounded to the action box (tanh, in SB3's rescaled units [-1, 1]) and ``C`` free; see
    :class:`~highway_lc_hrl.algos.quadratic_q.policies.QuadraticQPolicy` for the networks (Fig. 3) and their
    initial values (section IV.B). Because ``Q`` is a concave parabola whose vertex lies inside the box,
    ``argmax_a Q = B(s)`` and ``max_a Q = C(s)`` exactly, so:

    * the greedy action is ``B(s)`` (no actor, no inner optimisation);
    * the TD target is ``r + gamma (1 - done) C_target(s')`` (``done`` excludes time-limit truncations,
      which SB3's replay buffer bootstraps);
    * the loss is ``(Q(s, a) - target)^2`` (or Huber) on replayed transitions.

    For an ``n``-dimensional ``Box`` action (the paper's case is ``n = 1``) the curvature is **diagonal**:
    ``Q = sum_i A_i(s) (B_i(s) - a_i)^2 + C(s)``. This keeps the closed-form maximum exact but cannot
    represent interactions between action components (the full NAF matrix ``P(s)`` would). Actions of any
    ``Box`` shape are flattened for the networks. Other action spaces raise ``TypeError``.

    **Exploration** (``predict(deterministic=False)`` and data collection): with probability epsilon a
    uniformly random action from the box, otherwise the greedy ``B(s)``. Epsilon decays linearly from
    ``exploration_initial_eps`` to ``exploration_final_eps`` over ``exploration_steps`` environment steps
    counted by ``num_timesteps`` (absolute, not a fraction of ``learn(total_timesteps)``; it continues
    across ``save``/``load`` and ``learn(..., reset_num_timesteps=False)``, and restarts when
    ``num_timesteps`` is reset). During collection an optional SB3 ``action_noise`` is added to the greedy
    action (in rescaled units) and the noisy action is clipped into the box; random actions get no noise.
    Before ``learning_starts`` steps every action is uniformly random, as in SB3.

    **Target network**: ``Q_target`` tracks the online network by Polyak averaging with ``tau`` every
    ``target_update_interval`` gradient steps; ``tau=1`` with ``target_update_interval=N`` is a periodic
    hard copy (DQN style, but counted in gradient steps so that it does not depend on ``n_envs``).

    **Non-finite data** raise :class:`NonFiniteError` (a ``ValueError``) at the step they occur, before
    anything is stored or updated, rather than being skipped: a NaN or infinite observation (at reset
    or after a step, terminal observations included) or reward, naming the env index and the env step;
    a non-finite TD loss or gradient norm, naming the gradient step (the parameters are left as they
    were before that step). ``predict`` on a non-finite observation raises ``ValueError``. Action
    boxes with a bound beyond :data:`MAX_ACTION_MAGNITUDE` (1e6), or a zero-width dimension, are
    refused at construction. The checks read the data only: for finite data the run is unchanged.

    Defaults follow section IV.B where the paper gives a value (learning rate 5e-4, replay buffer 5,000,
    batch 64, epsilon 1 -> 0.1 over 300,000 steps, C initialised at -60); the others (gamma, tau,
    learning_starts, loss, gradient clipping) are the paper's silence filled with SB3-like choices.

    :param policy: the policy model to use (``"MlpPolicy"`` or a ``QuadraticQPolicy`` subclass)
    :param env: the environment to learn from (if registered in gymnasium, can be a str)
    :param learning_rate: Adam learning rate, or a schedule of the progress remaining (1 -> 0)
    :param buffer_size: replay buffer size [transitions]
    :param learning_starts: env steps of uniformly random actions collected before learning starts [steps]
    :param batch_size: minibatch size per gradient step [transitions]
    :param tau: Polyak coefficient of the target update, in (0, 1]; 1 means a hard copy
    :param gamma: discount factor per env step
    :param train_freq: update the model every ``train_freq`` steps, or a tuple ``(n, "step" | "episode")``
    :param gradient_steps: gradient steps after each rollout; -1 means as many as env steps collected
    :param action_noise: optional SB3 action noise added to the greedy action during collection, in rescaled
        units (the action box is [-1, 1] there); the sum is clipped into the box
    :param replay_buffer_class: replay buffer class (``ReplayBuffer`` by default)
    :param replay_buffer_kwargs: keyword arguments for the replay buffer
    :param optimize_memory_usage: memory-efficient replay buffer variant (see SB3)
    :param n_steps: n-step returns with SB3's ``NStepReplayBuffer`` when > 1
    :param target_update_interval: target update every this many gradient steps [gradient steps]
    :param exploration_initial_eps: epsilon at ``num_timesteps = 0``, in [0, 1]
    :param exploration_final_eps: epsilon from ``exploration_steps`` on, in [0, 1]
    :param exploration_steps: length of the linear epsilon decay [env steps, summed over envs]
    :param loss: ``"mse"`` (default) or ``"huber"`` (smooth L1) TD loss
    :param max_grad_norm: gradient-norm clipping threshold (``float("inf")`` disables it)
    :param stats_window_size: episodes averaged for the rollout logs
    :param tensorboard_log: tensorboard log directory (None: no tensorboard)
    :param policy_kwargs: keyword arguments for the policy (``net_arch``, ``activation_fn``, ``initial_a``,
        ``initial_c``, ...), see ``QuadraticQPolicy``
    :param verbose: 0 no output, 1 info, 2 debug
    :param seed: seed for the pseudo-random generators (python, numpy, torch, env, action space)
    :param device: torch device (``"auto"``, ``"cpu"``, ``"cuda"``, ...)
    :param _init_setup_model: whether to build the networks at construction
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy}
    policy: QuadraticQPolicy
    q_net: QuadraticQNetwork
    q_net_target: QuadraticQNetwork
    action_space: spaces.Box

    def __init__(
        self,
        policy: str | type[QuadraticQPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 5e-4,
        buffer_size: int = 5_000,
        learning_starts: int = 100,
        batch_size: int = 64,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        target_update_interval: int = 1,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.1,
        exploration_steps: int = 300_000,
        loss: Literal["mse", "huber"] = "mse",
        max_grad_norm: float = 10.0,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        check_hyperparameters(
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            gradient_steps=gradient_steps,
            target_update_interval=target_update_interval,
            exploration_initial_eps=exploration_initial_eps,
            exploration_final_eps=exploration_final_eps,
            exploration_steps=exploration_steps,
            loss=loss,
            max_grad_norm=max_grad_norm,
        )
        buffer_size, learning_starts, batch_size = int(buffer_size), int(learning_starts), int(batch_size)
        gradient_steps, target_update_interval = int(gradient_steps), int(target_update_interval)
        exploration_steps = int(exploration_steps)
        # Check the action space before SB3 does (it asserts), so that the error names the problem.
        env = maybe_make_env(env, verbose)
        check_action_space(getattr(env, "action_space", None))
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            # Checked by ``_check_action_space`` instead, which raises a TypeError naming the space.
            supported_action_spaces=None,
            support_multi_env=True,
        )
        # Without an env (``load`` without one) the space arrives later, with the saved data.
        check_action_space(getattr(self, "action_space", None))
        self.target_update_interval = target_update_interval
        self.exploration_initial_eps = float(exploration_initial_eps)
        self.exploration_final_eps = float(exploration_final_eps)
        self.exploration_steps = int(exploration_steps)
        self.loss = loss
        self.max_grad_norm = float(max_grad_norm)
        #: current epsilon of the epsilon-greedy exploration
        self.exploration_rate = self.exploration_initial_eps
        #: generator of the exploration draws (epsilon coin flips and uniform actions), seeded by ``seed``
        self._exploration_rng = np.random.default_rng(seed)

        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        check_action_space(self.action_space)
        super()._setup_model()
        self._create_aliases()
        # Copy running stats (batch norm), as SB3's DQN does (GH issue #996).
        self.batch_norm_stats = get_parameters_by_name(self.q_net, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.q_net_target, ["running_"])
        # The parameter lists, once: loading replaces their values in place, not the tensors.
        self._q_parameters = list(self.q_net.parameters())
        self._q_target_parameters = list(self.q_net_target.parameters())
        self.exploration_rate = self.exploration_schedule(self.num_timesteps)

    def _create_aliases(self) -> None:
        self.q_net = self.policy.q_net
        self.q_net_target = self.policy.q_net_target

    def exploration_schedule(self, num_timesteps: int) -> float:
        """Epsilon after ``num_timesteps`` env steps: linear from initial to final over ``exploration_steps``.

        :param num_timesteps: env steps so far (summed over envs) [steps]
        :return: the probability of a uniformly random action
        """
        fraction = min(1.0, max(0.0, num_timesteps / self.exploration_steps))
        initial, final = self.exploration_initial_eps, self.exploration_final_eps
        return initial + fraction * (final - initial)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        result = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        # ``num_timesteps`` may just have been reset: epsilon follows it.
        self.exploration_rate = self.exploration_schedule(self.num_timesteps)
        if self._last_obs is not None and not is_finite(self._last_obs):
            raise NonFiniteError(f"the env's reset observation is not finite: {self._last_obs!r}")
        return result

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Refuse a non-finite observation or reward, then store the transition as SB3 does.

        :raises NonFiniteError: naming the quantity, the env index and the env step.
        """
        for i in range(len(infos)):
            terminal = infos[i].get("terminal_observation")
            for what, value in (
                ("reward", reward[i]),
                (
                    "observation",
                    new_obs[i] if not isinstance(new_obs, dict) else {k: v[i] for k, v in new_obs.items()},
                ),
                ("terminal observation", terminal),
            ):
                if value is not None and not is_finite(value):
                    raise NonFiniteError(
                        f"env {i} returned a non-finite {what} at env step {self.num_timesteps}: {value!r}; "
                        "QuadraticQ refuses it (one NaN would spread to every parameter)"
                    )
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def _on_step(self) -> None:
        """Update epsilon after each vectorised env step (called by ``collect_rollouts``)."""
        self.exploration_rate = self.exploration_schedule(self.num_timesteps)
        self.logger.record("rollout/exploration_rate", self.exploration_rate)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """Sample the replay buffer, regress Q(s, a) on the closed-form TD target, update the target network.

        :param gradient_steps: number of gradient steps
        :param batch_size: minibatch size [transitions]
        """
        assert self.replay_buffer is not None
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

        # per step: loss, mean A, mean B, mean C (read back once at the end: no host sync per step)
        statistics: list[th.Tensor] = []
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                # max_a' Q_target(s', a') = C_target(s') exactly (B is inside the action box).
                next_values = self.q_net_target.value(replay_data.next_observations)
                target_q = replay_data.rewards + (1 - replay_data.dones) * discounts * next_values

            a, b, c = self.q_net.coefficients(replay_data.observations)
            actions = replay_data.actions.reshape(a.shape)
            current_q = (a * (b - actions) ** 2).sum(dim=1, keepdim=True) + c

            if self.loss == "huber":
                loss = F.smooth_l1_loss(current_q, target_q)
            else:
                loss = F.mse_loss(current_q, target_q)

            self.policy.optimizer.zero_grad()
            loss.backward()
            # foreach: one multi-tensor norm and scale (the per-tensor loop's numbers, bit for bit)
            grad_norm = th.nn.utils.clip_grad_norm_(self._q_parameters, self.max_grad_norm, foreach=True)
            loss_value, grad_norm_value = (float(v) for v in th.stack((loss.detach(), grad_norm)).tolist())
            if not math.isfinite(loss_value):
                raise NonFiniteError(
                    f"the TD loss is {loss_value} at gradient step {self._n_updates + 1} (env step "
                    f"{self.num_timesteps}); the parameters were not updated"
                )
            if not math.isfinite(grad_norm_value):
                raise NonFiniteError(
                    f"the gradient norm is {grad_norm_value} at gradient step {self._n_updates + 1} "
                    f"(env step {self.num_timesteps}); the parameters were not updated"
                )
            self.policy.optimizer.step()

            self._n_updates += 1
            if self._n_updates % self.target_update_interval == 0:
                polyak(self._q_parameters, self._q_target_parameters, self.tau)
                if self.batch_norm_stats:
                    polyak(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

            with th.no_grad():
                statistics.append(th.stack((loss.detach(), a.mean(), b.mean(), c.mean())))

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if statistics:
            losses, a_means, b_means, c_means = th.stack(statistics).T.tolist()
            self.logger.record("train/loss", float(np.mean(losses)))
            self.logger.record("train/A_mean", float(np.mean(a_means)))
            self.logger.record("train/B_mean", float(np.mean(b_means)))
            self.logger.record("train/C_mean", float(np.mean(c_means)))

    def set_random_seed(self, seed: int | None = None) -> None:
        """Seed python, numpy, torch, the env, the action space and the exploration generator.

        :param seed: the seed (None: leave every generator as it is)
        """
        super().set_random_seed(seed)
        if seed is not None:
            self._exploration_rng = np.random.default_rng(seed)

    def _random_scaled_actions(self, n: int) -> np.ndarray:
        """Uniformly random actions in the rescaled box [-1, 1].

        :param n: number of actions
        :return: shape ``(n, *action_shape)``
        """
        shape = (n, *self.action_space.shape)
        return self._exploration_rng.uniform(-1.0, 1.0, size=shape).astype(np.float32)

    def _epsilon_mask(self, n: int) -> np.ndarray:
        """Which of ``n`` actions to replace by a uniformly random one (probability ``exploration_rate``).

        :param n: number of actions
        :return: boolean array of shape ``(n,)``
        """
        return self._exploration_rng.random(n) < self.exploration_rate

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Greedy action ``B(s)`` in env units, or epsilon-greedy when not deterministic.

        Use ``deterministic=True`` to evaluate (``evaluate_policy`` does). Action noise is not applied here,
        only during data collection.

        :param observation: one observation or a batch (as from a VecEnv)
        :param state: unused (no recurrent state), returned unchanged
        :param episode_start: unused
        :param deterministic: if False, each action is replaced by a uniformly random one with probability
            ``exploration_rate``
        :return: the action(s) in [low, high] and ``state``
        :raises ValueError: for a NaN or infinite observation
        """
        if not is_finite(observation):
            raise ValueError(f"QuadraticQ.predict needs a finite observation, got {observation!r}")
        actions, state = self.policy.predict(observation, state, episode_start, deterministic=True)
        if not deterministic:
            batch = actions if self.policy.is_vectorized_observation(observation) else actions[np.newaxis]
            replace = self._epsilon_mask(batch.shape[0])
            if replace.any():
                random_actions = self.policy.unscale_action(self._random_scaled_actions(batch.shape[0]))
                batch[replace] = random_actions[replace]
        return actions, state

    def _sample_action(
        self,
        learning_starts: int,
        action_noise: ActionNoise | None = None,
        n_envs: int = 1,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Exploration action for data collection, and its rescaled version for the replay buffer.

        Warm-up (before ``learning_starts``): uniform in the box. Then: greedy ``B(s)`` plus optional
        ``action_noise`` clipped to [-1, 1] (rescaled units), each env's action replaced by a uniform one
        with probability epsilon.

        :param learning_starts: env steps of pure random actions [steps]
        :param action_noise: optional noise on the greedy action (rescaled units)
        :param n_envs: number of envs
        :return: ``(action in env units, action rescaled to [-1, 1])``
        """
        if self.num_timesteps < learning_starts:
            scaled = self._random_scaled_actions(n_envs)
        else:
            assert self._last_obs is not None, "self._last_obs was not set"
            # predict()'s numbers for the VecEnv's batch, without its per-step set-up
            greedy = self.policy.greedy_action(self._last_obs)
            scaled = self.policy.scale_action(greedy)
            if action_noise is not None:
                scaled = np.clip(scaled + action_noise(), -1.0, 1.0)
            replace = self._epsilon_mask(n_envs)
            if replace.any():
                scaled[replace] = self._random_scaled_actions(n_envs)[replace]
        return self.policy.unscale_action(scaled), scaled

    def learn(
        self: SelfQuadraticQ,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "QuadraticQ",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfQuadraticQ:
        """Train for ``total_timesteps`` env steps (see ``OffPolicyAlgorithm.learn``).

        :param total_timesteps: env steps to collect (summed over envs) [steps]
        :param callback: SB3 callback(s) called at every step
        :param log_interval: log every ``log_interval`` episodes
        :param tb_log_name: name of the tensorboard run
        :param reset_num_timesteps: whether to reset ``num_timesteps`` (and so epsilon and the warm-up)
        :param progress_bar: display a progress bar (tqdm and rich)
        :return: the trained model
        """
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        # The networks are saved with the policy; the parameter lists are views of them, rebuilt by
        # ``_setup_model`` on load (pickled, they doubled a saved model's size).
        return [
            *super()._excluded_save_params(),
            "q_net",
            "q_net_target",
            "_q_parameters",
            "_q_target_parameters",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []
