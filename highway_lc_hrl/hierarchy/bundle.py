"""Model bundles on disk: a directory of SB3 model zips and a checked ``manifest.json``.

Every shipped model is a bundle: the hierarchical agent (format :data:`BUNDLE_FORMAT`, the three
parts of :data:`PARTS`) and the flat baseline (format :data:`FLAT_FORMAT`, the one part of
:data:`FLAT_PARTS`); :data:`FORMATS` maps each format to its parts.

:func:`write_bundle` writes one (format version, package versions, env config, metadata, SHA-256 of
each part, the agent's ``keep_budget`` when it has one); :func:`amend_env_config` changes an
executor setting of an existing bundle and records the change in its metadata,
:func:`amend_keep_budget` likewise its agent's keep budget; :func:`read_manifest` parses and checks
its manifest, :func:`part_file` one part's file and :func:`load_parts` its model zips, each failure
a :class:`BundleError` naming the part or manifest entry: the manifest's format and version;
``env_config`` present and a JSON object; ``keep_budget``, if present, ``null`` or seconds >= 0; for
each part an entry with a ``file`` that is a bare file name inside the bundle (no
directories, no ``..``, no absolute path), an existing file, a matching SHA-256, a declared
algorithm among :data:`ALGORITHMS`, a zip that the algorithm loads (anything SB3, zipfile, pickle or
torch raise is caught) and whose policy is that algorithm's (a DQN declared for a QuadraticQ zip is
refused). The manifest's ``packages`` are compared with the installed versions
(:func:`warn_on_version_mismatch`). What a bundle *means* (the agent, its spaces against its env
config) is :class:`~highway_lc_hrl.hierarchy.agent.HierarchicalAgent`'s. :func:`bundle_sha256` is a
bundle's identity: its manifest and the files the manifest names, not whatever else lies in the
directory (training logs, checkpoints).
"""

from __future__ import annotations

import importlib.metadata
import json
import math
import platform
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import DQN, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.dqn.policies import DQNPolicy
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import TD3Policy

from highway_lc_hrl.algos.quadratic_q import QuadraticQ
from highway_lc_hrl.algos.quadratic_q.policies import QuadraticQPolicy
from highway_lc_hrl.files import sha256, sha256_of_files

BUNDLE_FORMAT = "highway_lc_hrl.hierarchical_agent"
BUNDLE_VERSION = 1
MANIFEST = "manifest.json"
PARTS = ("decision", "car_following", "gap_adjustment")
#: The flat end-to-end baseline's bundle (``flat-dqn-v0``): one DQN.
FLAT_FORMAT = "highway_lc_hrl.flat_agent"
FLAT_PARTS = ("policy",)
#: The env a hierarchical agent acts in, when its manifest names none (bundles before ``env_id``).
DEFAULT_ENV_ID = "highway_lc_hrl:lane-change-v0"
#: The envs a hierarchical agent may act in (manifest ``env_id``).
AGENT_ENV_IDS: tuple[str, ...] = (DEFAULT_ENV_ID, "highway_lc_hrl:highway-lane-change-v0")
#: The parts of each bundle format, in the order :func:`load_parts` returns them.
FORMATS: dict[str, tuple[str, ...]] = {BUNDLE_FORMAT: PARTS, FLAT_FORMAT: FLAT_PARTS}
#: Config keys added after bundles were first shipped, with the behaviour bundles had before them
#: (a bundle's ``env_config`` holds every key of its time).
LEGACY_DEFAULTS: dict[str, Any] = {
    "decision_space": "paper",
    "withdraw_on_decision": True,
    "jerk_limit": None,
    "guard_jerk_limit": None,
    "gap_selection": "every_decision",
    "lateral_acceleration_limit": None,
    "deceleration_limit": None,
    "emergency_release": False,
    "lane_change_retime_tolerance": None,
    "stationary_queue_gap": None,
    "gap_speed_match": None,
    "gap_alignment": None,
    "gap_commitment": False,
    "pull_out_gap": None,
    "start_braking_prediction": False,
    "guard_braking_onset": False,
    "queue_creep_speed": None,
}
#: Algorithms a bundle part may hold, by the name stored in the manifest.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"DQN": DQN, "QuadraticQ": QuadraticQ, "TD3": TD3, "SAC": SAC}
#: The policy base class each algorithm's zip must hold.
POLICY_CLASSES: dict[str, type[BasePolicy]] = {
    "DQN": DQNPolicy,
    "QuadraticQ": QuadraticQPolicy,
    "TD3": TD3Policy,
    "SAC": SACPolicy,
}
PRETRAINED_NAME = "hrl-v0"
VERSIONED_PACKAGES = ("highway-lc-hrl", "highway-env", "gymnasium", "stable-baselines3", "torch", "numpy")


class BundleError(ValueError):
    """A bundle directory is missing a part, or a part is corrupt or inconsistent."""


class BundleVersionWarning(UserWarning):
    """A bundle was saved with package versions other than the installed ones."""


def package_versions() -> dict[str, str]:
    """Installed versions of the packages a bundle depends on (and Python's)."""
    versions = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def algorithm_name(model: BaseAlgorithm) -> str:
    """The :data:`ALGORITHMS` name of a model's class.

    :raises ValueError: for a class a bundle cannot hold.
    """
    for name, cls in ALGORITHMS.items():
        if type(model) is cls:
            return name
    raise ValueError(f"cannot bundle a {type(model).__name__}; supported: {sorted(ALGORITHMS)}")


def write_bundle(
    directory: str | Path,
    models: Sequence[BaseAlgorithm],
    env_config: Mapping[str, Any],
    metadata: Mapping[str, Any],
    optimizer_state: bool = False,
    bundle_format: str = BUNDLE_FORMAT,
    env_id: str | None = None,
    keep_budget: float | None = None,
) -> Path:
    """Write a bundle: one zip per part of the format and ``manifest.json``.

    :param directory: the bundle directory (created if missing).
    :param models: one model per part of ``FORMATS[bundle_format]``, in that order (the decision,
        car-following and gap-adjustment models of the hierarchical agent).
    :param env_config: the env config the agent acts in.
    :param metadata: free-form training record kept in the manifest.
    :param optimizer_state: keep the optimisers' moment estimates in the zips (needed only to
        resume training a part; without them each QuadraticQ part is about half the size).
    :param bundle_format: one of :data:`FORMATS`.
    :param env_id: the env the agent acts in (one of :data:`AGENT_ENV_IDS`; ``None``: not recorded,
        :data:`DEFAULT_ENV_ID`).
    :param keep_budget: the hierarchical agent's keep budget [s]
        (:class:`~highway_lc_hrl.hierarchy.agent.HierarchicalAgent`); recorded when not ``None``.
    :return: the directory.
    """
    parts = _format_parts(bundle_format)
    path = Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    files: dict[str, tuple[Path, str]] = {}
    for part, model in zip(parts, models, strict=True):
        file = path / f"{part}.zip"
        found = optimizers(model)
        saved = [optimizer.state_dict() for optimizer in found]
        if not optimizer_state:
            for optimizer in found:
                optimizer.state.clear()
        try:
            model.save(file)
        finally:
            for optimizer, state in zip(found, saved, strict=True):
                optimizer.load_state_dict(state)
        files[part] = (file, algorithm_name(model))
    return write_manifest(path, files, env_config, metadata, bundle_format, env_id, keep_budget)


def write_manifest(
    directory: str | Path,
    files: Mapping[str, tuple[Path, str]],
    env_config: Mapping[str, Any],
    metadata: Mapping[str, Any],
    bundle_format: str = BUNDLE_FORMAT,
    env_id: str | None = None,
    keep_budget: float | None = None,
) -> Path:
    """Write the ``manifest.json`` of a bundle whose part zips are already in ``directory``.

    :param directory: the bundle directory.
    :param files: part -> (its zip, inside ``directory``; the algorithm's name in :data:`ALGORITHMS`),
        for every part of the format.
    :param env_config: the env config the agent acts in.
    :param metadata: free-form training record kept in the manifest.
    :param bundle_format: one of :data:`FORMATS`.
    :param env_id: the env the agent acts in (:data:`AGENT_ENV_IDS`), or ``None`` (not recorded).
    :param keep_budget: the agent's keep budget [s] (manifest ``keep_budget``, recorded when not
        ``None``).
    :return: the directory.
    :raises BundleError: for a missing or extra part, a zip outside the directory, an unknown
        algorithm or env id, a keep budget that is not a number >= 0.
    """
    path = Path(directory)
    parts = _format_parts(bundle_format)
    if set(files) != set(parts):
        raise BundleError(f"a {bundle_format} bundle has the parts {list(parts)}, got {sorted(files)}")
    entries: dict[str, Any] = {}
    for part in parts:
        file, algorithm = files[part]
        if Path(file).resolve().parent != path.resolve():
            raise BundleError(f"part {part!r}: {str(file)!r} is not inside the bundle {str(path)!r}")
        if algorithm not in ALGORITHMS:
            raise BundleError(
                f"part {part!r}: unknown algorithm {algorithm!r}; supported: {sorted(ALGORITHMS)}"
            )
        entries[part] = {"file": Path(file).name, "algorithm": algorithm, "sha256": sha256(file)}
    manifest = {
        "format": bundle_format,
        "format_version": BUNDLE_VERSION,
        "packages": package_versions(),
        "env_config": jsonable(env_config),
        "parts": entries,
        "metadata": jsonable(metadata),
    }
    if env_id is not None:
        if env_id not in AGENT_ENV_IDS:
            raise BundleError(f"env_id {env_id!r}: an agent acts in one of {list(AGENT_ENV_IDS)}")
        manifest["env_id"] = env_id
    if keep_budget is not None:
        try:
            manifest["keep_budget"] = check_keep_budget(keep_budget)
        except (TypeError, ValueError) as exc:
            raise BundleError(str(exc)) from exc
    (path / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return path


def check_keep_budget(budget: Any) -> float | None:
    """A keep budget [s] checked: ``None`` or a finite number >= 0 (a bool is not a number here).

    :raises TypeError: for something that is neither ``None`` nor a number.
    :raises ValueError: for a negative, infinite or NaN number.
    """
    if budget is None:
        return None
    if isinstance(budget, bool) or not isinstance(budget, int | float | np.integer | np.floating):
        raise TypeError(f"keep_budget must be None or a number of seconds >= 0, got {budget!r}")
    value = float(budget)
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(f"keep_budget must be None or a finite number of seconds >= 0, got {budget!r}")
    return value


def _format_parts(bundle_format: str) -> tuple[str, ...]:
    if bundle_format not in FORMATS:
        raise BundleError(f"unknown bundle format {bundle_format!r}; known: {sorted(FORMATS)}")
    return FORMATS[bundle_format]


#: Keys :func:`amend_env_config` may change: settings of the executor (the safety layer) that act
#: on the command after the models, not what the models observe or output.
AMENDABLE_KEYS = (
    "lateral_acceleration_limit",
    "deceleration_limit",
    "lane_change_retime_tolerance",
    "stationary_queue_gap",
    "jerk_limit",
    "guard_jerk_limit",
    "emergency_release",
    "gap_speed_match",
    "gap_alignment",
    "gap_commitment",
    "pull_out_gap",
    "start_braking_prediction",
    "guard_braking_onset",
    "queue_creep_speed",
)


def amend_env_config(directory: str | Path, changes: Mapping[str, Any], reason: str) -> dict[str, Any]:
    """Change executor settings of an existing bundle's ``env_config`` (its models untouched), and
    append ``{"changes": {key: {"from", "to"}}, "reason"}`` to its metadata's
    ``env_config_amendments``, so the bundle says it runs with a setting it was not trained with.

    :param directory: the bundle.
    :param changes: key -> new value, keys among :data:`AMENDABLE_KEYS`.
    :param reason: why, with the measurement behind it (kept in the manifest).
    :return: the new manifest.
    :raises ValueError: for a key outside :data:`AMENDABLE_KEYS`, an empty reason, or a value the
        env's config validation refuses (nothing is written then).
    :raises BundleError: for a bundle that does not read.
    """
    from highway_lc_hrl.envs.config import default_config, merge_config
    from highway_lc_hrl.envs.validation import validate_config

    path = Path(directory)
    manifest = read_manifest(path)
    unknown = sorted(set(changes) - set(AMENDABLE_KEYS))
    if unknown:
        raise ValueError(
            f"amend_env_config: keys {unknown} cannot be amended; allowed: {list(AMENDABLE_KEYS)}"
        )
    if not changes:
        raise ValueError("amend_env_config: no changes given")
    if not reason.strip():
        raise ValueError("amend_env_config: a reason is required")
    current = {**LEGACY_DEFAULTS, **manifest["env_config"]}
    config = default_config()
    merge_config(config, {**current, **changes})
    validate_config(config)
    record = {
        "changes": {key: {"from": current.get(key), "to": jsonable(value)} for key, value in changes.items()},
        "reason": reason,
    }
    manifest["env_config"] = {**manifest["env_config"], **jsonable(dict(changes))}
    metadata = manifest.setdefault("metadata", {})
    metadata.setdefault("env_config_amendments", []).append(record)
    (path / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest


def amend_keep_budget(directory: str | Path, budget: float | None, reason: str) -> dict[str, Any]:
    """Set the keep budget [s] of an existing hierarchical bundle (its models untouched), and append
    ``{"keep_budget": {"from", "to"}, "reason"}`` to its metadata's ``decision_amendments``, so the
    bundle says it acts otherwise than its DQN was trained to.

    :param directory: the bundle.
    :param budget: the new budget (``None``: no budget).
    :param reason: why, with the measurement behind it (kept in the manifest).
    :return: the new manifest.
    :raises ValueError, TypeError: for an empty reason or a bad budget (nothing is written then).
    :raises BundleError: for a bundle that does not read.
    """
    path = Path(directory)
    manifest = read_manifest(path)
    value = check_keep_budget(budget)
    if not reason.strip():
        raise ValueError("amend_keep_budget: a reason is required")
    record = {"keep_budget": {"from": manifest.get("keep_budget"), "to": value}, "reason": reason}
    if value is None:
        manifest.pop("keep_budget", None)
    else:
        manifest["keep_budget"] = value
    manifest.setdefault("metadata", {}).setdefault("decision_amendments", []).append(record)
    (path / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest


def read_manifest(directory: str | Path, bundle_format: str = BUNDLE_FORMAT) -> dict[str, Any]:
    """The parsed and checked ``manifest.json`` of a bundle.

    :param directory: the bundle directory.
    :param bundle_format: the format it must have, one of :data:`FORMATS`.
    :raises BundleError: naming the missing or invalid entry.
    """
    parts = _format_parts(bundle_format)
    path = Path(directory)
    if not path.is_dir():
        raise BundleError(f"bundle directory {str(path)!r} does not exist")
    manifest_path = path / MANIFEST
    if not manifest_path.is_file():
        raise BundleError(f"bundle {str(path)!r}: {MANIFEST} is missing")
    try:
        manifest = json.loads(manifest_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BundleError(f"bundle {str(path)!r}: {MANIFEST} is not valid JSON ({exc})") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != bundle_format:
        found = manifest.get("format") if isinstance(manifest, dict) else None
        raise BundleError(
            f"bundle {str(path)!r}: {MANIFEST} is not a {bundle_format} manifest (format {found!r})"
        )
    if manifest.get("format_version") != BUNDLE_VERSION:
        raise BundleError(
            f"bundle {str(path)!r}: format_version {manifest.get('format_version')!r} is not supported "
            f"(this package reads version {BUNDLE_VERSION})"
        )
    if not isinstance(manifest.get("env_config"), dict):
        raise BundleError(
            f"bundle {str(path)!r}: the manifest's env_config must be a JSON object (the config the "
            f"agent was trained with), got {manifest.get('env_config')!r}"
        )
    env_id = manifest.get("env_id", DEFAULT_ENV_ID)
    if env_id not in AGENT_ENV_IDS:
        raise BundleError(
            f"bundle {str(path)!r}: the manifest's env_id {env_id!r} is not an env an agent acts in "
            f"({list(AGENT_ENV_IDS)})"
        )
    if "keep_budget" in manifest:
        try:
            check_keep_budget(manifest["keep_budget"])
        except (TypeError, ValueError) as exc:
            raise BundleError(f"bundle {str(path)!r}: the manifest's {exc}") from exc
    packages = manifest.get("packages")
    if packages is not None and not (
        isinstance(packages, dict) and all(isinstance(v, str) for v in packages.values())
    ):
        raise BundleError(
            f"bundle {str(path)!r}: the manifest's packages must map package names to version "
            f"strings, got {packages!r}"
        )
    entries = manifest.get("parts")
    for part in parts:
        if not isinstance(entries, dict) or not isinstance(entries.get(part), dict):
            raise BundleError(f"bundle {str(path)!r}: the manifest has no entry for part {part!r}")
        entry = entries[part]
        if not isinstance(entry.get("algorithm"), str) or entry["algorithm"] not in ALGORITHMS:
            raise BundleError(
                f"bundle {str(path)!r}: part {part!r} has unknown algorithm {entry.get('algorithm')!r}; "
                f"supported: {sorted(ALGORITHMS)}"
            )
        file = entry.get("file")
        if (
            not isinstance(file, str)
            or file in ("", ".", "..")
            or Path(file).name != file
            or "\\" in file
            or Path(file).is_absolute()
        ):
            raise BundleError(
                f"bundle {str(path)!r}: part {part!r} file {file!r} must be a bare file name inside "
                "the bundle directory (no directories, '..' or absolute paths)"
            )
        if not isinstance(entry.get("sha256"), str):
            raise BundleError(
                f"bundle {str(path)!r}: part {part!r} has no sha256 string, got {entry.get('sha256')!r}"
            )
    return manifest


def bundle_sha256(directory: str | Path, bundle_format: str = BUNDLE_FORMAT) -> str:
    """Hex SHA-256 of a bundle: its ``manifest.json`` and its part files in the manifest's order,
    each under its file name (:func:`~highway_lc_hrl.files.sha256_of_files`). Other files in the
    directory (a training run's ``logs/``, checkpoints) do not count, so a clone of a bundle whose
    logs git ignores has the same checksum; editing the manifest or any part changes it.

    :param directory: the bundle directory.
    :param bundle_format: its format, one of :data:`FORMATS`.
    :raises BundleError: for an invalid manifest or a missing, outside or corrupt part
        (:func:`read_manifest`, :func:`part_file`).
    """
    path = Path(directory)
    manifest = read_manifest(path, bundle_format)
    files = [(MANIFEST, path / MANIFEST)]
    files += [(entry["file"], part_file(path, manifest, part)) for part, entry in manifest["parts"].items()]
    return sha256_of_files(files)


def part_file(directory: str | Path, manifest: Mapping[str, Any], part: str) -> Path:
    """The checked file of one part of a bundle whose manifest :func:`read_manifest` checked.

    :param directory: the bundle directory.
    :param manifest: its checked manifest.
    :param part: one of the parts of the manifest's format.
    :raises BundleError: for a missing file, one that resolves outside the bundle, or a SHA-256
        mismatch.
    """
    path = Path(directory)
    file = path / manifest["parts"][part]["file"]
    if not file.is_file():
        raise BundleError(f"bundle {str(path)!r}: part {part!r} ({file.name}) is missing")
    if file.resolve().parent != path.resolve():
        raise BundleError(
            f"bundle {str(path)!r}: part {part!r} ({file.name}) resolves outside the bundle "
            f"directory, to {str(file.resolve())!r}"
        )
    if sha256(file) != manifest["parts"][part]["sha256"]:
        raise BundleError(f"bundle {str(path)!r}: part {part!r} ({file.name}) is corrupt (SHA-256 mismatch)")
    return file


def load_parts(
    directory: str | Path, manifest: Mapping[str, Any], device: str = "cpu"
) -> list[BaseAlgorithm]:
    """The models of a bundle whose manifest :func:`read_manifest` checked, in the order of its
    format's parts (:data:`FORMATS`).

    :param directory: the bundle directory.
    :param manifest: its checked manifest.
    :param device: torch device for the models.
    :raises BundleError: for a missing file, one outside the bundle, a SHA-256 mismatch, a zip the
        declared algorithm cannot load or whose policy is not that algorithm's.
    """
    path = Path(directory)
    models = []
    for part in _format_parts(manifest["format"]):
        file = part_file(path, manifest, part)
        name = manifest["parts"][part]["algorithm"]
        models.append(
            load_model(file, name, f"bundle {str(path)!r}: part {part!r} ({file.name})", device=device)
        )
    return models


def load_model(file: str | Path, algorithm: str, what: str, device: str = "cpu") -> BaseAlgorithm:
    """One SB3 zip loaded as ``algorithm`` (a key of :data:`ALGORITHMS`), its policy class checked.

    :param file: the zip.
    :param algorithm: the algorithm it must hold.
    :param what: how the error messages name it (``"bundle 'b': part 'decision' (decision.zip)"``).
    :param device: torch device for the model.
    :raises BundleError: when the zip cannot be loaded as ``algorithm`` or its policy is not that
        algorithm's (the message names both).
    """
    try:
        model = ALGORITHMS[algorithm].load(file, device=device)
    except Exception as exc:  # SB3, zipfile, pickle and torch raise many types on a bad zip
        raise BundleError(f"{what} cannot be loaded as {algorithm}: {type(exc).__name__}: {exc}") from exc
    if not isinstance(model.policy, POLICY_CLASSES[algorithm]):
        raise BundleError(
            f"{what} is declared {algorithm} but holds a {type(model.policy).__name__}, "
            f"not a {POLICY_CLASSES[algorithm].__name__}"
        )
    return model


def release_series(version: str) -> str:
    """``major.minor`` of a version string (the whole string when it has no such prefix)."""
    parts = version.split("+")[0].split(".")
    return ".".join(parts[:2]) if len(parts) >= 2 else version


def warn_on_version_mismatch(path: Path, recorded: Mapping[str, str] | None) -> None:
    """Warn (:class:`BundleVersionWarning`) when a bundle's recorded package versions differ from ours.

    Only the release series counts (major.minor: ``1.12.1`` and ``1.12.2`` agree, ``2.13.0+cpu`` and
    ``2.13.0`` too); patch releases do not change the saved formats or the models' behaviour.

    :param path: the bundle directory (named in the warning).
    :param recorded: the manifest's ``packages`` (None: saved without versions; no warning).
    """
    if not recorded:
        return
    installed = package_versions()
    differing = {
        name: (recorded[name], installed[name])
        for name in sorted(recorded)
        if name in installed and release_series(recorded[name]) != release_series(installed[name])
    }
    if differing:
        listed = ", ".join(f"{name} {saved} (installed {now})" for name, (saved, now) in differing.items())
        warnings.warn(
            f"bundle {str(path)!r} was saved with other package versions: {listed}; "
            "it may load or act differently",
            BundleVersionWarning,
            stacklevel=3,
        )


def optimizers(model: BaseAlgorithm) -> list[th.optim.Optimizer]:
    """Every optimiser of an SB3 model (DQN/QuadraticQ: the policy's; TD3/SAC: actor and critic)."""
    found: list[th.optim.Optimizer] = []
    for owner in (model.policy, getattr(model, "actor", None), getattr(model, "critic", None)):
        optimizer = getattr(owner, "optimizer", None) if owner is not None else None
        if isinstance(optimizer, th.optim.Optimizer) and all(optimizer is not o for o in found):
            found.append(optimizer)
    return found


def jsonable(value: Any) -> Any:
    """A JSON-serialisable copy (tuples to lists, numpy scalars to Python)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, th.Tensor):
        return value.tolist()
    return value
