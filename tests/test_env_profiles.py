"""Traffic profiles of the training envs (train/env_profiles.py): draws, seeds, no leaks, errors."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import pytest

import highway_lc_hrl  # noqa: F401  (registers the envs)
from train.env_profiles import EnvProfiles
from train.presets import check_env_profiles

DENSE = {"vehicles_count": 16, "traffic_headway_range": [0.8, 1.6], "gap_length_range": [20.0, 50.0]}
PROFILES: list[dict[str, Any]] = [{"weight": 3.0, "env": {}}, {"weight": 1.0, "env": DENSE}]


def _env(profiles: list[dict[str, Any]] = PROFILES, env_id: str = "lane-change-v0") -> EnvProfiles:
    return EnvProfiles(gym.make(f"highway_lc_hrl:{env_id}"), profiles)


def _draws(env: EnvProfiles, seed: int, n: int) -> list[int]:
    draws = [env.reset(seed=seed)[1]["env_profile"]]
    draws += [env.reset()[1]["env_profile"] for _ in range(n - 1)]
    return draws


def test_profiles_are_drawn_by_weight_and_each_episode_runs_under_its_own() -> None:
    env = _env()
    defaults = env.unwrapped.default_config()
    counts = [0, 0]
    for i in range(200):
        _, info = env.reset(seed=i) if i == 0 else env.reset()
        config = env.unwrapped.config
        counts[info["env_profile"]] += 1
        if info["env_profile"] == 1:
            assert config["vehicles_count"] == 16 and list(config["gap_length_range"]) == [20.0, 50.0]
            assert len(env.unwrapped.road.vehicles) == 17  # the ego and 16 others
        else:  # the keys the dense profile set are back at the env's values: nothing leaks
            assert config["vehicles_count"] == defaults["vehicles_count"]
            assert list(config["traffic_headway_range"]) == list(defaults["traffic_headway_range"])
            assert list(config["gap_length_range"]) == list(defaults["gap_length_range"])
    # weights 3 : 1 -> 75 % of the episodes under the first profile (binomial sd ~3 % over 200)
    assert 0.65 <= counts[0] / 200 <= 0.85 and counts[1] > 0


def test_the_same_seed_gives_the_same_profiles_and_episodes() -> None:
    a, b = _env(), _env()
    assert _draws(a, 7, 12) == _draws(b, 7, 12)
    assert _draws(a, 7, 12) != _draws(b, 8, 12)
    obs_a, _ = a.reset(seed=3)
    obs_b, _ = b.reset(seed=3)
    assert (obs_a == obs_b).all() and a.profile == b.profile


def test_the_decision_env_takes_profiles_through_its_inner_env() -> None:
    env = _env([{"weight": 1.0, "env": DENSE}], env_id="lane-change-decision-v0")
    env.reset(seed=0)
    assert env.unwrapped.config["vehicles_count"] == 16
    obs, reward, *_ = env.step(0)
    assert obs.shape == env.observation_space.shape and isinstance(float(reward), float)


def test_a_reset_config_applies_over_the_profile() -> None:
    env = _env([{"weight": 1.0, "env": DENSE}])
    env.reset(seed=0, options={"config": {"vehicles_count": 5}})
    assert env.unwrapped.config["vehicles_count"] == 5
    assert list(env.unwrapped.config["gap_length_range"]) == [20.0, 50.0]
    env.reset()  # the option was for that reset only: the profile again
    assert env.unwrapped.config["vehicles_count"] == 16


@pytest.mark.parametrize(
    ("profiles", "match"),
    [
        ([], "non-empty list"),
        ({"weight": 1.0, "env": {}}, "non-empty list"),
        ([{"weight": 1.0}], r"env_profiles\[0\] must be a mapping with exactly the keys"),
        ([{"weight": 0.0, "env": {}}], r"env_profiles\[0\].weight must be a finite number > 0"),
        ([{"weight": True, "env": {}}], r"env_profiles\[0\].weight"),
        ([{"weight": 1.0, "env": []}], r"env_profiles\[0\].env must be a mapping"),
    ],
)
def test_malformed_profiles_are_refused_by_name(profiles: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        check_env_profiles("here", profiles)
    with pytest.raises(ValueError, match=match):
        _env(profiles)


def test_a_profile_the_env_rejects_is_refused_before_any_episode() -> None:
    with pytest.raises(ValueError, match=r"env_profiles\[1\]: config 'vehicles_count' must be in \[3, 500\]"):
        _env([{"weight": 1.0, "env": {}}, {"weight": 1.0, "env": {"vehicles_count": 1}}])
    with pytest.raises(ValueError, match=r"env_profiles\[0\]: unknown config key 'traffic_jam'"):
        _env([{"weight": 1.0, "env": {"traffic_jam": True}}])
    with pytest.raises(ValueError, match="needs a highway_lc_hrl lane-change env"):
        EnvProfiles(gym.make("CartPole-v1"), PROFILES)
