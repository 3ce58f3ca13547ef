"""The base env: the paper's scenario (section IV.A), every reward term, the lane-change phases.

Task envs (``car_following.py``, ``gap_adjustment.py``, ``lane_change.py``) choose the action type,
the initial phase and which reward is returned; everything else lives here. The decision layer's
env (``lane-change-decision-v0``) is :class:`highway_lc_hrl.hierarchy.MacroStepWrapper` around
``lane-change-v0``.

One control step (``1 / policy_frequency`` s):

1. the action is validated and split into a decision a_I and an acceleration a_E;
2. the decision moves the lane-change phase (:meth:`LaneChangeExecutor.apply_decision
   <highway_lc_hrl.safety.executor.LaneChangeExecutor.apply_decision>`);
3. the ego gets ``act({"acceleration": a})``, ``a`` being a_E under the executor's guard; then for
   each of the
   ``simulation_frequency / policy_frequency`` frames, ``road.act()`` (the ego recomputes its Pure
   Pursuit steering, traffic its IDM) and ``road.step(dt)``;
4. the executor tracks every vehicle again (:mod:`highway_lc_hrl.safety.corridor`), the
   measurements of eq. (1) are refreshed from it; in ``adjusting`` the execution starts when the gap
   is safe, in ``executing`` the manoeuvre completes or is aborted (:mod:`highway_lc_hrl.safety.executor`);
   a collision of this step is classified (:mod:`highway_lc_hrl.safety.fault`);
5. rewards, termination (crash, end of segment, completed lane change), truncation (step count).

The phases, rules and guard live in :class:`~highway_lc_hrl.safety.executor.LaneChangeExecutor`
(``env.executor``, one per episode); the env's ``phase``, ``gap_is_safe()``, ``guard_bound()``, ...
read it (:class:`~highway_lc_hrl.envs.executor_view.ExecutorView`). Recorders subscribe to the
frames through :class:`~highway_lc_hrl.envs.frame_callbacks.FrameCallbacks`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any, ClassVar, cast

import numpy as np
from highway_env import utils
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.behavior import IDMVehicle

from highway_lc_hrl.envs import rewards
from highway_lc_hrl.envs.action import AccelerationAction, LaneChangeActionType, ParsedAction
from highway_lc_hrl.envs.config import default_config, merge_config
from highway_lc_hrl.envs.config_types import LaneChangeConfig
from highway_lc_hrl.envs.events import STRESS_EVENTS, StressEvents
from highway_lc_hrl.envs.executor_view import ExecutorView
from highway_lc_hrl.envs.frame_callbacks import FrameCallback, FrameCallbacks
from highway_lc_hrl.envs.observation import LaneChangeObservation, Measurements, measure
from highway_lc_hrl.envs.scenario import (
    CUT_IN,
    EGO,
    LEADER,
    STALLED,
    Scenario,
    VehicleSpec,
    sample_scenario,
)
from highway_lc_hrl.envs.scene import build_road, episode_config, segment_lane_index, spawn_pose
from highway_lc_hrl.envs.validation import validate_config
from highway_lc_hrl.safety.executor import LaneChangeExecutor
from highway_lc_hrl.safety.fault import Collision, classify_ego_collision
from highway_lc_hrl.safety.settings import PHASES, ExecutorSettings, Phase
from highway_lc_hrl.vehicle.ego import PurePursuitEgo
from highway_lc_hrl.vehicle.telemetry import EgoTelemetry
from highway_lc_hrl.vehicle.traffic import StalledCar

__all__ = ["PHASES", "FrameCallback", "LaneChangeBaseEnv"]


class LaneChangeBaseEnv(FrameCallbacks, ExecutorView, AbstractEnv):
    """Base of the lane-change envs; see the module docstring. Not registered itself.

    :param config: highway-env style config dict; unknown keys and bad values raise ``ValueError``.
    :param render_mode: ``None``, ``"rgb_array"`` (headless) or ``"human"``.
    """

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}  # noqa: RUF012
    #: Action type installed by ``define_spaces``.
    ACTION_TYPE: ClassVar[type[LaneChangeActionType]] = AccelerationAction
    #: Phase and decision at reset.
    INITIAL_PHASE: ClassVar[str] = "following"
    #: Whether the task ends when the lane change completes (with ``terminate_on_lane_change``).
    ENDS_ON_LANE_CHANGE: ClassVar[bool] = True
    #: The executor built at every reset (a subclass for egos that execute on their own).
    EXECUTOR_CLASS: ClassVar[type[LaneChangeExecutor]] = LaneChangeExecutor

    #: The running episode's config, read through its typed view (:mod:`highway_lc_hrl.envs.config_types`).
    config: LaneChangeConfig
    viewer: Any
    vehicle: PurePursuitEgo
    target_lane_index: LaneIndex
    observation_type: LaneChangeObservation
    action_type: LaneChangeActionType
    road: Road
    measurements: Measurements
    executor: LaneChangeExecutor | None = None

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        # highway-env's update_metadata writes into ``self.metadata``: give each env its own dict.
        self.metadata = dict(type(self).metadata)
        modes = self.metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"render_mode must be None or one of {modes}, got {render_mode!r}")
        self.control_steps = 0
        self.executor = None
        #: Changes made by :meth:`configure` during an episode, applied at the next reset.
        self.pending_config: LaneChangeConfig | None = None
        self._resetting = False
        self.collision: Collision | None = None
        super().__init__(config, render_mode)

    # ------------------------------------------------------------------ configuration
    @classmethod
    def default_config(cls) -> dict:
        """Every config key with its default (see :mod:`highway_lc_hrl.envs.config`)."""
        return default_config()

    def configure(self, config: dict | None) -> None:
        """Merge ``config`` into the current config and validate it.

        Changes take effect at the next ``reset``: during an episode they are validated at once and
        kept in :attr:`pending_config` until then (``config`` stays the running episode's).

        :raises ValueError: for an unknown key or an out-of-range value, naming it.
        """
        base = self.pending_config if self.pending_config is not None else self.config
        candidate = {**base, "observation": dict(base["observation"])}
        merge_config(candidate, config)
        validate_config(candidate)
        valid = cast(LaneChangeConfig, candidate)
        if valid["offscreen_rendering"] is None:
            valid["offscreen_rendering"] = self.render_mode != "human"
        if self.executor is not None and not self._resetting:
            self.pending_config = valid  # an episode runs: it keeps its config to the end
        else:
            self.config = valid

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """highway-env's reset, after applying the changes :meth:`configure` deferred during the
        last episode (``pending_config``); ``options={"config": ...}`` applies at once.

        :param seed: the episode's seed.
        :param options: ``{"config": {...}}`` to change the config first.
        :raises ValueError: for a bad ``options["config"]`` (the config is left as it was).
        """
        previous = self.config
        if self.pending_config is not None:
            self.config, self.pending_config = self.pending_config, None
        self._resetting = True
        try:
            return super().reset(seed=seed, options=options)
        except ValueError:
            self.config = previous
            raise
        finally:
            self._resetting = False

    @property
    def observes_candidate_gaps(self) -> bool:
        """Whether the observation describes the candidate gaps: for an action with a decision in
        the ``gaps`` decision space (the decision layer's view; the modules' envs observe eq. (1))."""
        return bool(self.ACTION_TYPE.HAS_DECISION and self.config["decision_space"] == "gaps")

    @property
    def candidate_sides(self) -> tuple[str, ...]:
        """The sides whose candidate gaps the observation describes, each prefixed by its name; empty:
        the target lane's only (:class:`~highway_lc_hrl.envs.observation.LaneChangeObservation`)."""
        return ()

    @property
    def max_steps(self) -> int:
        """Episode length limit [control steps]: ``duration * policy_frequency``."""
        return round(self.config["duration"] * self.config["policy_frequency"])

    def define_spaces(self) -> None:
        """Install :class:`LaneChangeObservation` and this task's action type."""
        self.observation_type = LaneChangeObservation(
            self,
            **self.config["observation"],
            candidate_gaps=self.observes_candidate_gaps,
            candidate_sides=self.candidate_sides,
        )
        self.action_type = self.ACTION_TYPE(self)
        self.observation_space = self.observation_type.space()
        self.action_space = self.action_type.space()

    # ------------------------------------------------------------------ scene
    def _reset(self) -> None:
        self.control_steps = 0
        self.time = 0.0
        #: This episode's config (:func:`~highway_lc_hrl.envs.scene.episode_config`).
        self.episode_config = episode_config(self.config, self.np_random)
        self.scenario: Scenario = sample_scenario(self.episode_config, self.np_random, PurePursuitEgo.LENGTH)
        self._create_road(self.scenario)
        self._create_vehicles(self.scenario)
        self.executor = self.EXECUTOR_CLASS(
            self.road,
            self.vehicle,
            self.ego_lane_index,
            self.target_lane_index,
            ExecutorSettings.from_config(self.config),
            initial_phase=self.INITIAL_PHASE,
        )
        if self.executor.phase == Phase.ADJUSTING and self.config["decision_space"] == "gaps":
            self._choose_initial_gap()
        settings: Mapping[str, Any] = self.episode_config
        self.events = StressEvents(self, {n: settings[n] for n in STRESS_EVENTS if settings[n] is not None})
        self.collision = None
        self._crashed_before = False
        self._previous_acceleration = 0.0
        self._measure()
        if self.events:
            self.events.process()

    def _choose_initial_gap(self) -> None:
        """An episode that starts adjusting (``gap-adjustment-v0``) adjusts to the candidate gap of
        config ``initial_gap``: one of those that exist, drawn uniformly, for ``random``; the gap
        beside when the one named does not exist."""
        executor = self._executor()
        choice: str = self.config["initial_gap"]
        if choice == "random":
            existing = [name for name, gap in executor.candidates().items() if gap is not None]
            choice = existing[int(self.np_random.integers(len(existing)))]
        if not executor.select_gap(choice):
            executor.select_gap("beside")

    def _create_road(self, scenario: Scenario) -> None:
        """highway-env's road hook: the episode's road (:func:`~highway_lc_hrl.envs.scene.build_road`)."""
        self.road = build_road(self.episode_config, scenario, self.np_random)

    def lane_index(self, lane: int) -> LaneIndex:
        """Road-network index of lane ``lane`` of the segment."""
        return segment_lane_index(lane)

    def _create_vehicles(self, scenario: Scenario) -> None:
        # validate_config checked that it is an IDMVehicle subclass (LaneKeeping one for scripted events)
        traffic_class = utils.class_from_path(self.config["other_vehicles_type"])
        self.road.vehicles = []
        self.road.objects = []
        #: The scenario's vehicles by role (the leader and the initially selected gap).
        self.roles: dict[str, Any] = {}
        for spec in scenario.vehicles:
            if spec.role == EGO:
                vehicle: Any = self._make_ego(spec)
                self.vehicle = vehicle
            elif spec.role == CUT_IN:
                # highway-env's IDM with MOBIL off: it changes lane only when told to (the cut-in event).
                vehicle = self._make_traffic(IDMVehicle, spec)
            elif spec.role == STALLED:
                position, heading = self.spawn_pose(spec)
                vehicle = StalledCar(self.road, position, heading=heading)
                self.road.objects.append(vehicle)
                self.roles.setdefault(spec.role, vehicle)
                continue
            else:
                vehicle = self._make_traffic(traffic_class, spec, self.config["traffic_lane_changes"])
            self.road.vehicles.append(vehicle)
            if spec.role != EGO:
                self.roles.setdefault(spec.role, vehicle)
        self.leader: Any = self.roles.get(LEADER)
        self.ego_lane_index = self.lane_index(self.episode_config["ego_lane"])
        self.target_lane_index = self.lane_index(self.episode_config["target_lane"])
        self.gap_front: Any = None
        self.gap_rear: Any = None

    @property
    def target_leader(self) -> Any:
        """The front vehicle of the target gap: the nearest vehicle ahead of the ego claiming the
        target lane (in it, or moving into it)."""
        return self.gap_front

    @property
    def target_follower(self) -> Any:
        """The rear vehicle of the target gap: the nearest vehicle behind the ego claiming the
        target lane."""
        return self.gap_rear

    # ------------------------------------------------------------------ the vehicles
    def spawn_pose(self, spec: VehicleSpec) -> tuple[np.ndarray, float]:
        """Where a scenario vehicle starts (:func:`~highway_lc_hrl.envs.scene.spawn_pose`).

        :param spec: the vehicle's initial state.
        :return: (position [m], heading [rad]).
        """
        return spawn_pose(self.road, spec.lane, spec.x)

    def _make_ego(self, spec: VehicleSpec) -> PurePursuitEgo:
        position, heading = self.spawn_pose(spec)
        ego_class = self.action_type.vehicle_class
        return ego_class(
            self.road,
            position,
            heading=heading,
            speed=spec.speed,
            target_lane_index=self.lane_index(spec.lane),
            lane_change_duration=self.config["lane_change_duration"],
            retime_tolerance=self.config["lane_change_retime_tolerance"],
            telemetry=self.config["record_trajectory"],
        )

    def _make_traffic(
        self, traffic_class: type[IDMVehicle], spec: VehicleSpec, lane_changes: bool = False
    ) -> IDMVehicle:
        """One traffic vehicle of ``traffic_class`` as ``spec`` places it, IDM's desired speed its
        initial one; with ``lane_changes`` highway-env's MOBIL may move it (config
        ``traffic_lane_changes``)."""
        position, heading = self.spawn_pose(spec)
        vehicle = traffic_class(
            self.road,
            position,
            heading=heading,
            speed=spec.speed,
            target_lane_index=self.lane_index(spec.lane),
            target_speed=spec.speed,
            enable_lane_change=lane_changes,
        )
        if spec.time_headway is not None:
            vehicle.TIME_WANTED = spec.time_headway  # this driver only (config traffic_time_headway_range)
        return vehicle

    def render(self) -> np.ndarray | None:
        """Render with :class:`~highway_lc_hrl.envs.rendering.LaneChangeViewer` (Fig. 5 colours).

        ``render_mode="rgb_array"`` renders offscreen (headless); do not set ``SDL_VIDEODRIVER=dummy``,
        which makes every frame black.
        """
        if self.render_mode is not None and self.viewer is None:
            from highway_lc_hrl.envs.rendering import LaneChangeViewer

            self.viewer = LaneChangeViewer(self)
        return super().render()

    @property
    def trajectory(self) -> EgoTelemetry | None:
        """The ego's per-frame telemetry of this episode (``record_trajectory=True``), else ``None``."""
        return getattr(self.vehicle, "telemetry", None) if self.vehicle is not None else None

    # ------------------------------------------------------------------ measurements, eq. (1)
    def _measure(self) -> None:
        """The relative state of eq. (1) from the executor's tracked vehicles (true state;
        :func:`~highway_lc_hrl.envs.observation.measure`)."""
        self.measurements, self.gap_front, self.gap_rear = measure(
            self._executor(),
            self.vehicle,
            self.leader_lane_index,
            self.config["observation"]["perception_distance"],
            # an observation type of highway-env's own (swapped in by a user) describes no gaps
            bool(getattr(self.observation_type, "candidate_gaps", False)),
        )

    # ------------------------------------------------------------------ the control step
    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One control step (see the module docstring).

        :param action: an element of ``action_space``.
        :raises ValueError: for an action outside the action space.
        """
        if self.road is None or self.vehicle is None:
            raise RuntimeError("call reset() before step()")
        parsed = self.action_type.parse(action)
        self._control_step(parsed)
        obs = self.observation_type.observe()
        reward = self._reward(action)
        terminated = self._is_terminated()
        truncated = self._is_truncated() and not terminated
        info = self._info(obs, action)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _control_step(self, parsed: ParsedAction) -> None:
        """Advance one control step with a validated action."""
        executor = self._executor()
        self._crashed_before = bool(self.vehicle.crashed)
        self._previous_acceleration = float(self.vehicle.acceleration_command)
        if parsed.decision is not None:
            # a decision time every decision_period control steps (the decision layer's clock)
            new = self.control_steps % self.config["decision_period"] == 0
            executor.apply_decision(parsed.decision, new=new)
        if parsed.acceleration is not None:
            requested = parsed.acceleration
            aligned = executor.alignment_command()
            if aligned is not None:
                requested = aligned
            floor = executor.command_floor()
            if floor is not None:
                requested = max(requested, floor)
            requested = self.rate_limited(requested)
            self.vehicle.act({"acceleration": executor.command(requested, self._previous_acceleration)})
        frames = self.config["simulation_frequency"] // self.config["policy_frequency"]
        dt = 1.0 / self.config["simulation_frequency"]
        for frame in range(frames):
            self.road.act()
            self.road.step(dt)
            self.steps += 1
            if frame < frames - 1:
                self.run_frame_callbacks()
                self._automatic_rendering()
        self.enable_auto_render = False
        self.control_steps += 1
        self.time = self.control_steps / self.config["policy_frequency"]
        executor.refresh(self.time)
        if self.vehicle.crashed and not self._crashed_before:
            self.collision = classify_ego_collision(executor, self.roles, self.time)
        executor.update(self.control_steps)
        self._measure()
        if self.events:
            self.events.process()
        self.run_frame_callbacks()  # the control step's last frame, its bookkeeping done

    def rate_limited(self, acceleration: float) -> float:
        """The commanded acceleration after the actuator's comfort limits: its braking floor
        (config ``deceleration_limit`` D) and its rate limit (config ``jerk_limit`` J).

        ``a`` is first kept at ``>= -D`` (ISO 15622: an ACC brakes within its comfort authority, the
        safety layer beyond it), then within ``a_prev +- J / policy_frequency`` of the previous
        applied command (ISO 15622's ACC jerk bound). The guard, which may brake harder at once,
        acts after both. A limit set to None is off. With config ``emergency_release``, a previous
        command below the action box's lower bound (only the guard's emergency brake goes there)
        counts as that bound: when the emergency brake lets go, the command eases off from the
        box's floor instead of from the emergency deceleration, which at J went on braking harder
        than the box for seconds with nothing demanding it.

        :param acceleration: the policy's command [m/s^2], already validated.
        :return: the limited command [m/s^2].
        """
        floor = self.config["deceleration_limit"]
        if floor is not None:
            acceleration = max(acceleration, -float(floor))
        limit = self.config["jerk_limit"]
        if limit is None:
            return acceleration
        step = limit / self.config["policy_frequency"]
        previous = self._previous_acceleration
        if self.config["emergency_release"]:
            previous = max(previous, float(self.config["acceleration_range"][0]))
        return min(max(acceleration, previous - step), previous + step)

    # ------------------------------------------------------------------ rewards
    def _rewards(self, action: Any) -> dict[str, float]:
        """Every reward term of eq. (4)-(13) for the current state (copied to ``info["rewards"]``;
        :func:`~highway_lc_hrl.envs.rewards.reward_terms`)."""
        return rewards.reward_terms(
            self.measurements,
            self.config,
            self.manoeuvre_duration,
            self._previous_acceleration,
            crashed_now=bool(self.vehicle.crashed) and not self._crashed_before,
            completed_now=self._executor().completed_now,
        )

    def _reward(self, action: Any) -> float:
        terms = self._rewards(action)
        self._last_reward_terms = terms
        return self._task_reward(terms)

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        """The scalar reward of this task, from the terms of :meth:`_rewards`."""
        raise NotImplementedError

    # ------------------------------------------------------------------ episode end
    @property
    def reached_end(self) -> bool:
        """Whether the ego's centre passed the end of the segment."""
        return float(self.vehicle.position[0]) >= self.config["segment_length"]

    def _is_terminated(self) -> bool:
        if self.vehicle.crashed or self.reached_end:
            return True
        return bool(
            self.ENDS_ON_LANE_CHANGE
            and self.config["terminate_on_lane_change"]
            and self.lane_change_completed
        )

    def _is_truncated(self) -> bool:
        return self.control_steps >= self.max_steps

    def _info(self, obs: Any, action: Any | None = None) -> dict:
        info = {
            "speed": float(self.vehicle.speed),
            "crashed": bool(self.vehicle.crashed),
            "action": _copy_action(action),
            "lane_index": self.vehicle.lane_index,
            "lane_change_started": self.lane_change_started,
            "lane_change_completed": self.lane_change_completed,
            "lane_change_phase": self.phase,
            "lane_change_aborts": self.lane_change_aborts,
            "lane_change_abort_reasons": list(self.abort_reasons),
            "guard_active": self.guard_active,
            "guard_interventions": self.guard_interventions,
            "proper_responses": self._executor().proper_responses,
            "emergency_brakes": self._executor().emergency_brakes,
            "collision": None if self.collision is None else self.collision.as_dict(),
            "at_fault_collision": self.collision is not None and self.collision.at_fault,
            "events": self.events.summary(),
            "decision": self.decision,
            "reached_end": self.reached_end,
            "control_step": self.control_steps,
            "time": self.time,
        }
        terms = getattr(self, "_last_reward_terms", None)
        info["rewards"] = (
            dict(terms) if terms is not None and self.control_steps > 0 else self._rewards(action)
        )
        return info


def _copy_action(action: Any) -> Any:
    """``copy.deepcopy(action)`` for ``info["action"]``, without its generic machinery on the
    actions the envs take (a plain dict of numbers and numeric arrays, an array, a number): the
    same copy at a tenth of the cost, at every control step. Anything else is deep-copied."""
    kind = type(action)
    if kind is dict:
        return {key: _copy_action(value) for key, value in action.items()}
    if kind is np.ndarray and action.dtype != object:
        return action.copy()
    if kind in (int, float, bool, str, type(None)) or isinstance(action, np.number):
        return action
    return copy.deepcopy(action)
