"""The env's read-only view of its episode's lane-change executor: phase, decision, counters, rules.

:class:`ExecutorView` is a mixin of :class:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv`: each
property reads ``env.executor`` (a :class:`~highway_lc_hrl.safety.executor.LaneChangeExecutor`,
built at every reset), so a user or a policy can ask the env rather than reach into the executor.
"""

from __future__ import annotations

from typing import ClassVar

from highway_env.road.road import LaneIndex

from highway_lc_hrl.safety.executor import LaneChangeExecutor
from highway_lc_hrl.safety.settings import Phase

__all__ = ["ExecutorView"]


class ExecutorView:
    """The executor's state and rules, read through the env (a mixin)."""

    #: Phase and decision at reset (set by each task env).
    INITIAL_PHASE: ClassVar[str]
    executor: LaneChangeExecutor | None

    def _executor(self) -> LaneChangeExecutor:
        if self.executor is None:
            raise RuntimeError("call reset() first: the executor is built at every reset")
        return self.executor

    @property
    def phase(self) -> str:
        """The lane-change phase (one of :data:`PHASES`); the initial one before the first reset."""
        return self.INITIAL_PHASE if self.executor is None else self.executor.phase.value

    @property
    def decision(self) -> int:
        """The last decision a_I (the initial phase's before the first decision)."""
        if self.executor is None:
            return 1 if self.INITIAL_PHASE == Phase.ADJUSTING else 0
        return self.executor.decision

    @property
    def leader_lane_index(self) -> LaneIndex:
        """Lane whose front vehicle is "the leader": the ego lane, the target lane once changed."""
        return self._executor().leader_lane

    @property
    def lane_change_started(self) -> bool:
        """Whether a lane change has started in this episode."""
        return self._executor().lane_change_started

    @property
    def lane_change_completed(self) -> bool:
        """Whether the lane change completed in this episode."""
        return self._executor().lane_change_completed

    @property
    def lane_change_aborts(self) -> int:
        """Number of aborted lane changes in this episode."""
        return self._executor().lane_change_aborts

    @property
    def abort_reasons(self) -> list[str]:
        """Why each abort happened (``withdrawn``, ``unsafe gap``, ``cut-in``, ...)."""
        return self._executor().abort_reasons

    @property
    def guard_active(self) -> bool:
        """Whether the guard lowered the last acceleration command."""
        return self._executor().guard_active

    @property
    def guard_interventions(self) -> int:
        """Control steps of this episode on which the guard lowered the command."""
        return self._executor().guard_interventions

    @property
    def lane_change_start_step(self) -> int | None:
        """Control step at which the first execution started."""
        return self._executor().lane_change_start_step

    @property
    def lane_change_end_step(self) -> int | None:
        """Control step at which the lane change completed."""
        return self._executor().lane_change_end_step

    def gap_is_safe(self) -> bool:
        """The executor's start rule now (:meth:`LaneChangeExecutor.gap_is_safe`)."""
        return self._executor().gap_is_safe()

    def start_refusal(self) -> str | None:
        """Which part of the start rule refuses the lane change now, ``None`` if it admits it
        (:meth:`~highway_lc_hrl.safety.rules.SafetyRules.start_refusal`)."""
        return self._executor().start_refusal()

    def gap_became_unsafe(self) -> bool:
        """The executor's paper-side abort rule now (:meth:`LaneChangeExecutor.gap_became_unsafe`)."""
        return self._executor().gap_became_unsafe()

    def guard_bound(self) -> float:
        """The executor's guard bound now [m/s^2] (:meth:`LaneChangeExecutor.guard_bound`)."""
        return self._executor().guard_bound()

    @property
    def manoeuvre_duration(self) -> float:
        """t of eq. (5) [s] (:attr:`LaneChangeExecutor.manoeuvre_duration`)."""
        return self._executor().manoeuvre_duration
