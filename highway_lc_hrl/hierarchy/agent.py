"""The composed agent of Fig. 2: the DQN decision layer over two frozen longitudinal modules.

``HierarchicalAgent.predict(obs)`` returns a ``lane-change-v0`` action: the decision a_I, asked of
the DQN every ``decision_period`` control steps and held in between, and the acceleration a_E of
the module the decision selects (0: car following, any other: gap adjustment). In the ``gaps``
decision space the DQN observes the candidate gaps too (``lane-change-v0``'s observation), the
modules only eq. (1): the leading features of the same observation. The lane change itself is
executed by the env's ego (quintic reference + Pure Pursuit). This is the same closed loop the
decision layer was trained in (:class:`~highway_lc_hrl.hierarchy.MacroStepWrapper`). An optional
``keep_budget`` [s] (beyond the paper) bounds how long per episode the agent may keep its lane
before it must choose a gap (:class:`HierarchicalAgent`).

Bundles: :meth:`HierarchicalAgent.save` writes a directory with the three SB3 model zips and a
``manifest.json`` (format version, package versions, env config, seeds, training steps, SHA-256 of
each part); :meth:`HierarchicalAgent.load` checks all of it and names the part that is missing or
corrupt. :meth:`HierarchicalAgent.pretrained` loads the bundle shipped in the package.

What :meth:`HierarchicalAgent.load` checks, each failure a :class:`BundleError` naming the part or
manifest entry: the manifest and the parts (:mod:`highway_lc_hrl.hierarchy.bundle`); the
models' spaces against the env the ``env_config`` builds (observation space, the ``Box``
acceleration range, ``Discrete(n)`` decisions of the config's ``decision_space``). A bundle
written before a config key existed gets the behaviour of that time (:data:`LEGACY_DEFAULTS`).
``decision_period`` is not recorded by the models
and so cannot be checked against them. The manifest's ``packages`` are compared with the installed
versions: a difference gives a :class:`BundleVersionWarning` (a manifest without ``packages`` loads
without one).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.dqn.policies import DQNPolicy

from highway_lc_hrl.algos.quadratic_q import QuadraticQ
from highway_lc_hrl.algos.quadratic_q.policies import QuadraticQPolicy
from highway_lc_hrl.files import pretrained_path
from highway_lc_hrl.hierarchy.bundle import (
    AGENT_ENV_IDS,
    ALGORITHMS,
    DEFAULT_ENV_ID,
    LEGACY_DEFAULTS,
    PARTS,
    PRETRAINED_NAME,
    BundleError,
    BundleVersionWarning,
    check_keep_budget,
    load_parts,
    package_versions,
    read_manifest,
    warn_on_version_mismatch,
    write_bundle,
)

#: Re-exported: the bundle format's names, where they were before :mod:`highway_lc_hrl.hierarchy.bundle`.
__all__ = [
    "ALGORITHMS",
    "LEGACY_DEFAULTS",
    "PARTS",
    "PRETRAINED_NAME",
    "AgentState",
    "BundleError",
    "BundleVersionWarning",
    "HierarchicalAgent",
    "LongitudinalModule",
    "package_versions",
]


@dataclass
class AgentState:
    """What the agent remembers between control steps of one episode.

    :param decision: the held decision a_I.
    :param steps_since_decision: control steps since the DQN was last asked.
    :param keep_steps: control steps of the episode so far whose held decision was 0 (keep the lane).
    """

    decision: int = 0
    steps_since_decision: int = 0
    keep_steps: int = 0


class LongitudinalModule:
    """A frozen longitudinal module: ``observation -> acceleration`` [m/s^2] from an SB3 model.

    Deterministic prediction (no exploration, no gradients, eval mode), as the decision layer's
    training requires.

    :param model: a trained SB3 model with a ``Box(1)`` action space (QuadraticQ, TD3, ...).
    """

    def __init__(self, model: BaseAlgorithm) -> None:
        self.model = model
        shape = model.observation_space.shape
        #: How many leading features of an observation the model reads (eq. (1)'s).
        self.features = int(shape[0]) if shape else 0
        self._greedy: QuadraticQPolicy | None = None
        if isinstance(model, QuadraticQ) and isinstance(model.policy, QuadraticQPolicy):
            # The frozen module is asked once per control step: the policy's greedy path skips
            # SB3's per-call set-up (training-mode switch, observation checks and reshapes).
            model.policy.set_training_mode(False)
            self._greedy = model.policy

    def __call__(self, observation: np.ndarray) -> float:
        """The module's deterministic acceleration [m/s^2] for one observation.

        For a QuadraticQ module the same numbers as ``model.predict(obs, deterministic=True)``
        (:meth:`~highway_lc_hrl.algos.quadratic_q.policies.QuadraticQPolicy.greedy_action`),
        computed without SB3's per-call overhead.

        :raises ValueError: for a NaN or infinite observation (as ``QuadraticQ.predict``).
        """
        obs = np.asarray(observation, dtype=np.float32)[..., : self.features]
        if self._greedy is None or obs.ndim != 1:
            action, _ = self.model.predict(obs, deterministic=True)
            return float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        if not np.isfinite(obs).all():
            raise ValueError(f"QuadraticQ.predict needs a finite observation, got {observation!r}")
        if self._greedy.training:
            self._greedy.set_training_mode(False)
        return float(self._greedy.greedy_action(obs.reshape(1, -1))[0, 0])


def _box_text(space: Any, features: int | None = None) -> str:
    """A one-line description of a space (of a ``Box``'s first ``features`` dimensions)."""
    from gymnasium import spaces

    if not isinstance(space, spaces.Box):
        return str(space)
    k = space.shape[0] if features is None else features
    low = np.array2string(space.low[:k], precision=3, max_line_width=1_000_000)
    high = np.array2string(space.high[:k], precision=3, max_line_width=1_000_000)
    return f"Box(shape ({k},), low {low}, high {high})"


def _env_class(env_id: str) -> Any:
    """The env class registered as ``env_id``."""
    import gymnasium as gym
    from highway_env import utils

    import highway_lc_hrl  # noqa: F401  (registers the ids)

    entry_point = gym.spec(env_id.split(":", 1)[-1]).entry_point  # gym.spec takes no "module:" prefix
    return (
        utils.class_from_path(entry_point.replace(":", ".")) if isinstance(entry_point, str) else entry_point
    )


class HierarchicalAgent:
    """The decision DQN plus the car-following and gap-adjustment modules (see the module docstring).

    :param decision: the decision layer, an SB3 model acting in ``Discrete(n)``, ``n`` the number of
        decisions of ``env_config["decision_space"]`` (4 for ``gaps``, 2 for ``paper``).
    :param car_following: the car-following module (``Box(1)`` acceleration).
    :param gap_adjustment: the gap-adjustment module (``Box(1)`` acceleration).
    :param env_config: the env config the agent was trained with; ``decision_period`` is read from
        it and :meth:`make_env` rebuilds the env from it.
    :param metadata: free-form training record (seeds, training steps, command, durations) kept in
        the manifest.
    :param env_id: the env it acts in: ``lane-change-v0`` (the paper's task, the default) or
        ``highway-lane-change-v0`` (:data:`~highway_lc_hrl.hierarchy.bundle.AGENT_ENV_IDS`).
    :param keep_budget: how long [s] per episode the agent may hold decision 0 ("keep the lane":
        in ``gaps`` and in ``paper``, the car-following module drives). The DQN is asked as usual
        while the time kept so far is below the budget (so the last keep may overrun it by up to
        one decision period); once it is spent, the decision is the DQN's best Q-value among the
        other decisions (an exploring one a uniform draw among them): the lane change becomes
        mandatory and the gap-adjustment module drives to the gap chosen. ``0``: never keep;
        ``None`` (the paper): no budget. An inference setting, kept in the bundle's manifest; the
        DQN's training is unchanged (``docs/paper-mapping.md``, "A budget for waiting"). Meant for
        ``lane-change-v0``, whose episode ends with the lane change; on ``highway-lane-change-v0``,
        whose episode goes on, a spent budget means a lane change at every chance.
    """

    def __init__(
        self,
        decision: BaseAlgorithm,
        car_following: BaseAlgorithm,
        gap_adjustment: BaseAlgorithm,
        env_config: Mapping[str, Any] | None = None,
        metadata: Mapping[str, Any] | None = None,
        env_id: str = DEFAULT_ENV_ID,
        keep_budget: float | None = None,
    ) -> None:
        from highway_lc_hrl.envs.config import merge_config
        from highway_lc_hrl.envs.validation import validate_config

        if env_id not in AGENT_ENV_IDS:
            raise ValueError(f"env_id must be one of {list(AGENT_ENV_IDS)}, got {env_id!r}")
        self.env_id = env_id
        config = _env_class(env_id).default_config()
        merge_config(config, env_config)
        validate_config(config)
        self.env_config: dict[str, Any] = config
        self.decision_model = decision
        self.car_following_model = car_following
        self.gap_adjustment_model = gap_adjustment
        self.car_following = LongitudinalModule(car_following)
        self.gap_adjustment = LongitudinalModule(gap_adjustment)
        self.decision_period = int(config["decision_period"])
        self.metadata: dict[str, Any] = copy.deepcopy(dict(metadata or {}))
        self.state = AgentState()
        self._check_spaces()
        self._keep_budget: float | None = None
        self.keep_budget = keep_budget  # checked by the setter
        #: The decisions other than 0 (keep), among which a spent budget chooses.
        self._others = np.arange(1, int(getattr(decision.action_space, "n", 0)), dtype=np.int64)
        self._policy_frequency = float(config["policy_frequency"])

    def _check_spaces(self) -> None:
        from gymnasium import spaces

        space = str(self.env_config["decision_space"])
        n = self._env_facts(0.0)[2]
        if (
            not isinstance(self.decision_model.action_space, spaces.Discrete)
            or self.decision_model.action_space.n != n
        ):
            raise ValueError(
                f"the decision model must act in Discrete({n}) (env_config 'decision_space' {space!r} "
                f"of {self.env_id}), got {self.decision_model.action_space}"
            )
        module_shapes = set()
        for name, model in (
            ("car_following", self.car_following_model),
            ("gap_adjustment", self.gap_adjustment_model),
        ):
            if not isinstance(model.action_space, spaces.Box) or model.action_space.shape != (1,):
                raise ValueError(
                    f"the {name} model must act in a Box of shape (1,), got {model.action_space}"
                )
            module_shapes.add(model.observation_space.shape)
        if len(module_shapes) != 1:
            raise ValueError(
                f"the two modules must share one observation shape, got {sorted(map(str, module_shapes))}"
            )
        self._check_against_env_config()

    def _check_against_env_config(self) -> None:
        """The models' spaces against those of the ``lane-change-v0`` env that ``env_config`` builds.

        Sensor noise widens the observation box (by ``6 noise_std`` feature scales), and a model may be
        evaluated at another noise level than it was trained at: a model's observation box is
        consistent when it is the env's box for *some* ``noise_std >= 0`` (same shape and
        normalisation).

        :raises ValueError: naming the model, the env config key and both spaces.
        """
        from gymnasium import spaces

        probe_noise = 0.1
        core, acceleration_space, _, candidates = self._env_facts(0.0)
        probe = self._env_facts(probe_noise)[0]
        widening = (probe.high - core.high) / probe_noise  # per unit of noise_std, >= 0
        observation = self.env_config.get("observation", {})
        # the decision model observes the whole observation, the modules eq. (1)'s leading features
        eq1 = core.shape[0] - candidates
        for name, model in zip(PARTS, self._models(), strict=True):
            space = model.observation_space
            k = core.shape[0] if name == "decision" else eq1
            consistent = isinstance(space, spaces.Box) and space.shape == (k,)
            if consistent:
                assert isinstance(space, spaces.Box)
                low, high = space.low.astype(np.float64), space.high.astype(np.float64)
                core_low, core_high, wide = core.low[:k], core.high[:k], widening[:k]
                noise = float(np.mean((high - core_high) / wide))
                consistent = (
                    noise >= -1e-6
                    and np.allclose(high, core_high + noise * wide, rtol=1e-4, atol=1e-4)
                    and np.allclose(low, core_low - noise * wide, rtol=1e-4, atol=1e-4)
                )
            if not consistent:
                raise ValueError(
                    f"the {name} model observes {_box_text(space)}, but env_config builds observations "
                    f"whose first {k} features lie in {_box_text(core, k)} (at noise_std 0; env_config "
                    f"'observation': {observation!r}, "
                    f"'decision_space': {self.env_config['decision_space']!r})"
                )
        for name, model in (
            ("car_following", self.car_following_model),
            ("gap_adjustment", self.gap_adjustment_model),
        ):
            space = model.action_space
            assert isinstance(space, spaces.Box)
            if not (
                np.allclose(space.low, acceleration_space.low)
                and np.allclose(space.high, acceleration_space.high)
            ):
                raise ValueError(
                    f"the {name} model acts in [{float(space.low[0])}, {float(space.high[0])}] m/s^2, but "
                    f"env_config 'acceleration_range' is {self.env_config.get('acceleration_range')!r}"
                )

    def _env_facts(self, noise_std: float) -> tuple[Any, Any, int, int]:
        """What the agent's env under ``env_config`` offers: (observation space, acceleration space,
        number of decisions, number of candidate-gap features at the end of the observation).

        :param noise_std: the observation's ``noise_std`` to build it with.
        """
        env = self.make_env({"observation": {"noise_std": noise_std}})
        try:
            decisions = int(env.action_space["decision"].n)
            candidates = len(env.unwrapped.observation_type.candidate_features)
            return env.observation_space, env.action_space["acceleration"], decisions, candidates
        finally:
            env.close()

    @property
    def keep_budget(self) -> float | None:
        """Seconds per episode the agent may hold decision 0 (see the class docstring); settable,
        checked (:func:`~highway_lc_hrl.hierarchy.bundle.check_keep_budget`): a bad value raises and
        leaves the agent unchanged."""
        return self._keep_budget

    @keep_budget.setter
    def keep_budget(self, budget: float | None) -> None:
        value = check_keep_budget(budget)
        if value is not None and not isinstance(self.decision_model.policy, DQNPolicy):
            raise ValueError(
                f"keep_budget needs a decision model with a DQN policy (its Q-values), got "
                f"{type(self.decision_model.policy).__name__}"
            )
        self._keep_budget = value

    @property
    def observes_candidate_gaps(self) -> bool:
        """Whether the decision layer observes the candidate gaps (``decision_space`` ``gaps``)."""
        return self.env_config["decision_space"] == "gaps"

    @property
    def observation_shape(self) -> tuple[int, ...]:
        """Shape of the observations the agent reads (``lane-change-v0``'s)."""
        shape = self.decision_model.observation_space.shape
        assert shape is not None
        return tuple(shape)

    # ------------------------------------------------------------------ acting
    def reset(self) -> None:
        """Forget the held decision (call at the start of an episode)."""
        self.state = AgentState()

    def predict(
        self,
        observation: np.ndarray,
        state: AgentState | None = None,
        episode_start: bool | np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[dict[str, Any], AgentState]:
        """The ``lane-change-v0`` action for one observation (SB3-style signature).

        :param observation: a single observation of shape :attr:`observation_shape`.
        :param state: the state returned by the previous call; ``None`` uses (and updates) the
            agent's own state.
        :param episode_start: ``True`` on the first step of an episode (forgets the held decision).
        :param deterministic: greedy decision (the modules are always deterministic).
        :return: (``{"decision": int, "acceleration": float32 array of shape (1,)}``, new state).
        :raises ValueError: for an observation of the wrong shape.
        """
        obs = np.asarray(observation, dtype=np.float32)
        if obs.shape != self.observation_shape:
            raise ValueError(
                f"observation must have shape {self.observation_shape} (one lane-change-v0 observation), "
                f"got {obs.shape}"
            )
        own_state = state is None
        current = self.state if state is None else state
        if episode_start is not None and bool(np.any(episode_start)):
            current = AgentState()
        if current.steps_since_decision == 0:
            decision = self._decide(obs, deterministic, self.may_keep(current))
        else:
            decision = current.decision
        module = self.car_following if decision == 0 else self.gap_adjustment
        acceleration = np.array([module(obs)], dtype=np.float32)
        new_state = AgentState(
            decision=decision,
            steps_since_decision=(current.steps_since_decision + 1) % self.decision_period,
            keep_steps=current.keep_steps + (decision == 0),
        )
        if own_state:
            self.state = new_state
        return {"decision": decision, "acceleration": acceleration}, new_state

    def may_keep(self, state: AgentState | None = None) -> bool:
        """Whether the next decision may be 0 (keep the lane): no :attr:`keep_budget`, or the time
        kept so far in ``state`` (default the agent's own) below it."""
        current = self.state if state is None else state
        budget = self._keep_budget
        return budget is None or current.keep_steps < budget * self._policy_frequency - 1e-9

    def _decide(self, obs: np.ndarray, deterministic: bool, may_keep: bool) -> int:
        """The DQN's decision for one observation; without ``may_keep``, among the decisions but 0."""
        model = self.decision_model
        if may_keep:
            action, _ = model.predict(obs, deterministic=deterministic)
            return int(np.asarray(action).reshape(-1)[0])
        explore = getattr(model, "exploration_rate", 0.0)
        if not deterministic and model.action_space.np_random.random() < explore:
            return int(model.action_space.np_random.choice(self._others))
        if not np.isfinite(obs).all():
            raise ValueError(f"the decision layer needs a finite observation, got {obs!r}")
        policy = model.policy
        assert isinstance(policy, DQNPolicy)
        policy.set_training_mode(False)
        with th.no_grad():
            q_values = policy.q_net(th.as_tensor(obs.reshape(1, -1), device=policy.device))
        q = q_values.cpu().numpy().reshape(-1)[self._others]
        return int(self._others[int(np.argmax(q))])

    def __call__(self, observation: np.ndarray) -> dict[str, Any]:
        """``predict(observation)[0]`` with the agent's own state."""
        return self.predict(observation)[0]

    def make_env(self, config: Mapping[str, Any] | None = None, render_mode: str | None = None) -> Any:
        """The agent's env (:attr:`env_id`) with its training config, updated by ``config``."""
        import gymnasium as gym

        from highway_lc_hrl.envs.config import merge_config

        merged = copy.deepcopy(self.env_config)
        merge_config(merged, config)
        return gym.make(self.env_id, config=merged, render_mode=render_mode)

    # ------------------------------------------------------------------ bundles
    def save(self, directory: str | Path, optimizer_state: bool = False) -> Path:
        """Write the bundle (three model zips + ``manifest.json``) into ``directory``
        (:func:`~highway_lc_hrl.hierarchy.bundle.write_bundle`).

        :param optimizer_state: keep the optimisers' moment estimates in the zips (needed only to
            resume training a part; a bundle is for acting, and without them each QuadraticQ part is
            about half the size).
        :return: the directory.
        """
        env_id = None if self.env_id == DEFAULT_ENV_ID else self.env_id
        return write_bundle(
            directory,
            self._models(),
            self.env_config,
            self.metadata,
            optimizer_state,
            env_id=env_id,
            keep_budget=self.keep_budget,
        )

    def _models(self) -> tuple[BaseAlgorithm, BaseAlgorithm, BaseAlgorithm]:
        return self.decision_model, self.car_following_model, self.gap_adjustment_model

    @classmethod
    def read_manifest(cls, directory: str | Path) -> dict[str, Any]:
        """The parsed and checked ``manifest.json`` of a bundle
        (:func:`~highway_lc_hrl.hierarchy.bundle.read_manifest`).

        :raises BundleError: naming the missing or invalid entry.
        """
        return read_manifest(directory)

    @classmethod
    def load(cls, directory: str | Path, device: str = "cpu") -> HierarchicalAgent:
        """Load a bundle written by :meth:`save`.

        :param directory: the bundle directory.
        :param device: torch device for the models.
        :raises BundleError: when the manifest or a part is missing, corrupt (checksum mismatch, not a
            model zip) or inconsistent; the message names it.
        """
        path = Path(directory)
        manifest = read_manifest(path)
        warn_on_version_mismatch(path, manifest.get("packages"))
        decision, car_following, gap_adjustment = load_parts(path, manifest, device)
        try:
            return cls(
                decision,
                car_following,
                gap_adjustment,
                env_config={**LEGACY_DEFAULTS, **manifest["env_config"]},
                metadata=manifest.get("metadata"),
                env_id=manifest.get("env_id", DEFAULT_ENV_ID),
                keep_budget=manifest.get("keep_budget"),
            )
        except Exception as exc:  # config validation and env construction: ValueError, TypeError, ...
            raise BundleError(
                f"bundle {str(path)!r}: env_config or models inconsistent: {type(exc).__name__}: {exc}"
            ) from exc

    @classmethod
    def pretrained_path(cls, name: str = PRETRAINED_NAME) -> Path:
        """Directory of a bundle shipped with the package (:func:`highway_lc_hrl.files.pretrained_path`).

        :param name: the bundle's directory name inside ``highway_lc_hrl/pretrained``.
        :raises ValueError: for an empty name or one with a path separator or ``..``.
        """
        return pretrained_path(name)

    @classmethod
    def pretrained(cls, name: str = PRETRAINED_NAME, device: str = "cpu") -> HierarchicalAgent:
        """The shipped pretrained agent (``python -m train.pipeline`` made it; see its manifest)."""
        return cls.load(cls.pretrained_path(name), device=device)
