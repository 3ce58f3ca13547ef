"""Bad configuration gets a clear ValueError naming the key (highway-env would accept it silently)."""

from __future__ import annotations

import gymnasium as gym
import pytest

import highway_lc_hrl  # noqa: F401
from highway_lc_hrl.envs import CarFollowingEnv, default_config
from highway_lc_hrl.envs.config import TYPICAL_INITIAL_CONDITION


def test_unknown_key_is_named() -> None:
    with pytest.raises(ValueError, match="unknown config key 'lanes'"):
        CarFollowingEnv(config={"lanes": 3})


def test_unknown_key_through_gym_make() -> None:
    with pytest.raises(ValueError, match="unknown config key 'vehicle_count'"):
        gym.make("highway_lc_hrl:car-following-v0", config={"vehicle_count": 3})


def test_unknown_observation_key_is_named() -> None:
    with pytest.raises(ValueError, match=r"observation\.features"):
        CarFollowingEnv(config={"observation": {"features": ["x"]}})


def test_observation_dict_is_merged_key_by_key() -> None:
    env = CarFollowingEnv(config={"observation": {"normalize": False}})
    assert env.config["observation"]["normalize"] is False
    assert (
        env.config["observation"]["perception_distance"]
        == default_config()["observation"]["perception_distance"]
    )


@pytest.mark.parametrize(
    ("update", "key"),
    [
        ({"lane_width": 0.0}, "lane_width"),
        ({"lane_width": -3.75}, "lane_width"),
        ({"initial_speed_range": [30.0, 20.0]}, "initial_speed_range"),
        ({"initial_speed_range": [0.0, 20.0]}, "initial_speed_range"),
        ({"lanes_count": 1}, "lanes_count"),
        ({"simulation_frequency": 0}, "simulation_frequency"),
        ({"policy_frequency": -10}, "policy_frequency"),
        ({"simulation_frequency": 15, "policy_frequency": 10}, "simulation_frequency"),
        ({"duration": 1.05}, "duration"),
        ({"duration": 0.0}, "duration"),
        ({"ego_lane": 1, "target_lane": 1}, "target_lane"),
        ({"lanes_count": 3, "ego_lane": 2, "target_lane": 0}, "target_lane"),
        ({"ego_lane": 5}, "ego_lane"),
        ({"speed_limit": 30.0}, "initial_speed_range"),
        ({"entry_delay_range": [0.0, 7.0]}, "entry_delay_range"),
        ({"gap_length_range": [90.0, 20.0]}, "gap_length_range"),
        ({"acceleration_range": [0.5, 3.0]}, "acceleration_range"),
        ({"acceleration_range": [-3.0]}, "acceleration_range"),
        ({"vehicles_count": 2}, "vehicles_count"),
        ({"vehicles_count": 5.5}, "vehicles_count"),
        ({"decision_period": 0}, "decision_period"),
        ({"car_following_reward_weights": [0.1]}, "car_following_reward_weights"),
        ({"decision_reward_weights": [0.1, 0.1, -0.1, 0.1]}, "decision_reward_weights"),
        ({"gamma": 1.5}, "gamma"),
        ({"reaction_time": float("nan")}, "reaction_time"),
        ({"braking_deceleration": 0.0}, "braking_deceleration"),
        ({"lane_change_duration": -4.0}, "lane_change_duration"),
        ({"fast_simulation": "yes"}, "fast_simulation"),
        ({"initial_condition": {"ego_sped": 10.0}}, "initial_condition.ego_sped"),
        ({"initial_condition": {"ego_speed": -10.0}}, "initial_condition.ego_speed"),
        ({"initial_condition": {"leader_distance": 50.0, "entry_delay": 1.0}}, "initial_condition"),
        ({"observation": {"perception_distance": 0}}, "observation.perception_distance"),
        ({"action": {"type": "ContinuousAction", "lateral": True}}, "action"),
        ({"other_vehicles_type": "highway_env.vehicle.kinematics.Vehicle"}, "other_vehicles_type"),
    ],
)
def test_out_of_range_values_are_named(update: dict, key: str) -> None:
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        CarFollowingEnv(config=update)


def test_bad_value_through_reset_options_is_rejected_and_config_unchanged() -> None:
    env = CarFollowingEnv()
    before = dict(env.config)
    with pytest.raises(ValueError, match="lane_width"):
        env.reset(options={"config": {"lane_width": -1.0}})
    assert env.config == before


def test_configure_applies_at_next_reset() -> None:
    env = CarFollowingEnv()
    env.configure({"lanes_count": 3, "ego_lane": 2, "target_lane": 1})
    env.reset(seed=0)
    assert len(env.road.network.graph["0"]["1"]) == 3
    assert env.vehicle.lane_index[2] == 2


def test_typical_initial_condition_preset() -> None:
    env = CarFollowingEnv(config=dict(TYPICAL_INITIAL_CONDITION))
    env.reset(seed=0)
    assert env.vehicle.speed == pytest.approx(17.0)
    assert env.leader.speed == pytest.approx(35.5)
    assert env.leader.position[0] - env.vehicle.position[0] == pytest.approx(68.0)
