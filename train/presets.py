"""The hyperparameter presets: one schema for every stage, and the settings a stage reads from it.

A preset is a file ``train/hyperparams/<preset>.yml`` (:data:`PRESETS`) with an ``env`` section (env
config keys every stage shares) and one section per stage of :data:`STAGES` (the paper's three,
then the flat baseline and highway-env's DQN recipe), each with the keys of
:data:`STAGE_KEYS`. DQN stages give their epsilon
schedule in absolute learner steps (``exploration_steps``); :func:`dqn_kwargs` converts it.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from highway_lc_hrl.envs.config import default_config, merge_config
from highway_lc_hrl.envs.validation import validate_config
from highway_lc_hrl.hierarchy.bundle import AMENDABLE_KEYS, check_keep_budget

HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams"
PRESETS = ("fast", "paper")


@dataclass(frozen=True)
class Stage:
    """One training stage: a section of every preset file and the env it learns on.

    :param env_id: the registered env id (``run.json``'s ``env_id``).
    :param module: the module that registers it (``gym.make("<module>:<env_id>")`` imports it).
    :param env_gamma: set the env config's ``gamma`` to the learner's (the decision env sums a
        macro step's rewards with it; the module stages keep it for the record; the flat baseline's
        env sums its macro step undiscounted, so its config is left as it is).
    :param shared_env: whether the preset's shared ``env`` section applies (this package's config
        keys: not to a highway-env env of another package, which would take unknown keys silently).
    """

    env_id: str
    module: str = "highway_lc_hrl"
    env_gamma: bool = True
    shared_env: bool = True

    @property
    def gym_id(self) -> str:
        """``<module>:<env_id>``, for ``gym.make``."""
        return f"{self.module}:{self.env_id}"


#: The stages, in the paper's order, then the flat baseline and highway-env's canonical DQN recipe.
STAGES: dict[str, Stage] = {
    "car_following": Stage("car-following-v0"),
    "gap_adjustment": Stage("gap-adjustment-v0"),
    "decision": Stage("lane-change-decision-v0"),
    "flat_dqn": Stage("flat-lane-change-v0", module="highway_lc_hrl.baselines", env_gamma=False),
    "highway_dqn": Stage("highway-fast-v0", module="highway_env", env_gamma=False, shared_env=False),
    "highway_decision": Stage("highway-lane-change-decision-v0", shared_env=False),
}
#: The keys a stage section may hold; ``total_timesteps`` and ``algo`` are required.
STAGE_KEYS = (
    "total_timesteps",
    "algo",
    "td3",
    "env",
    "env_profiles",
    "reward_scale",
    "keep_budget",
    "bundle_env",
    "n_envs",
)
#: The stages whose model is a hierarchical agent's decision layer: only they may hold
#: ``keep_budget`` and ``bundle_env`` (the bundle's agent's,
#: :class:`~highway_lc_hrl.hierarchy.HierarchicalAgent`).
DECISION_STAGES = ("decision", "highway_decision")


class StageSettings(NamedTuple):
    """What a preset says about one stage.

    :param env_config: env config keys of the stage: the preset's ``env`` section, then the stage's.
    :param algo: the learner's keyword arguments (the ``algo`` section, or ``td3`` for TD3).
    :param total_timesteps: learner steps [env steps; decisions for the DQN stages].
    :param reward_scale: factor on the rewards the learner sees (the logs keep the true ones).
    :param env_profiles: the training envs' per-episode config profiles (``[{weight, env}]``,
        :mod:`train.env_profiles`); empty: every episode under ``env_config``.
    :param keep_budget: how long [s] per episode the bundle's agent may keep the lane (a decision
        stage's; :class:`~highway_lc_hrl.hierarchy.HierarchicalAgent`); ``None``: no budget. The
        DQN's training is unchanged.
    :param n_envs: the stage's training envs (``SubprocVecEnv`` when > 1; ``--n-envs`` overrides
        it). Part of what is learned: SB3 applies ``gradient_steps`` per vectorised step, so a
        section that sets ``n_envs`` sets ``gradient_steps`` with it.
    :param bundle_env: executor settings (keys of
        :data:`~highway_lc_hrl.hierarchy.bundle.AMENDABLE_KEYS`, which act on the command after the
        models) that the bundle's agent runs with on top of ``env_config`` (a decision stage's;
        :attr:`agent_env_config`). Like ``keep_budget``, the DQN's training does not see them.
    """

    env_config: dict[str, Any]
    algo: dict[str, Any]
    total_timesteps: int
    reward_scale: float
    env_profiles: list[dict[str, Any]]
    keep_budget: float | None = None
    n_envs: int = 1
    bundle_env: Mapping[str, Any] | None = None

    @property
    def agent_env_config(self) -> dict[str, Any]:
        """The bundle's env config: the stage's ``env_config`` with ``bundle_env`` over it."""
        return {**copy.deepcopy(self.env_config), **copy.deepcopy(dict(self.bundle_env or {}))}


def load_preset(preset: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The parsed and checked preset file: an ``env`` section and one section per stage of :data:`STAGES`.

    Every stage section holds ``total_timesteps`` (an int >= 1) and ``algo`` (a mapping), and may
    hold ``td3`` (a mapping), ``env`` (a mapping), ``env_profiles`` (a list of ``{weight, env}``,
    :mod:`train.env_profiles`), ``reward_scale`` (a number > 0) and ``n_envs`` (an int >= 1, the
    stage's training envs); a stage of :data:`DECISION_STAGES` also ``keep_budget`` (``null`` or
    seconds >= 0).

    :param preset: one of :data:`PRESETS`, a file ``train/hyperparams/<preset>.yml``.
    :param overrides: dotted keys set over the file before the checks (:func:`apply_overrides`).
    :raises ValueError: for an unknown preset, a missing section or key, an unknown key or a value
        out of range, naming it.
    """
    path = HYPERPARAMS / f"{preset}.yml"
    if preset not in PRESETS or not path.is_file():
        raise ValueError(
            f"unknown preset {preset!r}: choose from {PRESETS} (files {HYPERPARAMS}/<preset>.yml)"
        )
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"preset {path}: expected a mapping of sections, got {type(data).__name__}")
    if overrides:
        data = apply_overrides(data, overrides)
    unknown = sorted(set(data) - {"env", *STAGES})
    if unknown:
        raise ValueError(f"preset {path}: unknown sections {unknown}; allowed: env, {', '.join(STAGES)}")
    for name in ("env", *STAGES):
        if not isinstance(data.get(name), dict):
            raise ValueError(f"preset {path}: section {name!r} missing or not a mapping")
    for stage in STAGES:
        where = f"preset {path}, stage {stage!r}"
        _check_stage_section(where, data[stage])
        if "keep_budget" in data[stage]:
            if stage not in DECISION_STAGES:
                raise ValueError(
                    f"{where}: 'keep_budget' belongs to a decision stage ({', '.join(DECISION_STAGES)})"
                )
            try:
                check_keep_budget(data[stage]["keep_budget"])
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where}: {exc}") from exc
        if "bundle_env" in data[stage]:
            check_bundle_env(where, stage, data[stage]["bundle_env"])
    return data


def check_bundle_env(where: str, stage: str, values: Any) -> dict[str, Any]:
    """A decision stage's ``bundle_env`` checked: a mapping of executor settings
    (:data:`~highway_lc_hrl.hierarchy.bundle.AMENDABLE_KEYS`) whose values the env accepts.

    :param where: what holds it, for the error message.
    :param stage: the stage's name.
    :raises ValueError: for another stage, a value that is not a mapping, a key outside
        ``AMENDABLE_KEYS`` or a value the env's config validation refuses, naming it.
    """
    if stage not in DECISION_STAGES:
        raise ValueError(f"{where}: 'bundle_env' belongs to a decision stage ({', '.join(DECISION_STAGES)})")
    if not isinstance(values, Mapping):
        raise ValueError(f"{where}: 'bundle_env' must be a mapping of executor settings, got {values!r}")
    unknown = sorted(set(values) - set(AMENDABLE_KEYS))
    if unknown:
        raise ValueError(
            f"{where}: 'bundle_env' keys {unknown} are not executor settings; "
            f"allowed: {', '.join(AMENDABLE_KEYS)}"
        )
    config = default_config()
    merge_config(config, values)
    try:
        validate_config(config)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: 'bundle_env': {exc}") from exc
    return dict(values)


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of a preset's data with dotted keys set: ``env.<key>`` (an env config key of every
    stage), ``<stage>.total_timesteps``, ``<stage>.reward_scale``, ``<stage>.n_envs``, ``<stage>.algo.<key>``,
    ``<stage>.td3.<key>``, ``<stage>.env.<key>``; deeper keys set inside nested mappings
    (``gap_adjustment.algo.policy_kwargs.initial_c``). The result is checked like the file.

    :param data: the preset's sections.
    :param overrides: dotted key -> value.
    :raises ValueError: for a key that names no section or stage key, naming it and the allowed ones.
    """
    result = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        parts = str(key).split(".")
        if len(parts) < 2 or not all(parts):
            raise ValueError(
                f"override {key!r}: expected '<section>.<key>' with a section among env, {', '.join(STAGES)}"
            )
        section = parts[0]
        if section not in ("env", *STAGES):
            allowed = ", ".join(("env", *STAGES))
            raise ValueError(f"override {key!r}: unknown section {section!r}; allowed: {allowed}")
        if section != "env":
            if parts[1] not in STAGE_KEYS:
                allowed = ", ".join(STAGE_KEYS)
                raise ValueError(f"override {key!r}: unknown stage key {parts[1]!r}; allowed: {allowed}")
            if parts[1] in ("total_timesteps", "reward_scale", "n_envs") and len(parts) > 2:
                raise ValueError(f"override {key!r}: {parts[1]!r} holds a number, not a mapping")
            if parts[1] in ("algo", "td3", "env") and len(parts) < 3:
                raise ValueError(f"override {key!r}: name a key inside {parts[1]!r} ('{key}.<key>')")
        node = result.setdefault(section, {})
        for part in parts[1:-1]:
            if not isinstance(node, dict):
                raise ValueError(f"override {key!r}: {part!r} is inside a value that is not a mapping")
            node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ValueError(f"override {key!r}: its parent is not a mapping")
        node[parts[-1]] = copy.deepcopy(value)
    return result


def _check_stage_section(where: str, section: Mapping[str, Any]) -> None:
    unknown = sorted(set(section) - set(STAGE_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}; allowed: {', '.join(STAGE_KEYS)}")
    steps = section.get("total_timesteps")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"{where}: 'total_timesteps' must be an int >= 1, got {steps!r}")
    for key in ("algo", "td3", "env"):
        if (key == "algo" or key in section) and not isinstance(section.get(key), dict):
            raise ValueError(f"{where}: {key!r} must be a mapping, got {section.get(key)!r}")
    if "env_profiles" in section:
        check_env_profiles(where, section["env_profiles"])
    scale = section.get("reward_scale", 1.0)
    if not _is_positive_number(scale):
        raise ValueError(f"{where}: 'reward_scale' must be a finite number > 0, got {scale!r}")
    n_envs = section.get("n_envs", 1)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"{where}: 'n_envs' must be an int >= 1, got {n_envs!r}")


def _is_positive_number(value: Any) -> bool:
    """Whether ``value`` is a finite int or float > 0 (a bool is not a number here)."""
    return (
        not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value) and value > 0
    )


def check_env_profiles(where: str, profiles: Any) -> list[dict[str, Any]]:
    """The profiles as plain dicts, checked for shape: a non-empty list of ``{weight, env}``.

    The env keys themselves are checked against the env config by
    :class:`train.env_profiles.EnvProfiles`, when the envs are built.

    :param where: what holds them, for the error message (``preset ..., stage ...``).
    :param profiles: the ``env_profiles`` value.
    :raises ValueError: for a value that is not such a list, naming the entry and the problem.
    """
    if not isinstance(profiles, Sequence) or isinstance(profiles, str) or not profiles:
        raise ValueError(
            f"{where}: 'env_profiles' must be a non-empty list of {{weight, env}}, got {profiles!r}"
        )
    result = []
    for i, entry in enumerate(profiles):
        name = f"{where}: env_profiles[{i}]"
        if not isinstance(entry, Mapping) or set(entry) != {"weight", "env"}:
            raise ValueError(
                f"{name} must be a mapping with exactly the keys 'weight' and 'env', got {entry!r}"
            )
        weight = entry["weight"]
        if not _is_positive_number(weight):
            raise ValueError(f"{name}.weight must be a finite number > 0, got {weight!r}")
        if not isinstance(entry["env"], Mapping):
            raise ValueError(f"{name}.env must be a mapping of env config keys, got {entry['env']!r}")
        result.append({"weight": float(weight), "env": copy.deepcopy(dict(entry["env"]))})
    return result


def stage_settings(
    preset: str, stage: str, algorithm: str = "QuadraticQ", overrides: Mapping[str, Any] | None = None
) -> StageSettings:
    """The settings of one stage of a preset.

    :param preset: one of :data:`PRESETS`.
    :param stage: one of :data:`STAGES`.
    :param overrides: dotted keys set over the preset (:func:`apply_overrides`).
    :param algorithm: the learner: a stage's ``algo`` section is for its default learner (QuadraticQ
        for the modules, DQN for the decision and the flat baseline), a ``td3`` section holds TD3's
        kwargs for the baseline that swaps TD3 in for QuadraticQ.
    :raises ValueError: for an unknown stage, or a stage without a section for ``algorithm``.
    """
    if stage not in STAGES:
        raise ValueError(f"unknown stage {stage!r}; choose from {tuple(STAGES)}")
    data = load_preset(preset, overrides)
    section = copy.deepcopy(data[stage])
    shared = copy.deepcopy(data["env"]) if STAGES[stage].shared_env else {}
    env_config = {**shared, **section.get("env", {})}
    key = "td3" if algorithm == "TD3" else "algo"
    if key not in section:
        raise ValueError(f"preset {preset!r}, stage {stage!r} has no {key!r} section for {algorithm}")
    algo = section[key]
    if STAGES[stage].env_gamma and "gamma" in algo:
        env_config["gamma"] = algo["gamma"]
    where = f"preset {preset!r}, stage {stage!r}"
    profiles = check_env_profiles(where, section["env_profiles"]) if "env_profiles" in section else []
    return StageSettings(
        env_config,
        algo,
        section["total_timesteps"],
        float(section.get("reward_scale", 1.0)),
        profiles,
        check_keep_budget(section.get("keep_budget")),
        section.get("n_envs", 1),
        dict(section["bundle_env"]) if "bundle_env" in section else None,
    )


def dqn_exploration_fraction(exploration_steps: int, total_timesteps: int) -> float:
    """DQN's ``exploration_fraction`` for an epsilon decaying over an absolute number of steps.

    SB3's DQN decays epsilon linearly over ``exploration_fraction * total_timesteps`` learner steps.
    The fraction is not clamped to 1: for a run shorter than ``exploration_steps`` epsilon keeps the
    preset's slope and is still decaying when the run ends (clamping would squeeze the whole decay
    into the shorter run, a different schedule).

    :param exploration_steps: learner steps [env steps; decisions] over which epsilon goes from
        ``exploration_initial_eps`` to ``exploration_final_eps``; an int >= 1.
    :param total_timesteps: learner steps of the run; an int >= 1.
    :raises ValueError: when either is not an int >= 1.
    """
    for name, value in (("exploration_steps", exploration_steps), ("total_timesteps", total_timesteps)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name!r} must be an int >= 1, got {value!r}")
    return exploration_steps / total_timesteps


def dqn_kwargs(algo: Mapping[str, Any], total_timesteps: int) -> dict[str, Any]:
    """SB3 DQN keyword arguments from a stage's ``algo`` section: ``exploration_steps`` made a fraction.

    :param algo: the section; must hold ``exploration_steps`` (see :func:`dqn_exploration_fraction`).
    :param total_timesteps: learner steps of the run.
    :raises ValueError: when ``exploration_steps`` is missing or out of range, or when the section
        also sets ``exploration_fraction`` (it would be overwritten).
    """
    kwargs = dict(algo)
    if "exploration_fraction" in kwargs:
        raise ValueError("'exploration_fraction' is derived from 'exploration_steps': set that one only")
    if "exploration_steps" not in kwargs:
        raise ValueError("DQN stage: 'algo' must set 'exploration_steps' (an int >= 1, learner steps)")
    steps = kwargs.pop("exploration_steps")
    kwargs["exploration_fraction"] = dqn_exploration_fraction(steps, total_timesteps)
    return kwargs
