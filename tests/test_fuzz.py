"""Property-based fuzzing (hypothesis) of actions and bundle manifests (issue 12, item 8).

Bounded to a few seconds: a fixed number of examples, no deadline (the machine is shared), the
database off so that runs do not depend on earlier ones. Configs are fuzzed elsewhere.

- **Actions**: any object given to ``step`` of ``car-following-v0``, ``lane-change-v0`` or
  ``lane-change-decision-v0`` either is accepted (the observation is finite and in
  ``observation_space``, the reward finite) or raises ``ValueError``/``TypeError`` without the env
  advancing a control step.
- **Bundle manifests**: any edit of a valid ``manifest.json`` (a value replaced by arbitrary JSON,
  a key removed, the file replaced by arbitrary JSON or bytes) either loads or raises
  ``BundleError``: nothing else.
"""

from __future__ import annotations

import copy
import json
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import highway_lc_hrl  # noqa: F401  (registers the envs)
from highway_lc_hrl.hierarchy import HierarchicalAgent, LaneChangeDecisionEnv
from highway_lc_hrl.hierarchy.bundle import BundleError

FUZZ = settings(
    max_examples=60,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

# ------------------------------------------------------------------------------------------ actions

_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.floats(-6.0, 6.0)
_SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.integers(-2, 3)
    | _FLOATS
    | st.text(max_size=4)
    | st.binary(max_size=4)
    | st.complex_numbers(allow_nan=True)
)
_ARRAYS = st.builds(
    lambda values, dtype, shape: np.array(values, dtype=dtype).reshape(shape) if shape else np.array(values),
    st.lists(st.floats(-6.0, 6.0) | st.sampled_from([np.nan, np.inf, -np.inf, 1e30]), min_size=1, max_size=1),
    st.sampled_from([np.float32, np.float64, np.int64, np.int8, np.bool_, np.complex64, object]),
    st.sampled_from([(), (1,), (1, 1)]),
) | st.builds(np.zeros, st.sampled_from([(0,), (2,), (1, 2), (3, 1)]))
_VALUES = st.recursive(
    _SCALARS | _ARRAYS,
    lambda inner: (
        st.lists(inner, max_size=3) | st.tuples(inner) | st.dictionaries(st.text(max_size=3), inner)
    ),
    max_leaves=4,
)
_ACTION_DICTS = st.fixed_dictionaries({"decision": _VALUES, "acceleration": _VALUES}) | st.dictionaries(
    st.sampled_from(["decision", "acceleration", "steering", ""]), _VALUES, max_size=3
)
ACTIONS = _VALUES | _ACTION_DICTS


def _valid_action(env_id: str) -> Any:
    acceleration = np.array([0.2], dtype=np.float32)
    return {
        "car-following-v0": acceleration,
        "lane-change-v0": {"decision": 0, "acceleration": acceleration},
        "lane-change-decision-v0": 0,
    }[env_id]


def _control_steps(env: gym.Env) -> int:
    return int(env.unwrapped.control_steps)


class _Reusable:
    """One env per id, reset when an episode ends (hypothesis calls the test many times)."""

    def __init__(self, env_id: str) -> None:
        config = {"duration": 5.0, "decision_period": 2}
        if env_id == "lane-change-decision-v0":
            self.env: gym.Env = LaneChangeDecisionEnv(config=config)
        else:
            self.env = gym.make(f"highway_lc_hrl:{env_id}", config=config)
        self.seed = 0
        self.env.reset(seed=self.seed)

    def reset(self) -> None:
        self.seed += 1
        self.env.reset(seed=self.seed)


@pytest.fixture(scope="module")
def envs() -> Iterator[dict[str, _Reusable]]:
    made = {
        name: _Reusable(name) for name in ("car-following-v0", "lane-change-v0", "lane-change-decision-v0")
    }
    yield made
    for reusable in made.values():
        reusable.env.close()


@FUZZ
@given(
    env_id=st.sampled_from(["car-following-v0", "lane-change-v0", "lane-change-decision-v0"]), action=ACTIONS
)
def test_any_action_is_accepted_cleanly_or_refused_with_a_named_error(
    envs: dict[str, _Reusable], env_id: str, action: Any
) -> None:
    reusable = envs[env_id]
    env = reusable.env
    before = _control_steps(env)
    try:
        obs, reward, terminated, truncated, _ = env.step(action)
    except (ValueError, TypeError) as exc:
        assert str(exc), "the error must say what is wrong"
        assert _control_steps(env) == before, "a refused action must not advance the env"
        obs, reward, terminated, truncated, _ = env.step(_valid_action(env_id))  # still usable
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs), obs
    assert np.isfinite(float(reward))
    if terminated or truncated:
        reusable.reset()


# ------------------------------------------------------------------------------------------ bundles


@pytest.fixture(scope="module")
def bundle() -> Iterator[Path]:
    """A valid bundle of untrained tiny models (no learning: construction only)."""
    from stable_baselines3 import DQN

    from highway_lc_hrl import QuadraticQ

    th.set_num_threads(1)
    root = Path(tempfile.mkdtemp(prefix="fuzz-bundle-"))
    cf_env = gym.make("highway_lc_hrl:car-following-v0")
    small = {"net_arch": {"a": [4], "b": [4], "c": [4]}}
    module = QuadraticQ("MlpPolicy", cf_env, seed=0, policy_kwargs=small)
    decision = DQN("MlpPolicy", LaneChangeDecisionEnv(), seed=0, policy_kwargs={"net_arch": [4]})
    HierarchicalAgent(decision, module, module).save(root / "bundle")
    yield root / "bundle"
    shutil.rmtree(root, ignore_errors=True)


_JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**64), 2**64)
    | st.floats(allow_nan=False)
    | st.text(max_size=8)
    | st.sampled_from(["DQN", "QuadraticQ", "TD3", "SAC", "../decision.zip", "/etc/passwd", "", ".."]),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=6,
)


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:  # type: ignore[type-arg]
    """Every key path of a JSON document (not inside env_config: configs are fuzzed elsewhere)."""
    found = [prefix]
    if isinstance(value, dict) and prefix != ("env_config",):
        for key, child in value.items():
            found += _paths(child, (*prefix, key))
    return found


_EDITS = st.one_of(
    st.tuples(st.just("replace"), st.integers(0, 10_000), _JSON),
    st.tuples(st.just("delete"), st.integers(0, 10_000), st.none()),
    st.tuples(st.just("swap-algorithms"), st.integers(0, 10_000), st.none()),
    st.tuples(st.just("document"), st.just(0), _JSON),
    st.tuples(st.just("bytes"), st.just(0), st.binary(max_size=32)),
)


def _apply(manifest: dict, kind: str, where: int, value: Any) -> bytes:  # type: ignore[type-arg]
    if kind == "document":
        return json.dumps(value).encode()
    if kind == "bytes":
        return bytes(value)
    edited = copy.deepcopy(manifest)
    if kind == "swap-algorithms":
        names = ["DQN", "QuadraticQ", "TD3", "SAC"]
        parts = edited.get("parts")
        for k, part in enumerate(("decision", "car_following", "gap_adjustment")):
            if isinstance(parts, dict) and isinstance(parts.get(part), dict):
                parts[part]["algorithm"] = names[(where + k) % len(names)]
        return json.dumps(edited).encode()
    paths = [p for p in _paths(edited) if p]
    if not paths:  # an empty document: nothing to replace or delete
        return json.dumps(edited).encode()
    path = paths[where % len(paths)]
    parent = edited
    for key in path[:-1]:
        parent = parent[key]
    if kind == "delete":
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return json.dumps(edited).encode()


@FUZZ
@given(edits=st.lists(_EDITS, min_size=1, max_size=3))
def test_any_manifest_edit_loads_or_raises_bundle_error(bundle: Path, edits: list, tmp_path: Path) -> None:  # type: ignore[type-arg]
    original = (bundle / "manifest.json").read_bytes()
    target = Path(tempfile.mkdtemp(dir=tmp_path)) / "bundle"
    shutil.copytree(bundle, target)
    content = original
    for kind, where, value in edits:
        try:
            manifest = json.loads(content)
        except ValueError:
            break  # already not JSON: keep it as it is
        if not isinstance(manifest, dict):
            break
        content = _apply(manifest, kind, where, value)
    (target / "manifest.json").write_bytes(content)
    try:
        agent = HierarchicalAgent.load(target)
    except BundleError as exc:
        assert str(target) in str(exc)
        return
    # Loaded: then it is a working agent.
    action, _ = agent.predict(np.zeros(agent.observation_shape, dtype=np.float32))
    assert 0 <= action["decision"] < agent.decision_model.action_space.n  # type: ignore[attr-defined]
    assert np.isfinite(action["acceleration"]).all()
