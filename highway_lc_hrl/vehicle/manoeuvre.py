"""The manoeuvre state every ego exposes: idle, changing lanes, completed, aborting, aborted.

:class:`ManoeuvreState` is mixed into each ego class (our
:class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo` and the baselines'
:class:`~highway_lc_hrl.vehicle.baseline_egos.TrackedEgo`), so that the executor, the metrics
recorder, the telemetry and the viewer read the same attributes with the same meaning whoever
drives: :attr:`~ManoeuvreState.lane_change_state`, ``lane_change_active``, ``origin_lane_index``,
``requested_lane_index``, ``lane_change_start_time`` and ``lane_change_end_time``. The egos differ
only in *when* a manoeuvre begins, turns into an abort and settles; they record it through
:meth:`~ManoeuvreState.begin_manoeuvre`, :meth:`~ManoeuvreState.begin_abort` and
:meth:`~ManoeuvreState.settle_manoeuvre`.
"""

from __future__ import annotations

from enum import StrEnum

from highway_env.road.road import LaneIndex

__all__ = ["LANE_CHANGE_STATES", "LaneChangeState", "ManoeuvreState"]


class LaneChangeState(StrEnum):
    """Values of :attr:`ManoeuvreState.lane_change_state` (equal to their strings)."""

    IDLE = "idle"
    ACTIVE = "active"
    COMPLETED = "completed"
    ABORTING = "aborting"
    ABORTED = "aborted"


#: Values of :attr:`ManoeuvreState.lane_change_state`.
LANE_CHANGE_STATES: tuple[str, ...] = tuple(s.value for s in LaneChangeState)


class ManoeuvreState:
    """Mixin: the manoeuvre state of an ego (see the module docstring).

    The vehicle class calls :meth:`init_manoeuvre_state` in its constructor and advances
    :attr:`time` [s] in its ``step``. No constructor of its own, so that it mixes into highway-env's
    vehicle classes without touching their ``__init__`` chain.
    """

    #: Simulated time of this vehicle [s], advanced by the vehicle's ``step``.
    time: float
    #: Lane the current (or last) manoeuvre started from.
    origin_lane_index: LaneIndex | None
    #: Lane the current (or last) manoeuvre goes to.
    requested_lane_index: LaneIndex | None
    #: Start / settle time of the current or last manoeuvre [s] (aborts included).
    lane_change_start_time: float | None
    lane_change_end_time: float | None
    _state: LaneChangeState

    def init_manoeuvre_state(self) -> None:
        """Idle, no manoeuvre yet, at time 0 s."""
        self.time = 0.0
        self.origin_lane_index = None
        self.requested_lane_index = None
        self.lane_change_start_time = None
        self.lane_change_end_time = None
        self._state = LaneChangeState.IDLE

    @property
    def lane_change_state(self) -> str:
        """One of ``"idle"`` (lane keeping, no manoeuvre yet), ``"active"`` (changing lanes),
        ``"completed"`` (settled in the requested lane; lane keeping there), ``"aborting"``
        (returning to the lane of origin) and ``"aborted"`` (settled back in it)."""
        return self._state

    @property
    def lane_change_active(self) -> bool:
        """Whether a lane change or an abort is being executed."""
        return self._state in (LaneChangeState.ACTIVE, LaneChangeState.ABORTING)

    @property
    def lane_change_completed(self) -> bool:
        """Whether the last lane change ended settled in the requested lane (until the next one)."""
        return self._state == LaneChangeState.COMPLETED

    @property
    def lane_change_aborted(self) -> bool:
        """Whether the last lane change was aborted and the ego settled back (until the next one)."""
        return self._state == LaneChangeState.ABORTED

    def begin_manoeuvre(self, origin: LaneIndex | None, requested: LaneIndex) -> None:
        """A lane change from ``origin`` to ``requested`` starts now (state ``active``).

        :param origin: the lane of origin (kept when a withdrawn manoeuvre is re-attempted).
        :param requested: the lane changed to.
        """
        self.origin_lane_index = origin
        self.requested_lane_index = requested
        self._state = LaneChangeState.ACTIVE
        self.lane_change_start_time = self.time
        self.lane_change_end_time = None

    def begin_abort(self) -> None:
        """The running lane change turns back to the lane of origin (state ``aborting``)."""
        self._state = LaneChangeState.ABORTING

    def settle_manoeuvre(self) -> None:
        """The running manoeuvre has settled now: ``completed`` after a lane change, ``aborted``
        after an abort."""
        self._state = (
            LaneChangeState.COMPLETED if self._state == LaneChangeState.ACTIVE else LaneChangeState.ABORTED
        )
        self.lane_change_end_time = self.time
