"""Headless, real-time mp4 recording of episodes (gymnasium's ``RecordVideo`` + moviepy).

Usage::

    import gymnasium as gym
    from highway_lc_hrl.recording import record_episodes

    env = gym.make("highway_lc_hrl:lane-change-v0", render_mode="rgb_array")
    paths = record_episodes(env, policy, "videos", episodes=2, seed=0)
    env.close()

``policy`` is a callable ``observation -> action`` (an element of ``env.action_space``), or an
object with a Stable-Baselines3 style ``predict(observation, deterministic=True)`` returning
``(action, state)`` (``predict`` is preferred when both exist, since an SB3 policy module is also
callable on tensors). :func:`record_episodes_detailed` returns an :class:`EpisodeVideo` per episode
(path, frame count, fps, steps, return, ...); :func:`record_episodes` only the paths.

Frame-timing rule (for the envs of this package and for highway-env's own envs):

- every **simulation frame** is one video frame: a control step (``1 / policy_frequency`` s) gives
  ``simulation_frequency // policy_frequency`` frames (:func:`frames_per_control_step`); an env step
  of ``lane-change-decision-v0`` gives ``decision_period`` times that, or ``k`` times that with
  ``k = info["macro_steps"]`` when the macro step ends early (:func:`frames_per_env_step`);
- the **first frame is the state right after reset** (t = 0) and is included: an episode of ``c``
  control steps gives ``1 + c * simulation_frequency // policy_frequency`` frames, frame ``i``
  showing simulated time ``i / simulation_frequency`` s;
- the video plays at ``fps = simulation_frequency``: **real time**.

highway-env's own recipe (``env.unwrapped.set_record_video_wrapper(RecordVideo(...))``) writes the
same frames at ``2 * simulation_frequency`` fps (twice real time) and, in the decision env, drops
the last frame of every control step but the last of a macro step and every intermediate frame
after the first control step (``_control_step`` ends with ``enable_auto_render = False``).
:class:`RealTimeRecordVideo` fixes both: it sets the wrapper's own ``frames_per_sec`` (no
class-level state of highway-env or gymnasium is modified) and captures each simulation frame at
most once (frames are keyed by the env's simulation-frame counter ``steps``), counting any frame it
could not capture in ``missing_frames``. How it sees the frames:

- **this package's envs**: through the env's public frame callback
  (:meth:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv.add_frame_callback`). A frame that ends a
  control step is captured at the end of ``env.step`` (after the step's executor, measurements and
  events, so the overlays show the new gap and reference) when one env step is one control step,
  and by the callback, right after the frame, inside a macro step (wrap the recorder around the
  :class:`~highway_lc_hrl.hierarchy.macro_step.MacroStepWrapper`, as :func:`record_episodes` does);
- **other highway-env envs** (fallback): highway-env's own hook for intermediate frames,
  ``set_record_video_wrapper``, which calls the wrapper's ``_capture_frame`` from
  ``_automatic_rendering``; highway-env has no public way to unset it, so :meth:`detach
  <RealTimeRecordVideo.detach>` writes ``_record_video_wrapper = None`` (and refreshes the metadata)
  for these envs only.
"""

from __future__ import annotations

import gc
import os
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import RecordVideo
from highway_env.envs.common.abstract import AbstractEnv

from highway_lc_hrl.files import prepare_output_dir, write_mp4

#: A policy: ``observation -> action``, or an object with SB3's ``predict(obs, deterministic=True)``.
Policy = Any

#: This package's envs that a :class:`RealTimeRecordVideo` is attached to (through their frame callback).
_ATTACHED: weakref.WeakSet[AbstractEnv] = weakref.WeakSet()


@dataclass(frozen=True)
class EpisodeVideo:
    """One recorded episode.

    :param path: the mp4 file.
    :param frames: video frames written (the reset frame included).
    :param fps: frames per second of the file; ``simulation_frequency``, i.e. real time [1/s].
    :param env_steps: ``env.step`` calls of the episode.
    :param control_steps: control steps (``1 / policy_frequency`` s each) simulated; differs from
        ``env_steps`` in ``lane-change-decision-v0`` (``decision_period`` control steps per env step).
    :param simulation_frames: simulation frames (``1 / simulation_frequency`` s each) simulated;
        ``frames == simulation_frames + 1 - missing_frames``.
    :param missing_frames: simulation frames that could not be captured (0 for this package's envs).
    :param episode_return: sum of the rewards of the episode.
    :param terminated: whether the episode ended by termination.
    :param truncated: whether it ended by truncation (``False`` if ``max_steps`` stopped it first).
    :param info: the ``info`` dict of the last step (of the reset if no step was taken).
    """

    path: Path
    frames: int
    fps: float
    env_steps: int
    control_steps: int
    simulation_frames: int
    missing_frames: int
    episode_return: float
    terminated: bool
    truncated: bool
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Playing time of the video [s]: ``frames / fps``."""
        return self.frames / self.fps

    @property
    def simulated_time(self) -> float:
        """Simulated time the episode covers [s]: ``simulation_frames / simulation_frequency``."""
        return self.simulation_frames / self.fps


def _highway_env(env: gym.Env) -> AbstractEnv:
    unwrapped = env.unwrapped
    if not isinstance(unwrapped, AbstractEnv):
        raise ValueError(
            f"recording needs a highway-env environment (AbstractEnv), got {type(unwrapped).__name__}"
        )
    return unwrapped


def frames_per_control_step(env: gym.Env) -> int:
    """Video frames per control step: ``simulation_frequency // policy_frequency``.

    :param env: a highway-env env (possibly wrapped); its current config is read.
    """
    config = _highway_env(env).config
    return int(config["simulation_frequency"]) // int(config["policy_frequency"])


def frames_per_env_step(env: gym.Env) -> int:
    """Video frames per full ``env.step``: :func:`frames_per_control_step`, times
    ``decision_period`` for ``lane-change-decision-v0`` (whose step is a macro step of up to
    ``decision_period`` control steps; an early end gives ``info["macro_steps"]`` control steps).

    :param env: a highway-env env (possibly wrapped); its current config is read.
    """
    frames = frames_per_control_step(env)
    if is_macro_step_env(env):
        frames *= int(_highway_env(env).config["decision_period"])
    return frames


def is_macro_step_env(env: gym.Env) -> bool:
    """Whether one ``env.step`` is a decision-layer macro step (a
    :class:`~highway_lc_hrl.hierarchy.macro_step.MacroStepWrapper` in the wrapper chain).

    :param env: an env, possibly wrapped.
    """
    from highway_lc_hrl.hierarchy.macro_step import MacroStepWrapper

    layer: Any = env
    while True:
        if isinstance(layer, MacroStepWrapper):
            return True
        inner = getattr(layer, "env", None)
        if not isinstance(layer, gym.Wrapper) or inner is None:
            return False
        layer = inner


class RealTimeRecordVideo(RecordVideo):
    """``RecordVideo`` that records every simulation frame of a highway-env env, at real time.

    Same use as gymnasium's ``RecordVideo`` for whole episodes (``video_length=0``); see the module
    docstring for the frame-timing rule. The file of a recording is written when it stops: at the
    next ``reset``, at :meth:`stop_recording`, :meth:`detach` or :meth:`close`. Each written video is
    appended to :attr:`videos` as ``(path, frames)``.

    :param env: a highway-env env created with ``render_mode="rgb_array"``, possibly wrapped.
    :param video_folder: directory of the mp4 files (created if missing; checked writable at once,
        see :func:`prepare_output_dir`).
    :param episode_trigger: ``episode index -> bool``, whether to record that episode; default every
        episode.
    :param name_prefix: file names are ``{name_prefix}-episode-{index}.mp4``.
    :param disable_logger: silence moviepy's progress bar.
    :raises ValueError: if ``env`` is not a highway-env env, its ``render_mode`` is not
        ``"rgb_array"``, it is already attached to a video recorder, or ``video_folder`` is empty or
        cannot be written to.
    """

    def __init__(
        self,
        env: gym.Env,
        video_folder: str | os.PathLike[str],
        episode_trigger: Callable[[int], bool] | None = None,
        name_prefix: str = "rl-video",
        disable_logger: bool = True,
    ) -> None:
        unwrapped = _highway_env(env)
        if env.render_mode != "rgb_array":
            raise ValueError(
                f"recording needs an env created with render_mode='rgb_array' (the only mode that "
                f"records; the env's render modes are {list(unwrapped.metadata.get('render_modes', []))}), "
                f"got {env.render_mode!r}"
            )
        add_frame_callback = getattr(unwrapped, "add_frame_callback", None)
        if getattr(unwrapped, "_record_video_wrapper", None) is not None or unwrapped in _ATTACHED:
            raise ValueError("this env is already attached to a video recorder; detach or close it first")
        folder = prepare_output_dir(video_folder)
        super().__init__(
            env,
            video_folder=os.fspath(folder),
            episode_trigger=episode_trigger if episode_trigger is not None else _always,
            name_prefix=name_prefix,
            disable_logger=disable_logger,
        )
        self._base: AbstractEnv = unwrapped
        self._last_frame_index: int | None = None
        #: Simulation frames of the current recording that could not be captured.
        self.missing_frames = 0
        #: ``(path, frames)`` of every video written, in order.
        self.videos: list[tuple[Path, int]] = []
        #: Handle of the frame callback (this package's envs), ``None`` with highway-env's hook.
        self._frame_callback: int | None = None
        if callable(add_frame_callback):
            # One env step is one control step unless a macro step runs inside this wrapper: then the
            # frame that ends a control step is left to the end of env.step (see the module docstring).
            self._boundaries_at_step_end = not is_macro_step_env(env)
            self._frame_callback = add_frame_callback(self._on_frame)
            _ATTACHED.add(unwrapped)
        else:
            # Fallback for other highway-env envs: highway-env's hook calls our _capture_frame. Its
            # update_metadata writes env.metadata["render_fps"]; an env class that did not give its
            # instances their own dict would have its class-level dict edited: copy it.
            if "metadata" not in vars(unwrapped):
                unwrapped.metadata = dict(type(unwrapped).metadata)
            unwrapped.set_record_video_wrapper(self)
        self.frames_per_sec = self.real_time_fps()
        self._attached = True

    def real_time_fps(self) -> int:
        """Frames per second at which the recorded frames play at real time: ``simulation_frequency``."""
        return int(self._base.config["simulation_frequency"])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """Reset the env (starting a recording if the trigger says so) and capture the reset frame."""
        if not self._attached:
            raise RuntimeError("this recorder was detached from its env")
        obs, info = super().reset(seed=seed, options=options)
        # The reset may have changed simulation_frequency (options["config"]); highway-env's
        # update_metadata also reset env.metadata["render_fps"] to twice real time.
        self.frames_per_sec = self.real_time_fps()
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env; frames are captured per simulation frame (see the module docstring)."""
        if not self._attached:
            raise RuntimeError("this recorder was detached from its env")
        return super().step(action)

    def start_recording(self, video_name: str) -> None:
        """Start a new recording (stopping and writing the current one first)."""
        super().start_recording(video_name)
        self._last_frame_index = None
        self.missing_frames = 0

    def _on_frame(self, env: Any) -> None:
        """The frame callback of this package's envs: capture the frame just simulated.

        :param env: the env that simulated it (the unwrapped env).
        """
        if not self.recording:
            return
        config = env.config
        per_control_step = int(config["simulation_frequency"]) // int(config["policy_frequency"])
        if self._boundaries_at_step_end and int(env.steps) % per_control_step == 0:
            return  # the last frame of the control step: captured when env.step returns
        self._capture_frame()
        # Captured: highway-env's _automatic_rendering would only draw the same frame again.
        env.enable_auto_render = False

    def _capture_frame(self) -> None:
        """Capture the current simulation frame once (frames are keyed by the env's ``steps``)."""
        if not self.recording:
            return
        index = int(self._base.steps)
        if index == self._last_frame_index:
            return
        if self._last_frame_index is not None and index > self._last_frame_index + 1:
            self.missing_frames += index - self._last_frame_index - 1
        super()._capture_frame()
        self._last_frame_index = index

    def stop_recording(self) -> None:
        """Stop the current recording and write its mp4 file with :func:`write_mp4` (nothing if it
        has no frame)."""
        if not self.recording:
            raise RuntimeError("stop_recording was called, but no recording was started")
        frames = [np.asarray(frame) for frame in self.recorded_frames]
        name = self._video_name
        if frames and name is not None:
            path = Path(self.video_folder) / f"{name}.mp4"
            write_mp4(frames, path, self.frames_per_sec, progress_bar=not self.disable_logger)
            self.videos.append((path, len(frames)))
        else:
            gym.logger.warn("Ignored saving a video as there were zero frames to save.")
        self.discard_recording()
        if self.gc_trigger and self.gc_trigger(self.episode_id):
            gc.collect()

    def discard_recording(self) -> None:
        """Stop the current recording without writing it."""
        self.recorded_frames = []
        self.recording = False
        self._video_name = None

    def detach(self, save: bool = True) -> None:
        """Stop recording (writing the video if ``save``) and unhook from the env, leaving it open.

        The wrapper must not be stepped afterwards; the env can be used (or recorded) again.
        """
        if not self._attached:
            return
        if self.recording:
            if save:
                self.stop_recording()
            else:
                self.discard_recording()
        env: Any = self._base
        if self._frame_callback is not None:
            env.remove_frame_callback(self._frame_callback)
            self._frame_callback = None
            _ATTACHED.discard(env)
        elif getattr(env, "_record_video_wrapper", None) is self:
            env._record_video_wrapper = None  # the fallback (see the module docstring)
            env.update_metadata()
        self._attached = False

    def close(self) -> None:
        """Write the current video, unhook and close the env."""
        self.detach(save=True)
        super().close()


def _always(_: int) -> bool:
    return True


def as_action_function(policy: Policy) -> Callable[[Any], Any]:
    """``observation -> action`` from a callable or an SB3-style object with ``predict``.

    :param policy: a callable ``observation -> action``, or an object whose
        ``predict(observation, deterministic=True)`` returns ``(action, state)``.
    :raises ValueError: if it is neither.
    """
    predict = getattr(policy, "predict", None)
    if callable(predict):

        def act(observation: Any) -> Any:
            action, _ = predict(observation, deterministic=True)
            return action

        return act
    if callable(policy):
        return policy
    raise ValueError(
        "policy must be a callable observation -> action or have predict(obs, deterministic=True), "
        f"got {policy!r}"
    )


def record_episodes_detailed(
    env: gym.Env,
    policy: Policy,
    out_dir: str | os.PathLike[str],
    episodes: int = 1,
    seed: int | None = None,
    name_prefix: str | None = None,
    max_steps: int | None = None,
) -> list[EpisodeVideo]:
    """Run ``episodes`` episodes of ``policy`` on ``env`` and write one real-time mp4 per episode.

    :param env: a highway-env env created with ``render_mode="rgb_array"`` (e.g.
        ``gym.make("highway_lc_hrl:lane-change-v0", render_mode="rgb_array")``), possibly wrapped. It
        is left open and unhooked afterwards; the caller closes it.
    :param policy: ``observation -> action``, or an object with SB3's
        ``predict(obs, deterministic=True) -> (action, state)``.
    :param out_dir: directory of the videos (created if missing, and checked writable before the first
        episode; ``""`` is refused rather than meaning the working directory); files are
        ``{name_prefix}-episode-{i}.mp4`` for ``i = 0 .. episodes - 1`` (existing ones are replaced).
    :param episodes: number of episodes, >= 1.
    :param seed: episode ``i`` is reset with ``seed + i``; ``None`` for unseeded resets.
    :param name_prefix: file name prefix; default the env's registered id (else its class name).
    :param max_steps: stop an episode after this many ``env.step`` calls (>= 1); ``None`` to run it
        to termination or truncation.
    :return: one :class:`EpisodeVideo` per episode, in order.
    :raises ValueError: for a non-highway-env env, a ``render_mode`` other than ``"rgb_array"``, an
        empty or unwritable ``out_dir`` (named), a policy that is neither callable nor has
        ``predict``, ``episodes < 1`` or ``max_steps < 1``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if max_steps is not None and (
        isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1
    ):
        raise ValueError(f"max_steps must be None or an integer >= 1, got {max_steps!r}")
    act = as_action_function(policy)
    if name_prefix is None:
        spec = getattr(env, "spec", None)
        name_prefix = spec.id.split(":")[-1] if spec is not None else type(env.unwrapped).__name__
    recorder = RealTimeRecordVideo(env, out_dir, name_prefix=name_prefix)
    unwrapped = recorder._base
    results: list[EpisodeVideo] = []
    saved = False
    try:
        for episode in range(episodes):
            obs, info = recorder.reset(seed=None if seed is None else seed + episode)
            total, steps = 0.0, 0
            terminated = truncated = False
            while not (terminated or truncated):
                obs, reward, terminated, truncated, info = recorder.step(act(obs))
                total += float(reward)
                steps += 1
                if max_steps is not None and steps >= max_steps:
                    break
            missing = recorder.missing_frames
            fps = recorder.frames_per_sec
            recorder.stop_recording()
            path, frames = recorder.videos[-1]
            results.append(
                EpisodeVideo(
                    path=path,
                    frames=frames,
                    fps=float(fps),
                    env_steps=steps,
                    control_steps=int(getattr(unwrapped, "control_steps", steps)),
                    simulation_frames=int(unwrapped.steps),
                    missing_frames=missing,
                    episode_return=total,
                    terminated=bool(terminated),
                    truncated=bool(truncated),
                    info=dict(info),
                )
            )
        saved = True
    finally:
        recorder.detach(save=saved)
    return results


def record_episodes(
    env: gym.Env,
    policy: Policy,
    out_dir: str | os.PathLike[str],
    episodes: int = 1,
    seed: int | None = None,
    name_prefix: str | None = None,
    max_steps: int | None = None,
) -> list[Path]:
    """Like :func:`record_episodes_detailed` (same parameters), returning only the mp4 paths."""
    return [
        video.path
        for video in record_episodes_detailed(
            env,
            policy,
            out_dir,
            episodes=episodes,
            seed=seed,
            name_prefix=name_prefix,
            max_steps=max_steps,
        )
    ]
