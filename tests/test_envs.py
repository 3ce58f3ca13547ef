"""The four registered envs: contract checks, determinism, episode ends, actions, the decision macro step."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import highway_lc_hrl
from highway_lc_hrl.envs import LaneChangeBaseEnv, LaneChangeEnv
from highway_lc_hrl.hierarchy import LaneChangeDecisionEnv

IDS = list(highway_lc_hrl.ENV_IDS)
INFO_KEYS = {"crashed", "lane_index", "lane_change_started", "lane_change_completed", "speed", "rewards"}


def _action(env: gym.Env, i: int) -> object:
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        return int(i >= 3)
    if isinstance(space, gym.spaces.Dict):
        return {"decision": int(i >= 3), "acceleration": np.array([np.sin(0.2 * i)], dtype=np.float32)}
    return np.array([np.sin(0.2 * i)], dtype=np.float32)


def _raw_env(env_id: str) -> gym.Env:
    """The env without gym.make's checker wrappers (the decision env is itself a wrapper)."""
    env = gym.make(f"highway_lc_hrl:{env_id}")
    while not isinstance(env, (LaneChangeDecisionEnv, highway_lc_hrl.envs.LaneChangeBaseEnv)):
        env = env.env
    return env


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id: str) -> None:
    env = _raw_env(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)
        # The acceleration is in m/s^2 by design (the issue asks for physical units), not [-1, 1].
        warnings.filterwarnings("ignore", message=".*symmetric and normalized space.*")
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version.*")
        gym_check_env(env, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id: str) -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*symmetric and normalized Box action space.*")
        # lane-change-v0's Dict action is for evaluation (both layers at once), not for SB3 learners.
        warnings.filterwarnings("ignore", message=".*action space is not based off a numpy array.*")
        sb3_check_env(_raw_env(env_id), warn=True)


def _rollout(env_id: str, seed: int, steps: int = 30) -> tuple[list, list, list]:
    env = gym.make(f"highway_lc_hrl:{env_id}")
    obs, _ = env.reset(seed=seed)
    observations, rewards, flags = [obs], [], []
    for i in range(steps):
        obs, reward, terminated, truncated, info = env.step(_action(env, i))
        assert INFO_KEYS <= set(info)
        observations.append(obs)
        rewards.append(reward)
        flags.append((terminated, truncated))
        if terminated or truncated:
            break
    return observations, rewards, flags


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_episode(env_id: str) -> None:
    a = _rollout(env_id, 7)
    b = _rollout(env_id, 7)
    np.testing.assert_array_equal(np.array(a[0]), np.array(b[0]))
    assert a[1] == b[1] and a[2] == b[2]
    c = _rollout(env_id, 8)
    assert not np.array_equal(np.array(a[0][0]), np.array(c[0][0]))


@pytest.mark.parametrize("env_id", IDS)
def test_info_at_reset(env_id: str) -> None:
    _, info = gym.make(f"highway_lc_hrl:{env_id}").reset(seed=0)
    assert INFO_KEYS <= set(info)
    assert info["crashed"] is False and info["lane_change_started"] is False


def test_crash_terminates() -> None:
    env = gym.make(
        "highway_lc_hrl:car-following-v0",
        config={
            "initial_condition": {"ego_speed": 37.0, "leader_speed": 21.0, "leader_distance": 40.0},
            "safety_guard": None,
        },
    )
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(np.array([5.0], dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["crashed"]


def test_end_of_segment_terminates() -> None:
    env = gym.make("highway_lc_hrl:car-following-v0", config={"segment_length": 30.0, "duration": 60.0})
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(np.array([0.0], dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["reached_end"] and not info["crashed"]


def test_time_limit_truncates_after_exactly_duration_steps() -> None:
    # 10 Hz, 1.2 s: 12 steps (highway-env's float time accumulation would give 13).
    env = gym.make("highway_lc_hrl:car-following-v0", config={"duration": 1.2})
    env.reset(seed=0)
    flags = [env.step(np.array([0.0], dtype=np.float32))[2:4] for _ in range(12)]
    assert flags[-1] == (False, True)
    assert all(f == (False, False) for f in flags[:-1])


def test_simulation_frequency_is_configurable() -> None:
    env = gym.make("highway_lc_hrl:car-following-v0", config={"simulation_frequency": 30})
    env.reset(seed=0)
    env.step(np.array([0.0], dtype=np.float32))
    assert env.unwrapped.steps == 3  # simulation frames per control step


def test_frame_callbacks_run_after_every_frame_in_order_until_removed() -> None:
    env = gym.make("highway_lc_hrl:car-following-v0", config={"simulation_frequency": 30})
    base = env.unwrapped
    assert isinstance(base, LaneChangeBaseEnv)
    seen: list[tuple[str, int, float]] = []
    first = base.add_frame_callback(lambda e: seen.append(("first", e.steps, e.vehicle.time)))
    second = base.add_frame_callback(lambda e: seen.append(("second", e.steps, e.vehicle.time)))
    env.reset(seed=0)  # registered callbacks stay across resets; a reset simulates no frame
    assert seen == []
    env.step(np.array([0.0], dtype=np.float32))
    # After each of the 3 frames, with the frame counted and the ego moved by it.
    assert [(name, steps) for name, steps, _ in seen] == [
        (name, steps) for steps in (1, 2, 3) for name in ("first", "second")
    ]
    np.testing.assert_allclose([t for _, _, t in seen[::2]], [1 / 30, 2 / 30, 3 / 30])
    base.remove_frame_callback(first)
    seen.clear()
    env.step(np.array([0.0], dtype=np.float32))
    assert [(name, steps) for name, steps, _ in seen] == [("second", 4), ("second", 5), ("second", 6)]
    base.remove_frame_callback(second)
    with pytest.raises(KeyError, match="no frame callback"):
        base.remove_frame_callback(second)


@pytest.mark.parametrize(
    ("env_id", "action", "match"),
    [
        ("car-following-v0", np.array([0.0, 1.0], dtype=np.float32), "shape"),
        ("car-following-v0", np.array([7.5], dtype=np.float32), "outside acceleration_range"),
        ("car-following-v0", np.array([np.nan], dtype=np.float32), "finite"),
        ("car-following-v0", "FASTER", "numeric"),
        ("gap-adjustment-v0", np.array([[1.0]], dtype=np.float32), "shape"),
        ("lane-change-decision-v0", 4, "0 \\(keep the lane\\), 1 \\(the gap behind\\)"),
        ("lane-change-decision-v0", 0.5, "integer"),
        ("lane-change-v0", {"decision": 1}, "keys"),
        ("lane-change-v0", {"decision": 1, "acceleration": np.array([-9.0])}, "acceleration"),
    ],
)
def test_bad_actions_raise(env_id: str, action: object, match: str) -> None:
    env = _raw_env(env_id)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_action_bounds_from_config() -> None:
    env = gym.make(
        "highway_lc_hrl:car-following-v0",
        config={"acceleration_range": [-3.0, 2.0], "safety_guard": None, "rss": None, "jerk_limit": None},
    )
    assert env.action_space.low[0] == -3.0 and env.action_space.high[0] == 2.0
    env.reset(seed=0)
    env.step(np.array([2.0], dtype=np.float32))
    assert env.unwrapped.vehicle.acceleration_command == 2.0
    with pytest.raises(ValueError):
        env.step(np.array([2.5], dtype=np.float32))


def test_decision_macro_step_discounts_and_sums() -> None:
    env = LaneChangeDecisionEnv(config={"decision_period": 5, "gamma": 0.9})
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(0)
    assert info["macro_steps"] == 5 and not (terminated or truncated)
    assert info["discount"] == pytest.approx(0.9**5)
    assert reward == pytest.approx(sum(0.9**i * r for i, r in enumerate(info["step_rewards"])))
    assert env.unwrapped.control_steps == 5


def test_decision_macro_step_stops_early_with_true_k() -> None:
    env = LaneChangeDecisionEnv(config={"decision_period": 10, "gamma": 0.9, "duration": 1.3})
    env.reset(seed=0)
    env.step(0)
    _, _, terminated, truncated, info = env.step(0)
    assert truncated and not terminated
    assert info["macro_steps"] == 3
    assert info["discount"] == pytest.approx(0.9**3)


def test_decision_env_uses_the_given_longitudinal_policies() -> None:
    seen: list[str] = []

    def follow(obs: np.ndarray) -> float:
        seen.append("follow")
        return -0.5

    def adjust(obs: np.ndarray) -> float:
        seen.append("adjust")
        return 0.25

    env = LaneChangeDecisionEnv(car_following_policy=follow, gap_adjustment_policy=adjust)
    env.reset(seed=0)
    env.step(0)
    assert env.unwrapped.vehicle.acceleration_command == -0.5 and set(seen) == {"follow"}
    seen.clear()
    env.step(1)
    assert env.unwrapped.vehicle.acceleration_command == 0.25 and "adjust" in seen


def test_decision_env_rejects_bad_policy_output_and_non_callables() -> None:
    env = LaneChangeDecisionEnv(car_following_policy=lambda obs: 99.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="acceleration_range"):
        env.step(0)
    with pytest.raises(ValueError, match="callable"):
        LaneChangeDecisionEnv(gap_adjustment_policy=3.0)  # type: ignore[arg-type]


def test_lane_change_runs_to_completion_on_a_free_gap() -> None:
    env = LaneChangeEnv(
        config={
            "vehicles_count": 3,
            "initial_condition": {
                "ego_speed": 25.0,
                "leader_speed": 25.0,
                "leader_distance": 150.0,
                "target_leader_speed": 25.0,
                "target_follower_speed": 25.0,
                "gap_length": 120.0,
                "gap_offset": 0.0,
            },
        }
    )
    env.reset(seed=0)
    started_at = completed_at = None
    for i in range(120):
        _, _, terminated, _, info = env.step(
            {"decision": 2, "acceleration": np.array([0.0], dtype=np.float32)}  # the gap beside
        )
        if info["lane_change_started"] and started_at is None:
            started_at = i
        if terminated:
            completed_at = i
            break
    assert started_at == 0
    assert info["lane_change_completed"] and not info["crashed"]
    assert info["lane_index"] == env.target_lane_index
    assert 4.0 <= (completed_at - started_at) / 10 <= 6.0


def test_unsafe_gap_never_starts_and_decision_zero_withdraws() -> None:
    env = LaneChangeEnv(
        config={
            "vehicles_count": 3,
            "initial_condition": {
                "gap_length": 12.0,
                "gap_offset": 0.0,
                "target_leader_speed": 25.0,
                "target_follower_speed": 25.0,
                "ego_speed": 25.0,
            },
        }
    )
    env.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = env.step({"decision": 2, "acceleration": np.array([0.0], dtype=np.float32)})
        assert info["lane_change_phase"] == "adjusting" and not info["lane_change_started"]
    _, _, _, _, info = env.step({"decision": 0, "acceleration": np.array([0.0], dtype=np.float32)})
    assert info["lane_change_phase"] == "following"


def test_registration_is_idempotent() -> None:
    before = {i: gym.spec(i) for i in IDS}
    highway_lc_hrl.register_envs()
    assert {i: gym.spec(i) for i in IDS} == before


def test_make_without_prior_import_in_a_fresh_interpreter() -> None:
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('highway_lc_hrl:lane-change-decision-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape, env.action_space)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert "(22,) Discrete(4)" in out.stdout


def test_make_vec_async() -> None:
    envs = gym.make_vec("highway_lc_hrl:car-following-v0", num_envs=2, vectorization_mode="async")
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs.shape == (2, 7)
        obs, rewards, _, _, _ = envs.step(np.zeros((2, 1), dtype=np.float32))
        assert rewards.shape == (2,) and not np.array_equal(obs[0], obs[1])
    finally:
        envs.close()


def test_info_action_is_a_copy_of_the_action_taken() -> None:
    """info["action"] holds the action as taken, not the caller's objects: changing them afterwards
    changes nothing in the info (a deep copy; arrays keep their dtype)."""
    env = gym.make("highway_lc_hrl:lane-change-v0")
    env.reset(seed=0)
    acceleration = np.array([0.5], dtype=np.float32)
    action = {"decision": np.int64(2), "acceleration": acceleration}
    _, _, _, _, info = env.step(action)
    acceleration[0] = -3.0
    action["decision"] = 0
    assert info["action"]["decision"] == 2 and info["action"]["acceleration"].tolist() == [0.5]
    assert info["action"]["acceleration"].dtype == np.float32
    assert info["action"]["acceleration"] is not acceleration


def test_a_highway_env_observation_type_can_be_swapped_in() -> None:
    """A subclass that replaces the observation by highway-env's own KinematicObservation (as
    benchmarks/env_throughput.py does) still resets and steps: the env's measurements of eq. (1)
    do not need our observation class."""
    from highway_env.envs.common.observation import KinematicObservation

    from highway_lc_hrl.envs import CarFollowingEnv

    class KinematicCarFollowing(CarFollowingEnv):
        def define_spaces(self) -> None:
            super().define_spaces()
            self.observation_type = KinematicObservation(self, vehicles_count=5)  # type: ignore[assignment]
            self.observation_space = self.observation_type.space()

    env = KinematicCarFollowing(config={"vehicles_count": 6})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (5, 5)
    for _ in range(3):
        obs, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    assert obs.shape == (5, 5) and np.isfinite(obs).all() and info["control_step"] == 3
