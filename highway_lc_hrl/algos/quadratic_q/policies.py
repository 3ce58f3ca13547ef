"""Policies for :class:`~highway_lc_hrl.algos.quadratic_q.QuadraticQ`: the quadratic Q-function of eq. (7).

The action-value is ``Q(s, a) = sum_i A_i(s) (B_i(s) - a_i)^2 + C(s)`` (Shi et al. 2019, eq. 7; Fig. 3),
where each coefficient is its own network on top of a (parameter-free, by default) features extractor:

* ``A(s) = -softplus(z_A(s))`` is negative, so ``Q`` is concave in ``a``;
* ``B(s) = tanh(z_B(s))`` lies in ``[-1, 1]``, the action box in SB3's rescaled units, so the maximiser
  over the box is exactly ``B(s)`` and the maximum is exactly ``C(s)``;
* ``C(s)`` is an unconstrained scalar, the state value ``V(s) = max_a Q(s, a)``.

All actions seen by these networks are in SB3's rescaled space ``[-1, 1]`` (``scale_action``); the policy
is built with ``squash_output=True`` so that :meth:`~stable_baselines3.common.policies.BasePolicy.predict`
maps ``B(s)`` back to ``[low, high]``. For an ``n``-dimensional action the curvature is diagonal: one
``A_i`` and one ``B_i`` per action component, ``C`` shared (the paper's case is ``n = 1``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor, create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn
from torch.nn import functional as F

__all__ = [
    "DEFAULT_ACTIVATION_FN",
    "DEFAULT_NET_ARCH",
    "FOREACH_OPTIMIZERS",
    "MlpPolicy",
    "QuadraticQNetwork",
    "QuadraticQPolicy",
]

#: Hidden layer sizes of the three coefficient networks, as in Fig. 3 of the paper.
DEFAULT_NET_ARCH: dict[str, list[int]] = {"a": [150], "b": [200, 200], "c": [150]}
#: Hidden activations. The paper names ReLU for B only; ReLU is also used for A and C (an assumption).
DEFAULT_ACTIVATION_FN: dict[str, type[nn.Module]] = {"a": nn.ReLU, "b": nn.ReLU, "c": nn.ReLU}
_HEADS = ("a", "b", "c")

ObsLike = PyTorchObs | np.ndarray | dict[str, np.ndarray]


def _inverse_softplus(y: float) -> float:
    """Return ``z`` with ``softplus(z) = y``.

    :param y: a strictly positive value
    :return: ``log(exp(y) - 1)``, computed stably
    """
    if y > 20.0:  # softplus is the identity to float precision there
        return y
    return math.log(math.expm1(y))


def _resolve_net_arch(net_arch: dict[str, list[int]] | None) -> dict[str, list[int]]:
    """Fill in the paper's defaults for the heads not given and validate the rest.

    :param net_arch: hidden layer sizes per head, keys among ``"a"``, ``"b"``, ``"c"``
    :return: a complete mapping ``{"a": [...], "b": [...], "c": [...]}``
    """
    if net_arch is None:
        net_arch = {}
    if not isinstance(net_arch, dict):
        raise TypeError(
            "net_arch must be a dict with keys among 'a', 'b', 'c' mapping to lists of hidden layer sizes, "
            f"e.g. {DEFAULT_NET_ARCH}; got {net_arch!r}"
        )
    unknown = set(net_arch) - set(_HEADS)
    if unknown:
        raise ValueError(f"net_arch has unknown keys {sorted(unknown)}; allowed keys are 'a', 'b', 'c'")
    resolved: dict[str, list[int]] = {}
    for head in _HEADS:
        sizes = list(net_arch.get(head, DEFAULT_NET_ARCH[head]))
        if any((not isinstance(n, int)) or n <= 0 for n in sizes):
            raise ValueError(f"net_arch[{head!r}] must be a list of positive ints, got {sizes!r}")
        resolved[head] = sizes
    return resolved


def _resolve_activation_fn(
    activation_fn: type[nn.Module] | dict[str, type[nn.Module]] | None,
) -> dict[str, type[nn.Module]]:
    """Turn one activation class, or a partial mapping per head, into a complete mapping.

    :param activation_fn: an ``nn.Module`` class for every head, or a dict keyed by ``"a"``/``"b"``/``"c"``
    :return: a complete mapping of head name to activation class
    """
    if activation_fn is None:
        return dict(DEFAULT_ACTIVATION_FN)
    if isinstance(activation_fn, dict):
        unknown = set(activation_fn) - set(_HEADS)
        if unknown:
            raise ValueError(
                f"activation_fn has unknown keys {sorted(unknown)}; allowed keys are 'a', 'b', 'c'"
            )
        return {head: activation_fn.get(head, DEFAULT_ACTIVATION_FN[head]) for head in _HEADS}
    return dict.fromkeys(_HEADS, activation_fn)


def _last_linear(module: nn.Sequential) -> nn.Linear:
    """Return the output layer of an MLP built by ``create_mlp``.

    :param module: the MLP
    :return: its last ``nn.Linear``
    """
    linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
    return linears[-1]


class QuadraticQNetwork(BasePolicy):
    """The three coefficient networks of eq. (7) and Fig. 3: ``Q(s, a) = sum_i A_i (B_i - a_i)^2 + C``.

    Initial outputs (section IV.B): the output layers of all three heads start with zero weights, so the
    initial coefficients do not depend on the state: ``B = tanh(0) = 0`` exactly (the middle of the action
    box), ``C = initial_c`` exactly (-60 in the paper) and ``A = initial_a`` (see below).

    **"A = 0" and the softplus.** ``A = -softplus(z)`` is strictly negative and can only approach 0. The
    gradient of ``Q`` with respect to B's parameters is ``-2 A (B - a) dB/dtheta``, so an exactly zero ``A``
    would also stop B from learning. The paper's ``A = 0`` is read as "as close to 0 as is useful": the bias
    of A's output layer is set so that ``A`` starts at ``initial_a`` (default ``-1e-3``), i.e. a nearly
    flat Q in the action. Adam normalises gradient magnitudes per parameter, so the small scale of the
    gradients (of B's, proportional to ``A``; of A's, through the softplus slope ``~|A|``) slows neither head
    much. ``initial_a=-log(2)`` (a zero pre-activation) is the other reading of "A = 0".

    :param observation_space: observation space
    :param action_space: a bounded ``Box`` action space (any shape; flattened for the heads)
    :param features_extractor: network shared by the three heads (``FlattenExtractor`` by default)
    :param features_dim: number of features output by ``features_extractor``
    :param net_arch: hidden layer sizes per head, ``{"a": [150], "b": [200, 200], "c": [150]}``
    :param activation_fn: hidden activation class per head
    :param initial_a: initial value of every ``A_i(s)``, strictly negative [Q units per (rescaled action)^2]
    :param initial_c: initial value of ``C(s)`` [Q units, i.e. reward units]
    :param normalize_images: whether to divide image observations by 255
    """

    action_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        net_arch: dict[str, list[int]],
        activation_fn: dict[str, type[nn.Module]],
        initial_a: float = -1e-3,
        initial_c: float = -60.0,
        normalize_images: bool = True,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=True,
        )
        if not initial_a < 0.0:
            raise ValueError(f"initial_a must be < 0 (A = -softplus(.) is negative), got {initial_a}")
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.features_dim = features_dim
        self.initial_a = float(initial_a)
        self.initial_c = float(initial_c)
        action_dim = get_action_dim(self.action_space)
        self.action_dim = action_dim
        self.a_net = nn.Sequential(*create_mlp(features_dim, action_dim, net_arch["a"], activation_fn["a"]))
        self.b_net = nn.Sequential(*create_mlp(features_dim, action_dim, net_arch["b"], activation_fn["b"]))
        self.c_net = nn.Sequential(*create_mlp(features_dim, 1, net_arch["c"], activation_fn["c"]))
        self._init_output_layers()

    def _init_output_layers(self) -> None:
        """Set the output layers so that ``A = initial_a``, ``B = 0`` and ``C = initial_c`` in every state."""
        with th.no_grad():
            for net, bias in (
                (self.a_net, _inverse_softplus(-self.initial_a)),
                (self.b_net, 0.0),
                (self.c_net, self.initial_c),
            ):
                layer = _last_linear(net)
                layer.weight.zero_()
                layer.bias.fill_(bias)

    def coefficients_from_features(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Coefficients of eq. (7) from already extracted features.

        :param features: tensor of shape ``(batch, features_dim)``
        :return: ``A`` (batch, action_dim) <= 0, ``B`` (batch, action_dim) in [-1, 1], ``C`` (batch, 1)
        """
        a = -F.softplus(self.a_net(features))
        b = th.tanh(self.b_net(features))
        c = self.c_net(features)
        return a, b, c

    def coefficients(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Coefficients of eq. (7), in rescaled action units.

        :param obs: a batch of observations (tensor)
        :return: ``A`` (batch, action_dim), ``B`` (batch, action_dim), ``C`` (batch, 1)
        """
        return self.coefficients_from_features(self.extract_features(obs, self.features_extractor))

    def value(self, obs: PyTorchObs) -> th.Tensor:
        """``max_a Q(s, a) = C(s)``, computed with the C network only.

        :param obs: a batch of observations (tensor)
        :return: shape ``(batch, 1)``
        """
        return self.c_net(self.extract_features(obs, self.features_extractor))

    def q_value(self, obs: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """``Q(s, a)`` of eq. (7) for rescaled actions.

        :param obs: a batch of observations (tensor)
        :param actions: rescaled actions in [-1, 1], shape ``(batch, action_dim)`` or ``(batch, *shape)``
        :return: Q-values, shape ``(batch, 1)``
        """
        a, b, c = self.coefficients(obs)
        actions = actions.reshape(a.shape)
        return (a * (b - actions) ** 2).sum(dim=1, keepdim=True) + c

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """Greedy action ``B(s)`` (closed-form argmax of eq. 7), rescaled to [-1, 1].

        Only the B head runs: the argmax needs neither ``A`` nor ``C`` (the same numbers as
        ``coefficients(obs)[1]``, a third of the work).

        :param obs: a batch of observations (tensor)
        :return: shape ``(batch, action_dim)``
        """
        return th.tanh(self.b_net(self.extract_features(obs, self.features_extractor)))

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self(observation)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                features_extractor=self.features_extractor,
                initial_a=self.initial_a,
                initial_c=self.initial_c,
            )
        )
        return data


#: Element-wise activations the greedy fast path calls directly (:meth:`QuadraticQPolicy.greedy_action`).
_ACTIVATIONS: dict[type[nn.Module], Any] = {nn.ReLU: F.relu, nn.Tanh: th.tanh}

#: One step of the B head called directly: a Linear layer's (weight, bias), or an activation.
PlanStep = tuple[th.Tensor, th.Tensor] | Any


def b_head_plan(net: QuadraticQNetwork, observation_space: spaces.Space) -> list[PlanStep] | None:
    """The greedy B head of ``net`` as a list of (weight, bias) pairs and activation functions.

    ``None`` (the caller keeps ``net(obs)``) unless the features extractor is SB3's
    ``FlattenExtractor`` on a 1-D ``Box``, the network is on the CPU and the B net is ``nn.Linear``
    layers with biases and the activations of :data:`_ACTIVATIONS`: the layouts whose direct calls
    are the very kernels the modules' own ``forward`` runs, with no state that the training mode
    changes. The weights are ``detach()``-ed views: training further (in place, as SB3's optimisers
    do) and ``load_state_dict`` are seen.

    :param net: the network (online or target).
    :param observation_space: its observation space.
    """
    if next(net.parameters()).device.type != "cpu":
        return None
    if type(net.features_extractor) is not FlattenExtractor or not isinstance(observation_space, spaces.Box):
        return None
    if len(observation_space.shape) != 1:
        return None
    plan: list[PlanStep] = []
    for layer in net.b_net:
        if type(layer) is nn.Linear and layer.bias is not None:
            plan.append((layer.weight.detach(), layer.bias.detach()))
        elif type(layer) in _ACTIVATIONS:
            plan.append(_ACTIVATIONS[type(layer)])
        else:
            return None
    return plan


#: Optimizers whose ``foreach`` (multi-tensor) update :class:`QuadraticQPolicy` turns on by default.
FOREACH_OPTIMIZERS: tuple[type[th.optim.Optimizer], ...] = (th.optim.Adam, th.optim.AdamW)


class QuadraticQPolicy(BasePolicy):
    """Policy of :class:`~highway_lc_hrl.algos.quadratic_q.QuadraticQ`: online and target quadratic Q-nets.

    The greedy action is ``B(s)``; exploration (epsilon-greedy, action noise) is done by the algorithm,
    so ``predict`` on the policy is always greedy.

    :param observation_space: observation space
    :param action_space: a bounded ``Box`` action space
    :param lr_schedule: learning-rate schedule (``lr_schedule(1)`` is the initial rate)
    :param net_arch: hidden layer sizes per coefficient network, a dict with keys among ``"a"``, ``"b"``,
        ``"c"``; missing keys take the paper's values ``{"a": [150], "b": [200, 200], "c": [150]}``
    :param activation_fn: hidden activation, one ``nn.Module`` class for all heads or a dict per head
        (default ReLU everywhere)
    :param initial_a: initial value of ``A(s)``, strictly negative (default ``-1e-3``; the paper's "0",
        see :class:`QuadraticQNetwork`) [Q units per (rescaled action)^2]
    :param initial_c: initial value of ``C(s)`` (default ``-60``, section IV.B) [Q units]
    :param features_extractor_class: features extractor class (``FlattenExtractor`` by default)
    :param features_extractor_kwargs: keyword arguments for the features extractor
    :param normalize_images: whether to divide image observations by 255
    :param optimizer_class: optimizer class (Adam by default)
    :param optimizer_kwargs: extra keyword arguments for the optimizer, besides the learning rate;
        for the optimizers of :data:`FOREACH_OPTIMIZERS` ``foreach`` defaults to ``True`` unless
        ``fused`` is asked for (torch's multi-tensor update: the same arithmetic as its per-tensor
        loop, bit for bit, with fewer kernel calls; torch picks it by default on GPUs only)
    """

    q_net: QuadraticQNetwork
    q_net_target: QuadraticQNetwork
    action_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] | dict[str, type[nn.Module]] | None = None,
        initial_a: float = -1e-3,
        initial_c: float = -60.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        if not isinstance(action_space, spaces.Box):
            raise TypeError(f"QuadraticQPolicy needs a gymnasium.spaces.Box action space, got {action_space}")
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            normalize_images=normalize_images,
            squash_output=True,
        )
        if not initial_a < 0.0:
            raise ValueError(f"initial_a must be < 0 (A = -softplus(.) is negative), got {initial_a}")
        self.net_arch = _resolve_net_arch(net_arch)
        self.activation_fn = _resolve_activation_fn(activation_fn)
        self.initial_a = float(initial_a)
        self.initial_c = float(initial_c)
        self.net_args: dict[str, Any] = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "net_arch": self.net_arch,
            "activation_fn": self.activation_fn,
            "initial_a": self.initial_a,
            "initial_c": self.initial_c,
            "normalize_images": normalize_images,
        }
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        """Create the online and target networks and the optimizer (over the online network only).

        :param lr_schedule: learning-rate schedule, ``lr_schedule(1)`` is the initial rate
        """
        self.q_net = self.make_q_net()
        self.q_net_target = self.make_q_net()
        self.q_net_target.load_state_dict(self.q_net.state_dict())
        self.q_net_target.set_training_mode(False)
        kwargs = dict(self.optimizer_kwargs)
        if self.optimizer_class in FOREACH_OPTIMIZERS and not kwargs.get("fused"):
            kwargs.setdefault("foreach", True)  # torch refuses foreach with fused
        self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            self.q_net.parameters(),
            lr=lr_schedule(1),
            **kwargs,
        )

    def make_q_net(self) -> QuadraticQNetwork:
        """Build one quadratic Q-network with its own features extractor.

        :return: a fresh network with the initial outputs of section IV.B
        """
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return QuadraticQNetwork(**net_args).to(self.device)

    def _as_tensor(self, obs: ObsLike) -> PyTorchObs:
        """Accept numpy observations (single or batched) as well as tensors.

        :param obs: observation(s)
        :return: a batched tensor observation on the policy's device
        """
        if isinstance(obs, th.Tensor):
            return obs.to(self.device)
        if isinstance(obs, dict) and all(isinstance(v, th.Tensor) for v in obs.values()):
            return {k: v.to(self.device) for k, v in obs.items()}  # type: ignore[union-attr]
        tensor, _ = self.obs_to_tensor(obs)  # type: ignore[arg-type]
        return tensor

    def coefficients(
        self, obs: ObsLike, target: bool = False, action_units: bool = False
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Coefficients ``(A, B, C)`` of eq. (7) for a batch of observations.

        Gradients flow when called outside ``torch.no_grad()``.

        :param obs: observation(s): a tensor batch, or numpy as given to ``predict`` (single or batched)
        :param target: use the target network instead of the online one
        :param action_units: if False (default) ``A`` and ``B`` refer to the rescaled action in [-1, 1]; if
            True, ``B`` is in the env's action units ([low, high]) and ``A`` is per (action unit)^2, so that
            ``Q = sum A (B - a)^2 + C`` holds for env actions ``a``
        :return: ``A`` (batch, action_dim) <= 0, ``B`` (batch, action_dim), ``C`` (batch, 1)
        """
        net = self.q_net_target if target else self.q_net
        a, b, c = net.coefficients(self._as_tensor(obs))
        if action_units:
            low, high = self._bounds(a)
            half_range = (high - low) / 2.0
            b = low + (b + 1.0) * half_range
            a = a / half_range**2
        return a, b, c

    def q_value(
        self, obs: ObsLike, actions: th.Tensor | np.ndarray, target: bool = False, action_units: bool = False
    ) -> th.Tensor:
        """``Q(s, a)`` of eq. (7).

        :param obs: observation(s), as for :meth:`coefficients`
        :param actions: one action per observation; rescaled to [-1, 1] unless ``action_units``
        :param target: use the target network instead of the online one
        :param action_units: whether ``actions`` are in the env's units ([low, high])
        :return: Q-values, shape ``(batch, 1)``
        """
        a, b, c = self.coefficients(obs, target=target, action_units=False)
        act = th.as_tensor(actions, dtype=a.dtype, device=a.device).reshape(a.shape)
        if action_units:
            low, high = self._bounds(a)
            act = 2.0 * (act - low) / (high - low) - 1.0
        return (a * (b - act) ** 2).sum(dim=1, keepdim=True) + c

    def _bounds(self, like: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Flattened action-space bounds as tensors.

        :param like: tensor whose dtype and device to use
        :return: ``(low, high)``, each of shape ``(action_dim,)``
        """
        low = th.as_tensor(self.action_space.low.reshape(-1), dtype=like.dtype, device=like.device)
        high = th.as_tensor(self.action_space.high.reshape(-1), dtype=like.dtype, device=like.device)
        return low, high

    def forward(self, obs: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self._predict(obs, deterministic=deterministic)

    def _predict(self, obs: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self.q_net._predict(obs, deterministic=deterministic)

    def greedy_action(self, observation: np.ndarray | dict[str, np.ndarray]) -> np.ndarray:
        """``B(s)`` in the env's action units for a batch of observations: the numbers of
        ``predict(observation, deterministic=True)`` for a batch, bit for bit, without its per-call
        set-up (training-mode switch, observation checks, module calls).

        Where the layout allows (:func:`b_head_plan`) the B head's layers are called directly, then
        SB3's ``unscale_action`` in float32; elsewhere (another layout, a dict observation, an
        array that is not a batch of 1-D observations) ``predict`` runs. SB3 calls ``predict`` at
        every env step of the training loop and the decision env calls its frozen modules at every
        control step, so this is the path both take.

        :param observation: a batch, shape ``(n, *observation_shape)`` [the env's observation
            units], or a dict of such batches.
        :return: shape ``(n, *action_shape)``, float32, in ``[low, high]``.
        """
        plan = self._greedy_plan()
        if plan is None or not isinstance(observation, np.ndarray) or observation.ndim != 2:
            actions, _ = self.predict(observation, deterministic=True)
            return np.asarray(actions).reshape((-1, *self.action_space.shape))
        x = th.from_numpy(np.ascontiguousarray(observation, dtype=np.float32))
        with th.no_grad():
            for step in plan:
                x = F.linear(x, step[0], step[1]) if isinstance(step, tuple) else step(x)
            scaled = th.tanh(x).numpy().reshape((-1, *self.action_space.shape))
        return self.unscale_action(scaled)

    def _greedy_plan(self) -> list[PlanStep] | None:
        """:func:`b_head_plan` of the online network, built once per network object."""
        cached = self.__dict__.get("_plan_cache")
        if cached is None or cached[0] is not self.q_net:
            cached = (self.q_net, b_head_plan(self.q_net, self.observation_space))
            self.__dict__["_plan_cache"] = cached
        return cached[1]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                activation_fn=self.activation_fn,
                initial_a=self.initial_a,
                initial_c=self.initial_c,
                lr_schedule=self._dummy_schedule,
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
            )
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        """Put the online network in training or evaluation mode (affects batch norm / dropout only).

        :param mode: True for training mode
        """
        # SB3 calls this at every env step and at every update, so the mode flips twice per learner
        # step; ``nn.Module.train`` walks every submodule through ``Module.__setattr__``. Where every
        # submodule keeps ``nn.Module.train`` (which only sets ``training`` on each), the flags are
        # set directly: the same state, about a quarter of the cost.
        if self.training != mode or self.q_net.training != mode:
            modules = list(self.q_net.modules())
            if type(self.q_net).set_training_mode is BasePolicy.set_training_mode and all(
                type(m).train is nn.Module.train for m in modules
            ):
                for module in modules:
                    module.__dict__["training"] = mode
            else:
                self.q_net.set_training_mode(mode)
            self.training = mode


MlpPolicy = QuadraticQPolicy
