"""Real-time mp4 recording: files, frame counts (one per simulation frame + the reset frame), fps."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import gymnasium as gym
import imageio_ffmpeg  # type: ignore[import-untyped]
import numpy as np
import pytest
from highway_env.envs.common.abstract import AbstractEnv

import highway_lc_hrl  # noqa: F401  (registers the envs)
from highway_lc_hrl.envs import LaneChangeBaseEnv
from highway_lc_hrl.recording import (
    EpisodeVideo,
    RealTimeRecordVideo,
    frames_per_control_step,
    frames_per_env_step,
    record_episodes,
    record_episodes_detailed,
)

SCREEN = {"screen_width": 192, "screen_height": 64, "scaling": 3.0}
ZERO = np.array([0.0], dtype=np.float32)


def _make(env_id: str, render_mode: str | None = "rgb_array", **config: Any) -> gym.Env:
    return gym.make(f"highway_lc_hrl:{env_id}", render_mode=render_mode, config={**SCREEN, **config})


def _read(path: Path) -> tuple[int, float, tuple[int, int], np.ndarray]:
    """(decoded frame count, fps, (width, height), middle frame) of an mp4."""
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    buffers = list(reader)
    middle = np.frombuffer(buffers[len(buffers) // 2], dtype=np.uint8).reshape(height, width, 3)
    return frames, float(meta["fps"]), (width, height), middle


def _accelerate(obs: Any) -> np.ndarray:
    return ZERO.copy()  # a new array per step: info["action"] must not be shared between steps


def _change_now(obs: Any) -> dict[str, Any]:
    return {"decision": 1, "acceleration": ZERO.copy()}


@pytest.mark.parametrize(
    ("env_id", "policy", "config", "steps", "per_step"),
    [
        # 10 Hz simulation and control: one frame per control step.
        ("lane-change-v0", _change_now, {"duration": 2.0}, 20, 1),
        # 20 Hz simulation, 5 Hz control: 4 frames per control step (3 intermediate + the last).
        (
            "gap-adjustment-v0",
            _accelerate,
            {"duration": 1.0, "simulation_frequency": 20, "policy_frequency": 5},
            5,
            4,
        ),
        # The decision env's step is a macro step of decision_period = 3 control steps: 12 frames.
        (
            "lane-change-decision-v0",
            lambda obs: 1,
            {"duration": 2.0, "simulation_frequency": 20, "policy_frequency": 5, "decision_period": 3},
            4,  # 10 control steps: 3 + 3 + 3 + 1 (truncated)
            12,
        ),
    ],
)
def test_video_has_one_frame_per_simulation_frame_at_real_time(
    tmp_path: Path, env_id: str, policy: Any, config: dict, steps: int, per_step: int
) -> None:
    env = _make(env_id, **config)
    assert frames_per_env_step(env) == per_step
    [video] = record_episodes_detailed(env, policy, tmp_path / "videos", seed=0)
    sim, pol = config.get("simulation_frequency", 10), config.get("policy_frequency", 10)
    control_steps = round(config["duration"] * pol)
    assert isinstance(video, EpisodeVideo)
    assert video.path == tmp_path / "videos" / f"{env_id}-episode-0.mp4" and video.path.is_file()
    assert (video.env_steps, video.control_steps, video.truncated) == (steps, control_steps, True)
    assert frames_per_control_step(env) == sim // pol
    assert video.simulation_frames == control_steps * (sim // pol)
    assert video.missing_frames == 0
    # The reset frame is included: 1 + control steps * frames per control step.
    assert video.frames == 1 + control_steps * (sim // pol)
    assert video.fps == sim and video.simulated_time == pytest.approx(config["duration"])
    frames, fps, size, middle = _read(video.path)
    assert frames == video.frames
    assert fps == sim  # real time: highway-env's own recipe would give 2 * sim
    assert size == (SCREEN["screen_width"], SCREEN["screen_height"])
    assert middle.mean() > 50  # not black
    r, g, b = (middle[..., i].astype(int) for i in range(3))
    assert ((r > 130) & (g < 90) & (b < 90)).sum() > 20  # the red ego survives encoding
    env.close()


def test_record_episodes_returns_paths_and_seeds_each_episode(tmp_path: Path) -> None:
    env = _make("lane-change-v0")
    out = tmp_path / "v"
    paths = record_episodes(env, _change_now, out, episodes=2, seed=7, name_prefix="clip", max_steps=3)
    assert paths == [out / "clip-episode-0.mp4", out / "clip-episode-1.mp4"]
    for path in paths:
        assert _read(path)[0] == 1 + 3
    # Episode i is reset with seed + i: the second episode is the seed-8 episode.
    first_obs = env.reset(seed=8)[0]
    recorded = []

    def remember(obs: Any) -> dict[str, Any]:
        recorded.append(obs)
        return _change_now(obs)

    record_episodes(env, remember, tmp_path / "again", episodes=2, seed=7, max_steps=1)
    np.testing.assert_array_equal(recorded[1], first_obs)
    env.close()


def test_sb3_style_predict_is_used(tmp_path: Path) -> None:
    class Model:
        calls = 0

        def predict(self, obs: Any, deterministic: bool = False) -> tuple[np.ndarray, None]:
            assert deterministic
            Model.calls += 1
            return np.array([1.0], dtype=np.float32), None

        def __call__(self, obs: Any) -> Any:  # an SB3 policy is a callable torch module: not this
            raise AssertionError("predict must be preferred")

    env = _make("car-following-v0")
    [video] = record_episodes_detailed(env, Model(), tmp_path / "v", max_steps=4)
    assert Model.calls == 4 and video.frames == 5
    env.close()


def test_env_is_detached_and_reusable_and_class_metadata_untouched(tmp_path: Path) -> None:
    abstract, base_meta = copy.deepcopy(AbstractEnv.metadata), copy.deepcopy(LaneChangeBaseEnv.metadata)
    env = _make("gap-adjustment-v0", simulation_frequency=20, policy_frequency=5)
    record_episodes(env, _accelerate, tmp_path / "a", max_steps=2)
    base: Any = env.unwrapped
    assert base._record_video_wrapper is None  # highway-env's hook was never used on our env
    assert AbstractEnv.metadata == abstract and LaneChangeBaseEnv.metadata == base_meta
    env.reset(seed=1)
    env.step(ZERO.copy())  # still an ordinary env
    [video] = record_episodes_detailed(env, _accelerate, tmp_path / "b", max_steps=2)
    assert video.frames == 1 + 2 * 4 and video.fps == 20
    env.close()


def test_stock_highway_env_env_records_at_real_time(tmp_path: Path) -> None:
    saved = copy.deepcopy(AbstractEnv.metadata)
    try:
        # highway-env's own constructor writes AbstractEnv.metadata (its reset calls update_metadata).
        env = gym.make(
            "highway-v0", render_mode="rgb_array", config={**SCREEN, "vehicles_count": 5, "lanes_count": 2}
        )
        after_make = copy.deepcopy(AbstractEnv.metadata)

        def idle(obs: Any) -> int:
            assert AbstractEnv.metadata == after_make  # while recording, too
            return 1  # IDLE

        [video] = record_episodes_detailed(env, idle, tmp_path / "v", max_steps=2)
        # highway-v0: 15 Hz simulation, 1 Hz policy.
        assert (video.frames, video.fps, video.missing_frames) == (1 + 2 * 15, 15.0, 0)
        assert _read(video.path)[:2] == (31, 15.0)  # 31 frames at 15 fps: moviepy alone writes 30
        assert AbstractEnv.metadata == after_make  # recording wrote into the env's own copy
        env.close()
    finally:
        AbstractEnv.metadata.clear()
        AbstractEnv.metadata.update(saved)


def test_bad_inputs_raise_value_error(tmp_path: Path) -> None:
    env = _make("lane-change-v0", render_mode=None)
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        record_episodes(env, _change_now, tmp_path)
    env.close()
    with pytest.raises(ValueError, match="highway-env"):
        record_episodes(gym.make("CartPole-v1", render_mode="rgb_array"), lambda obs: 0, tmp_path)
    env = _make("lane-change-v0")
    with pytest.raises(ValueError, match="policy"):
        record_episodes(env, object(), tmp_path)
    with pytest.raises(ValueError, match="episodes"):
        record_episodes(env, _change_now, tmp_path, episodes=0)
    with pytest.raises(ValueError, match="max_steps"):
        record_episodes(env, _change_now, tmp_path, max_steps=0)
    recorder = RealTimeRecordVideo(env, tmp_path / "v")
    with pytest.raises(ValueError, match="already attached"):
        RealTimeRecordVideo(env, tmp_path / "w")
    recorder.detach()
    assert list((tmp_path / "v").iterdir()) == []
    env.close()


def test_failing_policy_writes_nothing_and_detaches(tmp_path: Path) -> None:
    env = _make("lane-change-v0")

    def broken(obs: Any) -> Any:
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        record_episodes(env, broken, tmp_path / "v")
    assert not any((tmp_path / "v").glob("*.mp4"))
    base: Any = env.unwrapped
    assert base._record_video_wrapper is None
    RealTimeRecordVideo(env, tmp_path / "again").detach()  # detached: it can be recorded again
    env.close()


def test_wrapper_close_writes_the_running_recording(tmp_path: Path) -> None:
    env = _make("lane-change-v0")
    recorder = RealTimeRecordVideo(env, tmp_path / "v", name_prefix="manual")
    recorder.reset(seed=0)
    for _ in range(3):
        recorder.step(_change_now(None))
    recorder.close()
    assert recorder.videos == [(tmp_path / "v" / "manual-episode-0.mp4", 4)]
    assert _read(tmp_path / "v" / "manual-episode-0.mp4")[:2] == (4, 10.0)


def test_render_mode_error_names_the_allowed_modes(tmp_path: Path) -> None:
    env = _make("lane-change-v0", render_mode=None)
    with pytest.raises(ValueError, match=r"render modes are \['human', 'rgb_array'\]\), got None"):
        record_episodes(env, _change_now, tmp_path)
    env.close()


@pytest.mark.parametrize(
    ("out_dir", "match"),
    [
        ("", "out_dir must be a non-empty directory path, got ''"),
        ("   ", "non-empty directory path"),
        ("file", "out_dir '.*file' exists and is not a directory"),
        ("file/videos", "out_dir '.*file/videos' cannot be written to"),
        ("/proc/highway_lc_hrl_videos", "out_dir '/proc/highway_lc_hrl_videos' cannot be written to"),
    ],
)
def test_bad_output_directory_is_refused_before_any_episode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, out_dir: str, match: str
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("not a directory")
    env = _make("lane-change-v0")
    with pytest.raises(ValueError, match=match):
        record_episodes(env, _change_now, out_dir if not out_dir.startswith("file") else tmp_path / out_dir)
    assert env.unwrapped.steps == 0  # no episode ran
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # nothing written, not in the cwd
    env.close()
