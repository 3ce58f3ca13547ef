"""The agents ``python -m evaluate`` knows, each with the env it is evaluated on.

- ``hrl``: the paper's agent, a DQN decision layer over two QuadraticQ modules, our executor;
  bundle ``highway_lc_hrl/pretrained/hrl-v0``; env ``lane-change-v0``.
- ``hrl-now``: an ablation of ``hrl``: the same bundle's modules and executor with the decision
  layer replaced by "1: change lane now" at every step (what the learned decision adds).
- ``td3``: the same hierarchy with SB3 TD3 modules in place of QuadraticQ; bundle
  ``highway_lc_hrl/pretrained/td3-v0``; env ``lane-change-v0``.
- ``gap-acceptance``: a critical-gap rule (when and which gap), IDM and its adjustment law
  (longitudinal), our executor (how), :class:`highway_lc_hrl.baselines.GapAcceptancePolicy`; env
  ``lane-change-v0`` observing the target follower's speed, with the learned agents' comfort floor
  (:data:`GAP_ACCEPTANCE_CONFIG`).
- ``idm-mobil``: highway-env's IDM + MOBIL ego routed to the target lane, highway-env's lateral
  controller; env ``idm-mobil-lane-change-v0``.
- ``flat-dqn``: SB3 DQN end to end on highway-env's meta-actions; model
  ``highway_lc_hrl/pretrained/flat-dqn-v0/`` (a bundle, ``train/flat_dqn.py``; a bare SB3 DQN zip is
  also accepted); env ``flat-lane-change-v0``.

Every agent is evaluated on the same scene distribution: its env config is the package defaults
(of its env class), then the keys of its training config that belong to the agent rather than to
the scene (:data:`AGENT_KEYS`: what it observes, its action bounds and rates, our executor's
parameters, the flat agent's speed grid), then the scenario's
(:func:`highway_lc_hrl.envs.scenarios.scenario_config`), then ``record_trajectory=True`` (comfort from
the per-frame telemetry), then any user overrides. :meth:`EvalAgent.training_differences` lists the
scene keys a model was trained with that differ from the evaluation's (a model trained on older
defaults, for instance).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import highway_lc_hrl  # noqa: F401  (registers the envs)
from evaluate.make_commands import MAKE_COMMANDS
from highway_lc_hrl.baselines import FlatLaneChangeEnv, GapAcceptancePolicy, IDMMobilLaneChangeEnv
from highway_lc_hrl.envs.config import default_config, merge_config
from highway_lc_hrl.envs.gap_acceptance import POSITION_GAIN, SPEED_GAIN
from highway_lc_hrl.envs.scenarios import scenario_config
from highway_lc_hrl.files import pretrained_dir, sha256

AGENTS: tuple[str, ...] = ("hrl", "hrl-now", "td3", "gap-acceptance", "idm-mobil", "flat-dqn")
#: The simulators an agent runs in: highway-env's own traffic, or SUMO's (``sumo-lane-change-v0``,
#: the extra ``sumo``), for the agents that drive ``lane-change-v0``.
SIMULATORS: tuple[str, ...] = ("highway-env", "sumo")
#: The env of each simulator for an agent of ``lane-change-v0``.
SIMULATOR_ENV_IDS: dict[str, str] = {
    "highway-env": "highway_lc_hrl:lane-change-v0",
    "sumo": "highway_lc_hrl:sumo-lane-change-v0",
}

#: One-line definitions (the report prints them).
DESCRIPTIONS: dict[str, str] = {
    "hrl": "the paper's hierarchy: DQN decides when, QuadraticQ modules the acceleration, quintic + Pure "
    "Pursuit execute",
    "hrl-now": "ablation: the hrl bundle's modules and executor, the decision fixed at "
    '"the gap beside, now"',
    "td3": "the same hierarchy with SB3 TD3 modules in place of QuadraticQ (same training pipeline)",
    "gap-acceptance": "critical lead/lag gap rule decides when and which gap, IDM and the rule's "
    "adjustment law the acceleration, our executor the lane change",
    "idm-mobil": "highway-env's IDM + MOBIL ego routed to the target lane, highway-env's lateral controller",
    "flat-dqn": "SB3 DQN end to end on highway-env's meta-actions (one per second), highway-env's "
    "controllers",
}

PRETRAINED_BUNDLES = {"hrl": "hrl-v0", "hrl-now": "hrl-v0", "td3": "td3-v0"}

#: Env config keys taken from a model's training config: the agent's interface (observation, action
#: bounds, rates), our executor's parameters (its start and abort rules, the longitudinal safety
#: guard) and the flat agent's speed grid. The observation's ``noise_std`` is the scenario's, not
#: the training's.
AGENT_KEYS: tuple[str, ...] = (
    "observation",
    "acceleration_range",
    "decision_period",
    "decision_space",
    "withdraw_on_decision",
    "jerk_limit",
    "guard_jerk_limit",
    "deceleration_limit",
    "emergency_release",
    "gap_selection",
    "lateral_acceleration_limit",
    "lane_change_retime_tolerance",
    "stationary_queue_gap",
    "gap_speed_match",
    "gap_alignment",
    "gap_commitment",
    "pull_out_gap",
    "start_braking_prediction",
    "guard_braking_onset",
    "queue_creep_speed",
    "policy_frequency",
    "simulation_frequency",
    "lane_change_duration",
    "abort_unsafe_lane_change",
    "lane_change_time_gap",
    "reaction_time",
    "minimum_distance",
    "safety_guard",
    "target_speeds",
)
#: Keys that only shape a reward (or the learner's discount): irrelevant to the metrics.
_REWARD_KEY_PARTS = ("reward", "gamma", "time_penalty")
FLAT_MODEL_NAME = "flat-dqn-v0"


class ModelNotFoundError(FileNotFoundError):
    """The model an agent needs is missing; the message says how to make it."""


def default_model_path(agent: str) -> Path | None:
    """The shipped model of an agent (a bundle directory or a zip), ``None`` for the rule-based ones."""
    if agent in PRETRAINED_BUNDLES:
        return pretrained_dir() / PRETRAINED_BUNDLES[agent]
    if agent == "flat-dqn":
        return pretrained_dir() / FLAT_MODEL_NAME
    return None


def merged_config(base: Mapping[str, Any], *updates: Mapping[str, Any] | None) -> dict[str, Any]:
    """A copy of a complete env config with ``updates`` merged in (``observation`` key by key).

    :raises ValueError: for a key the config does not have.
    """
    config = copy.deepcopy(dict(base))
    for update in updates:
        merge_config(config, update)
    return config


class _Stateless:
    """A memoryless policy with the ``reset()`` every evaluated policy has."""

    def __init__(self, act: Callable[[Any], Any]) -> None:
        self.act = act

    def reset(self) -> None:
        """Nothing to forget."""

    def __call__(self, observation: Any) -> Any:
        return self.act(observation)


class _SB3Policy:
    """An SB3 model as a deterministic policy with ``reset()``."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def reset(self) -> None:
        """Nothing to forget."""

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        action, _ = self.model.predict(np.asarray(observation, dtype=np.float32), deterministic=deterministic)
        return int(np.asarray(action).reshape(-1)[0]), None


def agent_part(training_config: Mapping[str, Any] | None) -> dict[str, Any]:
    """The :data:`AGENT_KEYS` of a training config (without the observation's ``noise_std``)."""
    part = {k: copy.deepcopy(v) for k, v in dict(training_config or {}).items() if k in AGENT_KEYS}
    if isinstance(part.get("observation"), Mapping):
        part["observation"] = {k: v for k, v in part["observation"].items() if k != "noise_std"}
    return part


class EvalAgent:
    """An agent ready to evaluate: its env (per scenario) and its policy (per env).

    :param name: one of :data:`AGENTS`.
    :param env_id: the registered env id it acts on.
    :param base_config: the complete env config before the scenario (package defaults + agent keys).
    :param info: what produced it (model path, checksum, training record), for ``metrics.json``.
    :param training_config: the complete env config the model was trained with, if known.
    """

    def __init__(
        self,
        name: str,
        env_id: str,
        base_config: Mapping[str, Any],
        info: Mapping[str, Any],
        training_config: Mapping[str, Any] | None = None,
    ) -> None:
        self.name = name
        self.env_id = env_id
        self.base_config = copy.deepcopy(dict(base_config))
        self.info = dict(info)
        self.training_config = copy.deepcopy(dict(training_config)) if training_config else None

    @property
    def simulator(self) -> str:
        """``sumo`` for an agent moved to SUMO (:meth:`in_sumo`), else ``highway-env``."""
        return "sumo" if self.env_id == SIMULATOR_ENV_IDS["sumo"] else "highway-env"

    def in_sumo(self) -> EvalAgent:
        """Move the agent to ``sumo-lane-change-v0`` (the same config, plus ``sumo``'s defaults).

        :raises ValueError: for an agent whose env is not ``lane-change-v0`` (its ego is
            highway-env's own vehicle, which the co-simulation does not drive).
        """
        if self.env_id != SIMULATOR_ENV_IDS["highway-env"]:
            raise ValueError(
                f"agent {self.name!r} does not run in SUMO: only the agents of lane-change-v0 do "
                f"({', '.join(SUMO_AGENTS)}); its env is {self.env_id}"
            )
        from highway_lc_hrl.sumo.traffic import SUMO_DEFAULTS

        self.env_id = SIMULATOR_ENV_IDS["sumo"]
        self.base_config["sumo"] = dict(SUMO_DEFAULTS)
        return self

    def training_differences(self) -> dict[str, Any]:
        """Scene keys whose training value differs from the evaluation's: ``{key: [training, eval]}``.

        Agent keys and reward-only keys are left out; empty for rule-based agents.
        """
        if self.training_config is None:
            return {}
        diff = {}
        for key, value in self.training_config.items():
            if key in AGENT_KEYS or any(part in key for part in _REWARD_KEY_PARTS):
                continue
            if key in self.base_config and self.base_config[key] != value:
                diff[key] = [value, self.base_config[key]]
        return diff

    def env_config(
        self,
        scenario: str,
        noise_std: float | None = None,
        overrides: Mapping[str, Any] | None = None,
    ) -> dict[str, Any]:
        """The complete env config of a scenario (see the module docstring).

        :raises ValueError: for an unknown scenario, a noise level on another scenario or a bad key.
        """
        return merged_config(
            self.base_config, scenario_config(scenario, noise_std), {"record_trajectory": True}, overrides
        )

    def make_env(
        self,
        scenario: str = "nominal",
        noise_std: float | None = None,
        overrides: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> gym.Env:
        """A new env of the agent on a scenario."""
        config = self.env_config(scenario, noise_std, overrides)
        return gym.make(self.env_id, config=config, render_mode=render_mode)

    def make_policy(self, env: gym.Env) -> Any:
        """A policy for ``env`` (callable or SB3-style ``predict``), with ``reset()``."""
        raise NotImplementedError


class _HierarchicalEvalAgent(EvalAgent):
    def __init__(self, name: str, bundle: Path) -> None:
        from highway_lc_hrl.hierarchy import HierarchicalAgent
        from highway_lc_hrl.hierarchy.bundle import bundle_sha256

        self.agent = HierarchicalAgent.load(bundle)
        manifest = HierarchicalAgent.read_manifest(bundle)
        info = {
            "model": str(bundle),
            "sha256": bundle_sha256(bundle),
            "parts": {k: v.get("algorithm") for k, v in manifest["parts"].items()},
            "keep_budget": self.agent.keep_budget,
            "training": manifest.get("metadata", {}),
        }
        base = merged_config(default_config(), agent_part(self.agent.env_config))
        super().__init__(name, "highway_lc_hrl:lane-change-v0", base, info, self.agent.env_config)

    def make_policy(self, env: gym.Env) -> Any:
        return self.agent

    def set_keep_budget(self, budget: float | None) -> None:
        """Evaluate with another keep budget [s] than the bundle's
        (:attr:`HierarchicalAgent.keep_budget`; ``None``: none); recorded in :attr:`info`.

        :raises ValueError, TypeError: for a budget the agent refuses.
        """
        self.agent.keep_budget = budget
        self.info["keep_budget"] = self.agent.keep_budget


class _AlwaysNow:
    """The decision layer replaced by "change lane now": 1 in the paper's decision space, "the gap
    beside" in ``gaps``; the gap-adjustment module drives."""

    def __init__(self, agent: Any) -> None:
        from highway_lc_hrl.safety.gaps import CANDIDATES

        self.agent = agent
        paper = agent.env_config["decision_space"] == "paper"
        self.decision = 1 if paper else 1 + CANDIDATES.index("beside")

    def reset(self) -> None:
        """Nothing to forget (the decision never changes)."""

    def __call__(self, observation: Any) -> dict[str, Any]:
        acceleration = np.array([self.agent.gap_adjustment(observation)], dtype=np.float32)
        return {"decision": self.decision, "acceleration": acceleration}


class _AlwaysNowEvalAgent(_HierarchicalEvalAgent):
    def __init__(self, bundle: Path) -> None:
        super().__init__("hrl-now", bundle)
        self.info.pop("keep_budget", None)  # the fixed decision never keeps the lane: no budget to spend

    def make_policy(self, env: gym.Env) -> Any:
        return _AlwaysNow(self.agent)


#: The ``gap-acceptance`` agent's env keys: its rule needs the target follower's speed, and its
#: commands are floored at the learned agents' comfort floor (``deceleration_limit`` 2.5 m/s^2, the
#: fast preset's ``env`` section that every shipped bundle runs with; the safety layer's braking is
#: not floored), so that both drive the same actuator (docs/paper-mapping.md, "The gap-acceptance
#: baseline's adjustment").
GAP_ACCEPTANCE_CONFIG: dict[str, Any] = {
    "observation": {"observe_follower_speed": True},
    "deceleration_limit": 2.5,
}


class _GapAcceptanceEvalAgent(EvalAgent):
    def __init__(self) -> None:
        config = merged_config(default_config(), GAP_ACCEPTANCE_CONFIG)
        info = {
            "rule": "GapAcceptancePolicy(lead_time_gap=1.0, lag_time_gap=1.5, min_gap=2.0, b=4.0, "
            f"position_gain={POSITION_GAIN}, speed_gain={SPEED_GAIN})"
        }
        super().__init__("gap-acceptance", "highway_lc_hrl:lane-change-v0", config, info)

    def make_policy(self, env: gym.Env) -> Any:
        return GapAcceptancePolicy(env)


class _IDMMobilEvalAgent(EvalAgent):
    def __init__(self) -> None:
        super().__init__(
            "idm-mobil",
            "highway_lc_hrl.baselines:idm-mobil-lane-change-v0",
            IDMMobilLaneChangeEnv.default_config(),
            {"rule": "highway-env IDMVehicle + MOBIL, route to the target lane"},
        )

    def make_policy(self, env: gym.Env) -> Any:
        return _Stateless(lambda observation: 0)


class _FlatDQNEvalAgent(EvalAgent):
    """The flat DQN from a bundle (``manifest.json`` of format ``FLAT_FORMAT``, as shipped), or from
    a bare SB3 DQN zip (a user's own; evaluated with the flat env's default config)."""

    def __init__(self, model: Path) -> None:
        from highway_lc_hrl.hierarchy.bundle import FLAT_FORMAT, load_model, load_parts, read_manifest

        training: dict[str, Any] | None = None
        metadata: Any = {}
        if model.is_dir():
            manifest = read_manifest(model, FLAT_FORMAT)
            (self.model,) = load_parts(model, manifest)
            training, metadata = manifest["env_config"], manifest.get("metadata", {})
            file = model / manifest["parts"]["policy"]["file"]
        else:
            self.model = load_model(model, "DQN", f"agent 'flat-dqn': model {str(model)!r}")
            file = model
        config = merged_config(FlatLaneChangeEnv.default_config(), agent_part(training))
        info = {"model": str(model), "sha256": sha256(file), "training": metadata}
        super().__init__("flat-dqn", "highway_lc_hrl.baselines:flat-lane-change-v0", config, info, training)

    def make_policy(self, env: gym.Env) -> Any:
        return _SB3Policy(self.model)


#: The agents that run in SUMO (their env is ``lane-change-v0``).
SUMO_AGENTS: tuple[str, ...] = ("hrl", "hrl-now", "td3", "gap-acceptance")


def build_agent(name: str, model: str | Path | None = None, simulator: str = "highway-env") -> EvalAgent:
    """The agent ``name`` with its model, in ``simulator``.

    :param simulator: one of :data:`SIMULATORS`; ``sumo`` for :data:`SUMO_AGENTS` only.

    :param name: one of :data:`AGENTS`.
    :param model: for ``hrl`` / ``td3`` a bundle directory, for ``flat-dqn`` a bundle directory or an
        SB3 DQN zip; default the
        shipped one. Rule-based agents take none.
    :raises ValueError: for an unknown agent, or a model given to a rule-based agent.
    :raises ModelNotFoundError: when the model is missing (the message says how to make it).
    :raises BundleError: when the model is there but cannot be loaded (the message names the part).
    """
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; choose from {list(AGENTS)}")
    if simulator not in SIMULATORS:
        raise ValueError(f"unknown simulator {simulator!r}; choose from {list(SIMULATORS)}")
    agent = _build_agent(name, model)
    return agent.in_sumo() if simulator == "sumo" else agent


def _build_agent(name: str, model: str | Path | None) -> EvalAgent:
    if name in ("gap-acceptance", "idm-mobil"):
        if model is not None:
            raise ValueError(f"agent {name!r} is rule-based and takes no --bundle")
        return _GapAcceptanceEvalAgent() if name == "gap-acceptance" else _IDMMobilEvalAgent()
    path = Path(model) if model is not None else default_model_path(name)
    assert path is not None
    hint = f"make it with `{MAKE_COMMANDS[name]}`" if model is None else "check the path given with --bundle"
    if name in PRETRAINED_BUNDLES:
        if not (path / "manifest.json").is_file():
            raise ModelNotFoundError(f"agent {name!r}: no agent bundle at {str(path)!r}; {hint}")
        return _AlwaysNowEvalAgent(path) if name == "hrl-now" else _HierarchicalEvalAgent(name, path)
    if not ((path / "manifest.json").is_file() or path.is_file()):
        raise ModelNotFoundError(f"agent {name!r}: no model bundle or file at {str(path)!r}; {hint}")
    return _FlatDQNEvalAgent(path)
