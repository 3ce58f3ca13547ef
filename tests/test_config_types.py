"""The typed view of the config (envs/config_types.py) agrees with the config table, key for key,
and every valid config holds what the view says."""

from __future__ import annotations

import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

import gymnasium as gym
import pytest

import highway_lc_hrl  # noqa: F401  (registers the envs)
from highway_lc_hrl.envs.config import (
    BOUNDS,
    default_config,
    flat_lane_change_config,
    merge_config,
)
from highway_lc_hrl.envs.config_types import FlatLaneChangeConfig, HighwayLaneChangeConfig, LaneChangeConfig
from highway_lc_hrl.envs.highway import highway_config
from highway_lc_hrl.envs.scenarios import SCENARIOS, scenario_config
from highway_lc_hrl.envs.validation import validate_config


def conforms(value: Any, tp: Any) -> bool:
    """Whether ``value`` is of the (typing) type ``tp``, as far as the view's types go."""
    origin, args = get_origin(tp), get_args(tp)
    if tp is Any:
        return True
    if tp is type(None):
        return value is None
    if origin in (Union, types.UnionType):
        return any(conforms(value, a) for a in args)
    if origin is Literal:
        return value in args
    if tp is bool:
        return isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if tp is str:
        return isinstance(value, str)
    if typing.is_typeddict(tp):
        hints = get_type_hints(tp)
        return (
            isinstance(value, dict)
            and set(value) == set(hints)
            and all(conforms(value[k], t) for k, t in hints.items())
        )
    if origin is Sequence:
        return isinstance(value, list | tuple) and all(conforms(v, args[0]) for v in value)
    if origin is Mapping:
        return isinstance(value, Mapping) and all(
            conforms(k, args[0]) and conforms(v, args[1]) for k, v in value.items()
        )
    raise TypeError(f"the checker does not know {tp!r}")


def test_the_view_has_every_key_of_the_table_and_no_other() -> None:
    assert set(get_type_hints(LaneChangeConfig)) == set(default_config())
    assert set(get_type_hints(FlatLaneChangeConfig)) == set(flat_lane_change_config())
    assert set(get_type_hints(HighwayLaneChangeConfig)) == set(highway_config())
    # every bounded top-level key is in the view
    assert {k for k in BOUNDS if "." not in k} <= set(get_type_hints(LaneChangeConfig))


def test_the_defaults_conform() -> None:
    assert conforms(default_config(), LaneChangeConfig)
    assert conforms(flat_lane_change_config(), FlatLaneChangeConfig)
    assert conforms(highway_config(), HighwayLaneChangeConfig)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_config_conforms(name: str) -> None:
    config = default_config()
    merge_config(config, scenario_config(name))
    validate_config(config)
    assert conforms(config, LaneChangeConfig)


def test_a_made_env_config_conforms_and_the_checker_can_fail() -> None:
    env = gym.make("highway_lc_hrl:lane-change-v0", config={"jerk_limit": None, "duration": 20})
    config = env.unwrapped.config  # type: ignore[attr-defined]
    assert conforms(config, LaneChangeConfig)
    assert not conforms({**config, "duration": "20"}, LaneChangeConfig)
    assert not conforms({**config, "decision_space": "binary"}, LaneChangeConfig)
    assert not conforms({**config, "rss": {"response_time": 0.5}}, LaneChangeConfig)
    missing = dict(config)
    del missing["gamma"]
    assert not conforms(missing, LaneChangeConfig)
    env.close()
