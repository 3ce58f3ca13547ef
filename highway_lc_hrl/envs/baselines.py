"""The baseline envs: a highway-env controlled ego on the lane-change scenario.

- :class:`IDMMobilLaneChangeEnv` (``idm-mobil-lane-change-v0``): the ego is highway-env's own
  ``IDMVehicle`` with MOBIL lane changes (:class:`~highway_lc_hrl.vehicle.baseline_egos.MobilEgo`),
  given the incentive to reach the target lane through highway-env's route mechanism (MOBIL then
  only checks its safety criterion), and highway-env's own lateral controller executes the change.
  Its action space is ``Discrete(1)``: the ego drives itself.
- :class:`FlatLaneChangeEnv` (``flat-lane-change-v0``): the ego is highway-env's ``MDPVehicle``
  (:class:`~highway_lc_hrl.vehicle.baseline_egos.MetaActionEgo`) driven by highway-env's discrete
  meta-actions (``LANE_LEFT``, ``IDLE``, ``LANE_RIGHT``, ``FASTER``, ``SLOWER``), one every
  ``decision_period`` control steps, for an end-to-end learner (``train/flat_dqn.py`` trains SB3's
  DQN on it). Reward: ``target_lane_reward`` when the lane change into the target lane completes,
  ``collision_reward`` on a crash and ``-time_penalty`` per second (the keys of
  :data:`~highway_lc_hrl.envs.config.FLAT_LANE_CHANGE_KEYS`).

Both envs subclass :class:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv`: same road, scenario
sampling (the same seed gives the same initial scene as ``lane-change-v0``), traffic, stress events,
observation (eq. (1), :class:`~highway_lc_hrl.envs.observation.LaneChangeObservation`), info keys and
config keys. Only the ego differs; its manoeuvre state
(:class:`~highway_lc_hrl.vehicle.manoeuvre.ManoeuvreState`) is that of our ego, so the phases,
``lane_change_*`` info keys, the metrics and the per-frame telemetry (``record_trajectory=True``)
mean the same for every agent. Both egos saturate their longitudinal acceleration at
``acceleration_range``, the actuator bounds our agents act within.

Config keys that only our executor reads (``lane_change_duration``, ``abort_unsafe_lane_change``)
have no effect in these two envs. The ids are registered with the package's others
(:data:`highway_lc_hrl.registration.BASELINE_ENV_IDS`); the legacy module
:mod:`highway_lc_hrl.baselines` re-exports everything here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from highway_lc_hrl.envs.action import MetaAction, NoAction, ParsedAction
from highway_lc_hrl.envs.base import LaneChangeBaseEnv
from highway_lc_hrl.envs.config import flat_lane_change_config
from highway_lc_hrl.envs.config_types import FlatLaneChangeConfig
from highway_lc_hrl.envs.scenario import VehicleSpec
from highway_lc_hrl.envs.validation import validate_flat_lane_change_config
from highway_lc_hrl.safety.executor import LaneChangeExecutor
from highway_lc_hrl.safety.settings import Phase
from highway_lc_hrl.vehicle.baseline_egos import MetaActionEgo, MobilEgo, TrackedEgo, lane_tuple

__all__ = ["ExternalEgoEnv", "FlatLaneChangeEnv", "IDMMobilLaneChangeEnv", "ObservedManoeuvre"]


class ObservedManoeuvre(LaneChangeExecutor):
    """The executor of an ego that changes lane on its own (:class:`MobilEgo`, :class:`MetaActionEgo`).

    Decisions and the guard do not apply (the ego, or its meta-actions, decide and drive); the
    phase follows the ego's manoeuvre state at the end of every control step: ``following`` (idle,
    or settled after an abort), ``executing`` (``active``), ``aborting``, ``completed`` (settled in
    the target lane). A change that settles in another lane (two lanes over, with three lanes)
    returns to ``following`` there and is not a completed lane change. The corridor, the lane
    claims and the fault attribution are those of every other agent.
    """

    def apply_decision(self, decision: int, new: bool = True) -> None:
        """Unused: the ego (or the meta-actions) decide."""
        self.decision = int(decision)

    def command(self, acceleration: float, previous: float | None = None) -> float:
        """Unused by these egos (their action carries no acceleration): ``acceleration`` unchanged."""
        self.guard_active = False
        return acceleration

    def update(self, control_step: int) -> None:
        """Follow the ego's manoeuvre state (see the class docstring)."""
        ego: Any = self.ego
        self.completed_now = False
        self.lane_change_aborts = int(ego.aborts)
        while len(self.abort_reasons) < self.lane_change_aborts:
            self.abort_reasons.append("controller")
        if ego.crashed:
            return
        if ego.lane_change_start_time is not None and not self.lane_change_started:
            self.lane_change_started = True
            # The ego starts at a frame; at policy_frequency == simulation_frequency (the default)
            # that is a control-step boundary and start_step / policy_frequency is its time exactly.
            self.lane_change_start_step = round(
                float(ego.lane_change_start_time) * self.settings.policy_frequency
            )
        state = ego.lane_change_state
        if state == "active":
            self.phase = Phase.EXECUTING
        elif state == "aborting":
            self.phase = Phase.ABORTING
        elif state == "completed" and self.phase != Phase.COMPLETED:
            if lane_tuple(ego.kept_lane_index) == lane_tuple(self.target):
                self.phase = Phase.COMPLETED
                self.lane_change_completed = True
                self.completed_now = True
                self.lane_change_end_step = control_step
                self.leader_lane = self.target
            else:
                self.phase = Phase.FOLLOWING
                self.leader_lane = lane_tuple(ego.kept_lane_index)
        elif state in ("idle", "aborted"):
            self.phase = Phase.FOLLOWING


class ExternalEgoEnv(LaneChangeBaseEnv):
    """A lane-change env whose ego is a highway-env controlled vehicle (see the module docstring).

    The phases follow the ego's manoeuvre state at the end of every control step: ``following``
    (idle, or settled after an abort), ``executing`` (``active``), ``aborting``, ``completed``
    (settled in the target lane). A change that settles in another lane (two lanes over, with
    three lanes) returns to ``following`` there and is not a completed lane change.
    """

    ENDS_ON_LANE_CHANGE: ClassVar[bool] = True
    EXECUTOR_CLASS: ClassVar[type[LaneChangeExecutor]] = ObservedManoeuvre

    def _ego_kwargs(self, spec: VehicleSpec) -> dict[str, Any]:
        raise NotImplementedError

    def _ego_class(self) -> type[TrackedEgo]:
        raise NotImplementedError

    def _make_ego(self, spec: VehicleSpec) -> Any:
        position, heading = self.spawn_pose(spec)
        return self._ego_class()(
            self.road,
            position,
            heading=heading,
            speed=spec.speed,
            target_lane_index=self.lane_index(spec.lane),
            acceleration_range=self.config["acceleration_range"],
            telemetry=self.config["record_trajectory"],
            **self._ego_kwargs(spec),
        )


class IDMMobilLaneChangeEnv(ExternalEgoEnv):
    """``idm-mobil-lane-change-v0``: highway-env's IDM + MOBIL ego (:class:`MobilEgo`), routed to
    the target lane, desired speed ``speed_limit`` (40 m/s if None). Action ``Discrete(1)``.

    Reward (not a metric): ``collision_reward`` on a crash plus ``lane_change_reward`` on completion.
    """

    ACTION_TYPE = NoAction

    def _ego_class(self) -> type[TrackedEgo]:
        return MobilEgo

    def _ego_kwargs(self, spec: VehicleSpec) -> dict[str, Any]:
        return {
            "route_lane": self.config["target_lane"],
            "target_speed": float(self.config["speed_limit"] or 40.0),
        }

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        return terms["collision"] + terms["lane_change"]


class FlatLaneChangeEnv(ExternalEgoEnv):
    """``flat-lane-change-v0``: one learner drives end to end with highway-env's meta-actions.

    Action ``Discrete(5)`` (:class:`MetaAction`: 0 ``LANE_LEFT``, 1 ``IDLE``, 2 ``LANE_RIGHT``,
    3 ``FASTER``, 4 ``SLOWER``), applied to the :class:`MetaActionEgo` and held for
    ``decision_period`` control steps (1 s by default, the decision layer's period; highway-env's
    ``highway-v0`` also takes a meta-action per second). The macro step ends early on termination or
    truncation. Observation: ``lane-change-v0``'s. Reward per env step: the sum over its control
    steps of ``collision_reward`` (on the crash), ``target_lane_reward`` (on completion of the lane
    change into the target lane) and ``-time_penalty / policy_frequency``. ``info["rewards"]`` holds
    the terms of the last control step, ``info["macro_steps"]`` the control steps taken.

    Extra config keys: :data:`~highway_lc_hrl.envs.config.FLAT_LANE_CHANGE_KEYS`.
    """

    ACTION_TYPE = MetaAction
    action_type: MetaAction
    config: FlatLaneChangeConfig

    @classmethod
    def default_config(cls) -> dict:
        """``lane-change-v0``'s keys plus :data:`~highway_lc_hrl.envs.config.FLAT_LANE_CHANGE_KEYS`."""
        return flat_lane_change_config()

    def configure(self, config: dict | None) -> None:
        """As the base env, and checks the extra keys.

        :param config: keys to change (highway-env style).
        :raises ValueError: for a bad ``target_lane_reward``, ``time_penalty`` or ``target_speeds``
            (checked on the merged config first: nothing is changed then).
        """
        base = self.pending_config if self.pending_config is not None else self.config
        validate_flat_lane_change_config({**base, **(config or {})})
        super().configure(config)

    def _ego_class(self) -> type[TrackedEgo]:
        return MetaActionEgo

    def _ego_kwargs(self, spec: VehicleSpec) -> dict[str, Any]:
        return {"target_speeds": [float(v) for v in self.config["target_speeds"]]}

    def _task_reward(self, terms: Mapping[str, float]) -> float:
        reward = terms["collision"] - self.config["time_penalty"] / self.config["policy_frequency"]
        if self._executor().completed_now:
            reward += self.config["target_lane_reward"]
        return reward

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One meta-action held for up to ``decision_period`` control steps.

        :param action: a meta-action index in ``[0, 5)``.
        :raises ValueError: for an invalid action.
        """
        if self.road is None or self.vehicle is None:
            raise RuntimeError("call reset() before step()")
        meta = self.action_type.meta_action(action)
        total = 0.0
        terminated = truncated = False
        taken = 0
        for i in range(self.config["decision_period"]):
            if i == 0:
                ego: Any = self.vehicle
                ego.act(meta)  # as highway-env: the meta-action on the first frame only
            self._control_step(ParsedAction(None, None))
            total += self._reward(action)
            taken += 1
            terminated = self._is_terminated()
            truncated = self._is_truncated() and not terminated
            if terminated or truncated:
                break
        obs = self.observation_type.observe()
        info = self._info(obs, action)
        info["macro_steps"] = taken
        info["meta_action"] = meta
        if self.render_mode == "human":
            self.render()
        return obs, total, terminated, truncated, info
