"""The base env: the paper's scenario (section IV.A), every reward term, the lane-change phases.

Task envs (``car_following.py``, ``gap_adjustment.py``, ``lane_change.py``) choose the action type,
the initial phase and which reward is returned; everything else lives here. The decision layer's
env (``lane-change-decision-v0``) is :class:`highway_lc_hrl.hierarchy.MacroStepWrapper` around
``lane-change-v0``.

One control step (``1 / policy_frequency`` s):

1. the action is validated and split into a decision a_I and an acceleration a_E;
2. the decision moves the lane-change phase (see :meth:`LaneChangeBaseEnv._apply_decision`);
3. the ego gets ``act({"acceleration": a_E})``; then for each of the
   ``simulation_frequency / policy_frequency`` frames, ``road.act()`` (the ego recomputes its Pure
   Pursuit steering, traffic its IDM) and ``road.step(dt)``;
4. the measurements of eq. (1) are refreshed; in ``adjusting`` the execution starts when the gap is
   safe, in ``executing`` the manoeuvre completes or is aborted;
5. rewards, termination (crash, end of segment, completed lane change), truncation (step count).

Lane-change phases: ``following`` (car following in the ego lane), ``adjusting`` (decision 1: the
ego adjusts to the target gap and waits for it to be safe), ``executing`` (the quintic lane change
runs), ``aborting`` (returning to the lane of origin), ``completed``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from highway_env import utils
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.behavior import IDMVehicle

from highway_lc_hrl.envs import rewards
from highway_lc_hrl.envs.action import AccelerationAction, ParsedAction, _Base
from highway_lc_hrl.envs.config import default_config, merge_config, validate_config
from highway_lc_hrl.envs.observation import LaneChangeObservation, Measurements
from highway_lc_hrl.envs.scenario import (
    CUT_IN,
    EGO,
    LEADER,
    Scenario,
    VehicleSpec,
    sample_scenario,
)
from highway_lc_hrl.road import FastRoad, straight_road_network
from highway_lc_hrl.road.network import SEGMENT_NODES
from highway_lc_hrl.vehicle.ego import PurePursuitEgo
from highway_lc_hrl.vehicle.telemetry import EgoTelemetry
from highway_lc_hrl.vehicle.traffic import LaneKeepingIDMVehicle

PHASES: tuple[str, ...] = ("following", "adjusting", "executing", "aborting", "completed")


class LaneChangeBaseEnv(AbstractEnv):
    """Base of the lane-change envs; see the module docstring. Not registered itself.

    :param config: highway-env style config dict; unknown keys and bad values raise ``ValueError``.
    :param render_mode: ``None``, ``"rgb_array"`` (headless) or ``"human"``.
    """

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}  # noqa: RUF012
    #: Action type installed by ``define_spaces``.
    ACTION_TYPE: ClassVar[type[_Base]] = AccelerationAction
    #: Phase and decision at reset.
    INITIAL_PHASE: ClassVar[str] = "following"
    #: Whether the task ends when the lane change completes (with ``terminate_on_lane_change``).
    ENDS_ON_LANE_CHANGE: ClassVar[bool] = True

    config: dict[str, Any]
    viewer: Any
    vehicle: PurePursuitEgo
    target_lane_index: LaneIndex
    observation_type: LaneChangeObservation
    action_type: _Base
    road: Road
    measurements: Measurements

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        # highway-env's update_metadata writes into ``self.metadata``: give each env its own dict.
        self.metadata = dict(type(self).metadata)
        self.control_steps = 0
        self.phase = self.INITIAL_PHASE
        super().__init__(config, render_mode)

    # ------------------------------------------------------------------ configuration
    @classmethod
    def default_config(cls) -> dict:
        """Every config key with its default (see :mod:`highway_lc_hrl.envs.config`)."""
        return default_config()

    def configure(self, config: dict | None) -> None:
        """Merge ``config`` into the current config and validate it.

        Changes take effect at the next ``reset`` (as in highway-env).

        :raises ValueError: for an unknown key or an out-of-range value, naming it.
        """
        candidate = {**self.config, "observation": dict(self.config["observation"])}
        merge_config(candidate, config)
        validate_config(candidate)
        self.config = candidate
        if self.config["offscreen_rendering"] is None:
            self.config["offscreen_rendering"] = self.render_mode != "human"

    @property
    def max_steps(self) -> int:
        """Episode length limit [control steps]: ``duration * policy_frequency``."""
        return round(float(self.config["duration"]) * int(self.config["policy_frequency"]))

    def define_spaces(self) -> None:
        """Install :class:`LaneChangeObservation` and this task's action type."""
        self.observation_type = LaneChangeObservation(self, **self.config["observation"])
        self.action_type = self.ACTION_TYPE(self)
        self.observation_space = self.observation_type.space()
        self.action_space = self.action_type.space()

    # ------------------------------------------------------------------ scene
    def _reset(self) -> None:
        self.control_steps = 0
        self.time = 0.0
        self.scenario: Scenario = sample_scenario(self.config, self.np_random, PurePursuitEgo.LENGTH)
        self._create_road(self.scenario)
        self._create_vehicles(self.scenario)
        self.phase = self.INITIAL_PHASE
        self.decision = 1 if self.INITIAL_PHASE == "adjusting" else 0
        self.lane_change_started = False
        self.lane_change_completed = False
        self.lane_change_aborts = 0
        self.abort_reasons: list[str] = []
        self.guard_active = False
        self.guard_interventions = 0
        self.lane_change_start_step: int | None = None
        self.lane_change_end_step: int | None = None
        self._completed_now = False
        self._crashed_before = False
        self._previous_acceleration = 0.0
        self._nominal_duration = float(self.vehicle.planned_lane_change_duration(self.target_lane_index))
        self._measure()
        if self.events:
            self._process_events()

    def _create_road(self, scenario: Scenario) -> None:
        perception = float(self.config["observation"]["perception_distance"])
        xs = [spec.x for spec in scenario.vehicles]
        start = min(xs) - perception
        # Lanes reach past every vehicle's travel over the episode, so that nobody drives off a lane.
        travel = 50.0 * float(self.config["duration"])
        end = max(float(self.config["segment_length"]), max(xs)) + perception + travel
        network = straight_road_network(
            lanes_count=int(self.config["lanes_count"]),
            lane_width=float(self.config["lane_width"]),
            length=end - start,
            speed_limit=self.config["speed_limit"],
            x_start=start,
        )
        road_class = FastRoad if self.config["fast_simulation"] else Road
        self.road = road_class(
            network=network,
            np_random=self.np_random,
            record_history=self.config["show_trajectories"],
            neighbour_vehicles_connected_lanes=self.config["neighbour_vehicles_connected_lanes"],
        )

    def lane_index(self, lane: int) -> LaneIndex:
        """Road-network index of lane ``lane`` of the segment."""
        return (SEGMENT_NODES[0], SEGMENT_NODES[1], int(lane))

    def _create_vehicles(self, scenario: Scenario) -> None:
        traffic_class = utils.class_from_path(self.config["other_vehicles_type"])
        if not (isinstance(traffic_class, type) and issubclass(traffic_class, IDMVehicle)):
            raise ValueError(
                "config 'other_vehicles_type' must name an IDMVehicle subclass (the paper's traffic is IDM), "
                f"got {self.config['other_vehicles_type']!r}"
            )
        events = [e for e in ("leader_brake", "gap_closing") if self.config[e] is not None]
        if events and not issubclass(traffic_class, LaneKeepingIDMVehicle):
            raise ValueError(
                f"config {events[0]!r} scripts the traffic and needs 'other_vehicles_type' to be a "
                f"LaneKeepingIDMVehicle subclass, got {self.config['other_vehicles_type']!r}"
            )
        self.road.vehicles = []
        #: The scenario's vehicles by role (the leader and the initially selected gap).
        self.roles: dict[str, Any] = {}
        for spec in scenario.vehicles:
            if spec.role == EGO:
                vehicle: Any = self._make_ego(spec)
                self.vehicle = vehicle
            elif spec.role == CUT_IN:
                # highway-env's IDM with MOBIL off: it changes lane only when told to (the cut-in event).
                vehicle = self._make_traffic(IDMVehicle, spec)
            else:
                vehicle = self._make_traffic(traffic_class, spec)
            self.road.vehicles.append(vehicle)
            if spec.role != EGO:
                self.roles.setdefault(spec.role, vehicle)
        self.leader: Any = self.roles.get(LEADER)
        self.ego_lane_index = self.lane_index(self.config["ego_lane"])
        self.target_lane_index = self.lane_index(self.config["target_lane"])
        #: Lane whose front vehicle is "the leader": the ego lane, the target lane once changed.
        self.leader_lane_index = self.ego_lane_index
        self.gap_front: Any = None
        self.gap_rear: Any = None
        self._schedule_events()

    @property
    def target_leader(self) -> Any:
        """The front vehicle of the target gap: the nearest target-lane vehicle ahead of the ego."""
        return self.gap_front

    @property
    def target_follower(self) -> Any:
        """The rear vehicle of the target gap: the nearest target-lane vehicle behind the ego."""
        return self.gap_rear

    # ------------------------------------------------------------------ stress events
    def _schedule_events(self) -> None:
        """Draw the times of the configured stress events (from the env's generator)."""
        self.events: dict[str, dict[str, Any]] = {}
        brake = self.config["leader_brake"]
        if brake is not None:
            self.events["leader_brake"] = {
                "time": float(self.np_random.uniform(*brake["time_range"])),
                "state": "pending",
            }
        cut_in = self.config["cut_in"]
        if cut_in is not None:
            self.events["cut_in"] = {
                "time": float(self.np_random.uniform(*cut_in["time_range"])),
                "state": "pending",
            }
        if self.config["gap_closing"] is not None:
            self.events["gap_closing"] = {"state": "pending", "vehicle": None}

    def _process_events(self) -> None:
        """Start or stop the scripted behaviours due now (after reset and after each control step,
        so they act from the next control step on)."""
        t = self.time
        brake = self.events.get("leader_brake")
        if brake is not None and self.leader is not None:
            cfg = self.config["leader_brake"]
            if brake["state"] == "pending" and t >= brake["time"]:
                self.leader.acceleration_override = -float(cfg["deceleration"])
                brake["state"] = "braking"
            elif brake["state"] == "braking" and (
                t >= brake["time"] + float(cfg["duration"]) or float(self.leader.speed) < 1.0
            ):
                self.leader.acceleration_override = None
                brake["state"] = "done"
        cut_in = self.events.get("cut_in")
        if cut_in is not None and cut_in["state"] == "pending" and t >= cut_in["time"]:
            self.roles[CUT_IN].target_lane_index = self.target_lane_index
            cut_in["state"] = "done"
        closing = self.events.get("gap_closing")
        if closing is not None:
            if closing["state"] == "pending" and self.phase == "executing" and self.gap_rear is not None:
                vehicle = self.gap_rear
                if isinstance(vehicle, LaneKeepingIDMVehicle):
                    vehicle.acceleration_override = float(self.config["gap_closing"]["acceleration"])
                    closing.update(state="closing", vehicle=vehicle)
            elif closing["state"] == "closing" and self.phase not in ("executing", "aborting"):
                closing["vehicle"].acceleration_override = None
                closing["state"] = "done"

    def _make_ego(self, spec: VehicleSpec) -> PurePursuitEgo:
        lane_index = self.lane_index(spec.lane)
        lane = self.road.network.get_lane(lane_index)
        s = lane.local_coordinates(np.array([spec.x, 0.0]))[0]
        ego_class = self.action_type.vehicle_class
        return ego_class(
            self.road,
            lane.position(s, 0.0),
            heading=float(lane.heading_at(s)),
            speed=spec.speed,
            target_lane_index=lane_index,
            lane_change_duration=self.config["lane_change_duration"],
            telemetry=bool(self.config["record_trajectory"]),
        )

    def _make_traffic(self, traffic_class: type[IDMVehicle], spec: VehicleSpec) -> IDMVehicle:
        lane_index = self.lane_index(spec.lane)
        lane = self.road.network.get_lane(lane_index)
        s = lane.local_coordinates(np.array([spec.x, 0.0]))[0]
        return traffic_class(
            self.road,
            lane.position(s, 0.0),
            heading=float(lane.heading_at(s)),
            speed=spec.speed,
            target_lane_index=lane_index,
            target_speed=spec.speed,
            enable_lane_change=False,
        )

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
    def _longitudinal(self, lane_index: LaneIndex, vehicle: Any) -> float:
        lane = self.road.network.get_lane(lane_index)
        return float(lane.local_coordinates(vehicle.position)[0])

    def _measure(self) -> None:
        ego = self.vehicle
        perception = float(self.config["observation"]["perception_distance"])
        v_ego = float(ego.speed)
        a_ego = float(getattr(ego, "acceleration_command", ego.action.get("acceleration", 0.0)))

        front, _ = self.road.neighbour_vehicles(ego, self.leader_lane_index)
        dx_leader, v_leader, leader_present = perception, v_ego, False
        if front is not None:
            dx = self._longitudinal(self.leader_lane_index, front) - self._longitudinal(
                self.leader_lane_index, ego
            )
            if abs(dx) <= perception:
                dx_leader, v_leader, leader_present = dx, float(front.speed), True

        s_ego = self._longitudinal(self.target_lane_index, ego)
        self.gap_front, self.gap_rear = self.road.neighbour_vehicles(ego, self.target_lane_index)
        dx_target, v_target, target_present = perception, v_ego, False
        if self.gap_front is not None:
            dx = self._longitudinal(self.target_lane_index, self.gap_front) - s_ego
            if abs(dx) <= perception:
                dx_target, v_target, target_present = dx, float(self.gap_front.speed), True
        dx_follow, v_follow, follower_present = perception, v_ego, False
        if self.gap_rear is not None:
            dx = s_ego - self._longitudinal(self.target_lane_index, self.gap_rear)
            if abs(dx) <= perception:
                dx_follow, v_follow, follower_present = dx, float(self.gap_rear.speed), True
        self.measurements = Measurements(
            dx_leader=dx_leader,
            dx_target=dx_target,
            dx_follow=dx_follow,
            v_ego=v_ego,
            a_ego=a_ego,
            v_leader=v_leader,
            v_target=v_target,
            v_follow=v_follow,
            leader_present=leader_present,
            target_present=target_present,
            follower_present=follower_present,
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
        self._crashed_before = bool(self.vehicle.crashed)
        self._previous_acceleration = float(self.vehicle.acceleration_command)
        self._completed_now = False
        if parsed.decision is not None:
            self._apply_decision(parsed.decision)
        self.guard_active = False
        if parsed.acceleration is not None:
            acceleration = parsed.acceleration
            if self.config["safety_guard"] is not None:
                bound = self.guard_bound()
                if acceleration > bound:
                    acceleration = bound
                    self.guard_active = True
                    self.guard_interventions += 1
            self.vehicle.act({"acceleration": acceleration})
        frames = int(self.config["simulation_frequency"]) // int(self.config["policy_frequency"])
        dt = 1.0 / float(self.config["simulation_frequency"])
        for frame in range(frames):
            self.road.act()
            self.road.step(dt)
            self.steps += 1
            if frame < frames - 1:
                self._automatic_rendering()
        self.enable_auto_render = False
        self.control_steps += 1
        self.time = self.control_steps / float(self.config["policy_frequency"])
        self._measure()
        self._update_phase()
        if self._completed_now:
            self._measure()
        if self.events:
            self._process_events()

    def _apply_decision(self, decision: int) -> None:
        """Move the phase with the decision layer's output.

        ``following`` -> ``adjusting`` on 1; ``adjusting`` -> ``following`` on 0; ``executing`` ->
        ``aborting`` on 0 while the ego's centre is still in its lane of origin (the decision layer
        withdraws the lane change; once across the lane line the manoeuvre is committed). An abort
        that settles returns to ``adjusting`` if the decision is 1 then, else to ``following``.
        """
        self.decision = decision
        if decision == 1 and self.phase == "following":
            self.phase = "adjusting"
        elif decision == 0 and self.phase == "adjusting":
            self.phase = "following"
        elif (
            decision == 0
            and self.phase == "executing"
            and self._can_plan()
            and not self._crossed_into_target_lane()
        ):
            self._abort("withdrawn")

    def _can_plan(self) -> bool:
        """Whether the ego drives fast enough for its executor to plan a lane change or an abort."""
        ego = self.vehicle
        return float(ego.speed) * math.cos(float(ego.heading)) >= float(ego.min_lane_change_speed)

    def _crossed_into_target_lane(self) -> bool:
        lane = self.road.network.get_lane(self.target_lane_index)
        _, lateral = lane.local_coordinates(self.vehicle.position)
        return abs(lateral) <= float(self.config["lane_width"]) / 2

    def _abort(self, reason: str) -> None:
        self.vehicle.abort_lane_change()
        self.phase = "aborting"
        self.lane_change_aborts += 1
        self.abort_reasons.append(reason)

    # ------------------------------------------------------------------ the longitudinal guard
    def guard_bound(self) -> float:
        """Upper bound [m/s^2] the safety guard puts on the ego's acceleration command.

        Beyond the paper (config ``safety_guard``, on by default; ``None`` turns it off): an
        adaptive-cruise-style layer under the learned modules, as every automated vehicle has. The
        bound is the Intelligent Driver Model's acceleration with an unbounded desired speed,
        ``a_max (1 - (s*/s)^2)``, ``s* = s_0 + max(0, v T + v dv / (2 sqrt(a_max b)))`` (``s`` the
        bumper-to-bumper gap, ``dv`` the closing speed, ``a_max`` the action box's upper bound),
        towards the front vehicle of the ego's lane and, while a lane change or an abort runs, of
        both lanes involved. Far from any vehicle it is ``a_max`` (no constraint); it never goes
        below the action box's lower bound. Interventions are counted in
        ``info["guard_interventions"]``.
        """
        guard = self.config["safety_guard"]
        low, high = (float(v) for v in self.config["acceleration_range"])
        ego = self.vehicle
        lanes = {self.leader_lane_index}
        if self.phase in ("executing", "aborting"):
            lanes |= {self.ego_lane_index, self.target_lane_index}
        v = float(ego.speed)
        t_headway = float(guard["time_headway"])
        s0 = float(guard["minimum_gap"])
        b = float(guard["comfort_deceleration"])
        bound = high
        for lane_index in lanes:
            front, _ = self.road.neighbour_vehicles(ego, lane_index)
            if front is None:
                continue
            gap = self._longitudinal(lane_index, front) - self._longitudinal(lane_index, ego)
            gap -= (float(ego.LENGTH) + float(front.LENGTH)) / 2
            closing = v - float(front.speed)
            s_star = s0 + max(0.0, v * t_headway + v * closing / (2.0 * math.sqrt(high * b)))
            a = low if gap <= 0 else high * (1.0 - (s_star / gap) ** 2)
            bound = min(bound, max(a, low))
        return bound

    # ------------------------------------------------------------------ execution rules
    @property
    def manoeuvre_duration(self) -> float:
        """t of eq. (5) [s]: the running manoeuvre's duration, else the nominal one.

        The nominal duration is what the ego plans for a lane change from rest at its lane centre
        (``lane_change_duration`` if set, else the ego's comfort policy), computed once per episode.
        """
        reference = getattr(self.vehicle, "reference", None)
        if reference is not None:
            return float(reference.duration)
        return self._nominal_duration

    def gap_is_safe(self) -> bool:
        """Whether the target gap admits the lane change now (the start rule, from eq. (5)-(6)).

        For each pair of vehicles that shares a lane during the manoeuvre (ego behind the target
        leader, target follower behind the ego), the clearance c (bumper to bumper) and its
        constant-speed prediction over the manoeuvre duration t (eq. (5)'s t) must both be at least
        ``d_0 + tau_g * v_rear``: eq. (5)'s minimum distance d_0 plus a time gap ``tau_g``
        (``lane_change_time_gap``, 0.5 s). For the leader in the lane being left only ``d_0`` is
        required, over the first half of t. Absent (or unperceived) vehicles impose nothing.

        ``tau_g`` is not eq. (5)'s reaction time tau (1 s): the IDM traffic keeps 1.5 s headways, so
        with 1 s required on both sides almost no gap between two IDM vehicles could take the ego
        (``docs/paper-mapping.md`` has the measured trade-off).
        """
        m = self.measurements
        length = float(self.vehicle.LENGTH)
        tau = float(self.config["lane_change_time_gap"])
        d0 = float(self.config["minimum_distance"])
        t = self.manoeuvre_duration

        def clear(c: float, v_rear: float, v_front: float, horizon: float, required: float) -> bool:
            return min(c, c + (v_front - v_rear) * horizon) >= required

        if m.target_present and not clear(m.dx_target - length, m.v_ego, m.v_target, t, d0 + tau * m.v_ego):
            return False
        if m.follower_present and not clear(
            m.dx_follow - length, m.v_follow, m.v_ego, t, d0 + tau * m.v_follow
        ):
            return False
        if m.leader_present and not clear(m.dx_leader - length, m.v_ego, m.v_leader, t / 2, d0):
            return False
        return m.dx_follow > 0 and m.dx_target > 0

    def gap_became_unsafe(self) -> bool:
        """The abort rule: during the first half of the lateral motion (the ego's centre has not
        crossed into the target lane), abort if the predicted clearance to the target leader or
        the target follower over the remaining manoeuvre time drops below ``d_0``."""
        ego = self.vehicle
        if self._crossed_into_target_lane():
            return False  # committed: already in the target lane
        reference = ego.reference
        remaining = max(0.0, float(reference.t_t) - float(ego.time)) if reference is not None else 0.0
        m = self.measurements
        length = float(ego.LENGTH)
        d0 = float(self.config["minimum_distance"])
        if m.follower_present:
            c = m.dx_follow - length
            if min(c, c + (m.v_ego - m.v_follow) * remaining) < d0:
                return True
        if m.target_present:
            c = m.dx_target - length
            if min(c, c + (m.v_target - m.v_ego) * remaining) < d0:
                return True
        return False

    def _update_phase(self) -> None:
        ego = self.vehicle
        if ego.crashed:
            return
        if self.phase == "adjusting" and self._can_plan() and self.gap_is_safe():
            ego.start_lane_change(self.target_lane_index)
            self.phase = "executing"
            if not self.lane_change_started:
                self.lane_change_start_step = self.control_steps
            self.lane_change_started = True
        elif self.phase == "executing":
            if ego.lane_change_state == "completed":
                self.phase = "completed"
                self.lane_change_completed = True
                self._completed_now = True
                self.lane_change_end_step = self.control_steps
                self.leader_lane_index = self.target_lane_index
            elif self.config["abort_unsafe_lane_change"] and self._can_plan() and self.gap_became_unsafe():
                self._abort("unsafe gap")
        elif self.phase == "aborting" and ego.lane_change_state == "aborted":
            self.phase = "adjusting" if self.decision == 1 else "following"

    # ------------------------------------------------------------------ rewards
    def _rewards(self, action: Any) -> dict[str, float]:
        """Every reward term of eq. (4)-(13) for the current state (copied to ``info["rewards"]``)."""
        m = self.measurements
        c = self.config
        tau, a, d_t, d0 = (
            float(c[k])
            for k in ("reaction_time", "braking_deceleration", "safety_threshold", "minimum_distance")
        )
        d_ego = rewards.desired_following_distance(m.v_ego, tau, a, d_t)
        cf_dis, cf_dv, r_c = rewards.car_following_reward(
            m.dx_leader, d_ego, m.v_ego, m.v_leader, c["car_following_reward_weights"]
        )
        ga_dis, ga_dv, r_a = rewards.gap_adjustment_reward(
            m.dx_leader,
            m.dx_target,
            m.dx_follow,
            m.v_ego,
            m.v_leader,
            m.v_target,
            c["gap_adjustment_reward_weights"],
            m.follower_present,
        )
        d_target = rewards.desired_target_distance(
            m.v_ego, m.dx_target, m.v_target, self.manoeuvre_duration, tau, d0
        )
        common = {
            "d_ego": d_ego,
            "dx_leader": m.dx_leader,
            "v_ego": m.v_ego,
            "v_leader": m.v_leader,
            "d_target": d_target,
            "d_gap": m.d_gap,
            "v_target": m.v_target,
            "weights": c["decision_reward_weights"],
        }
        crashed_now = bool(self.vehicle.crashed) and not self._crashed_before
        comfort = rewards.comfort_reward(m.a_ego, self._previous_acceleration, c["comfort_reward_weights"])
        return {
            "car_following_distance": cf_dis,  # eq. (8)
            "car_following_speed": cf_dv,  # eq. (9)
            "car_following": r_c,  # eq. (10)
            "gap_adjustment_distance": ga_dis,  # eq. (11)
            "gap_adjustment_speed": ga_dv,  # eq. (12)
            "gap_adjustment": r_a,  # eq. (13)
            "desired_following_distance": d_ego,  # eq. (6)
            "desired_target_distance": d_target,  # eq. (5)
            "decision_not_now": rewards.decision_reward(0, **common),  # eq. (4), a_I = 0
            "decision_now": rewards.decision_reward(1, **common),  # eq. (4), a_I = 1
            "comfort": comfort,  # not in the paper, see rewards.comfort_reward
            "collision": float(c["collision_reward"]) if crashed_now else 0.0,
            "lane_change": float(c["lane_change_reward"]) if self._completed_now else 0.0,
        }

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
        return float(self.vehicle.position[0]) >= float(self.config["segment_length"])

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
            "action": copy.deepcopy(action),
            "lane_index": self.vehicle.lane_index,
            "lane_change_started": self.lane_change_started,
            "lane_change_completed": self.lane_change_completed,
            "lane_change_phase": self.phase,
            "lane_change_aborts": self.lane_change_aborts,
            "lane_change_abort_reasons": list(self.abort_reasons),
            "guard_active": self.guard_active,
            "guard_interventions": self.guard_interventions,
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
