"""The baselines' egos: highway-env controlled vehicles that change lane on their own.

:class:`MobilEgo` (highway-env's ``IDMVehicle`` with MOBIL, routed to the target lane) and
:class:`MetaActionEgo` (highway-env's ``MDPVehicle``, driven by meta-actions) are the egos of the
baseline envs (:mod:`highway_lc_hrl.envs.baselines`). Both share :class:`TrackedEgo`: manoeuvre
tracking with the :class:`~highway_lc_hrl.vehicle.manoeuvre.ManoeuvreState` API of our
:class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo`, actuator saturation and telemetry.

A manoeuvre *starts* on the frame the ego's ``target_lane_index`` first differs from the lane it
keeps and *completes* when its centre is within 0.05 m of the target lane's centre line with a
heading within 0.01 rad of the lane's (the settle rule of ``PurePursuitEgo``'s defaults); it is
*aborted* when the target lane is set back to the lane of origin before that.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from highway_env.road.road import LaneIndex
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle, MDPVehicle
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.control.pure_pursuit import wrap_angle
from highway_lc_hrl.vehicle.laws import bicycle_rates
from highway_lc_hrl.vehicle.manoeuvre import LaneChangeState, ManoeuvreState
from highway_lc_hrl.vehicle.telemetry import EgoTelemetry

__all__ = [
    "SETTLE_HEADING_ERROR",
    "SETTLE_LATERAL_ERROR",
    "MetaActionEgo",
    "MobilEgo",
    "TrackedEgo",
    "lane_tuple",
]

#: Settle rule of a manoeuvre, the same as :class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo`'s
#: defaults: lateral distance to the target lane centre [m] and heading error [rad].
SETTLE_LATERAL_ERROR = 0.05
SETTLE_HEADING_ERROR = 0.01


def lane_tuple(index: Any) -> LaneIndex:
    """A lane index as a plain ``(str, str, int)`` tuple (highway-env mixes tuples and numpy ints).

    :param index: a lane index ``(from node, to node, lane id)``.
    """
    return (str(index[0]), str(index[1]), int(index[2]))


class TrackedEgo(ManoeuvreState, Vehicle):
    """Manoeuvre tracking, actuator saturation and telemetry for a highway-env controlled ego.

    Mixed in before a highway-env vehicle class (``class MobilEgo(TrackedEgo, IDMVehicle)``); the
    subclass calls :meth:`init_tracking` at the end of its constructor. The attributes and
    properties are those of :class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo` that the env, the
    metrics recorder and the viewer read.
    """

    #: Lane-change duration [s] reported by :meth:`planned_lane_change_duration` (t of eq. (5), used
    #: in the ``desired_target_distance`` term of ``info["rewards"]`` only): about what highway-env's
    #: lane-centre controller takes to pass the settle test (1.7-2.0 s measured on nominal seeds).
    NOMINAL_LANE_CHANGE_DURATION: ClassVar[float] = 2.0
    MIN_SPEED: float = 0.0

    target_lane_index: LaneIndex
    position: np.ndarray
    heading: float
    speed: float
    crashed: bool
    action: dict[str, float]
    road: Any

    def init_tracking(
        self,
        acceleration_range: Sequence[float] | None,
        telemetry: bool,
        settle_lateral_error: float = SETTLE_LATERAL_ERROR,
        settle_heading_error: float = SETTLE_HEADING_ERROR,
    ) -> None:
        """Set up the tracking state.

        :param acceleration_range: (min, max) longitudinal acceleration [m/s^2] every command is
            saturated to, or ``None``.
        :param telemetry: record an :class:`EgoTelemetry` every frame.
        :param settle_lateral_error: settle tolerance on the lateral offset [m].
        :param settle_heading_error: settle tolerance on the heading [rad].
        """
        self.acceleration_range: tuple[float, float] | None = (
            None
            if acceleration_range is None
            else (float(acceleration_range[0]), float(acceleration_range[1]))
        )
        self.settle_lateral_error = float(settle_lateral_error)
        self.settle_heading_error = float(settle_heading_error)
        self.telemetry: EgoTelemetry | None = EgoTelemetry() if telemetry else None
        self.init_manoeuvre_state()  # the ManoeuvreState API; the time [s] advanced by step
        #: The lane the ego keeps when no manoeuvre runs.
        self.kept_lane_index: LaneIndex = lane_tuple(self.target_lane_index)
        #: Number of manoeuvres withdrawn before they settled.
        self.aborts = 0
        self._command = 0.0
        self.target_point: tuple[float, float] = (float(self.position[0]), float(self.position[1]))

    # ------------------------------------------------------------------ the ego API
    @property
    def reference(self) -> None:
        """No planned reference path: highway-env's controllers steer towards a lane centre."""
        return None

    @property
    def acceleration_command(self) -> float:
        """The last longitudinal command after saturation [m/s^2] (the observation's ``a_ego``)."""
        return self._command

    def planned_lane_change_duration(self, target_lane_index: LaneIndex) -> float:
        """Nominal manoeuvre duration [s] (:attr:`NOMINAL_LANE_CHANGE_DURATION`).

        :param target_lane_index: the lane (unused: highway-env's controller plans no duration).
        """
        return float(self.NOMINAL_LANE_CHANGE_DURATION)

    # ------------------------------------------------------------------ control and dynamics
    def act(self, action: Any = None) -> None:
        """The parent's ``act``, then the longitudinal command saturated to ``acceleration_range``.

        :param action: whatever the parent accepts (``None``, a meta-action name).
        """
        super().act(action)
        a = float(self.action.get("acceleration", 0.0))
        if self.acceleration_range is not None:
            a = min(max(a, self.acceleration_range[0]), self.acceleration_range[1])
        self.action["acceleration"] = a
        if not self.crashed:
            self._command = a

    def _track_command(self) -> None:
        """Start, redirect or withdraw a manoeuvre when ``act`` changed ``target_lane_index``."""
        target = lane_tuple(self.target_lane_index)
        state = self._state
        if state in (LaneChangeState.IDLE, LaneChangeState.COMPLETED, LaneChangeState.ABORTED):
            if target != self.kept_lane_index:
                self.begin_manoeuvre(self.kept_lane_index, target)
        elif state == LaneChangeState.ACTIVE:
            if target == self.origin_lane_index:
                self.begin_abort()
                self.aborts += 1
            elif target != self.requested_lane_index:
                self.requested_lane_index = target  # e.g. a second LANE_LEFT during the change
        elif state == LaneChangeState.ABORTING and target != self.origin_lane_index:
            self.begin_manoeuvre(self.origin_lane_index, target)  # a new attempt

    def _lane_frame(self) -> tuple[Any, float, float]:
        lane = self.road.network.get_lane(self.target_lane_index)
        s, r = lane.local_coordinates(self.position)
        return lane, float(s), float(r)

    def _track_settle(self) -> None:
        if not self.lane_change_active:
            return
        lane, s, r = self._lane_frame()
        heading_error = wrap_angle(float(self.heading) - float(lane.heading_at(s)))
        if abs(r) <= self.settle_lateral_error and abs(heading_error) <= self.settle_heading_error:
            self.settle_manoeuvre()
            self.kept_lane_index = lane_tuple(self.target_lane_index)

    def step(self, dt: float) -> None:
        """The parent's integration step, with manoeuvre tracking and the telemetry record.

        :param dt: integration step [s].
        """
        self._track_command()
        self.clip_actions()  # idempotent; the parent calls it again
        heading0, speed0 = float(self.heading), float(self.speed)
        delta = float(self.action["steering"])
        acceleration = float(self.action["acceleration"])
        super().step(dt)
        self.time += dt
        self._track_settle()
        lane, s, _ = self._lane_frame()
        reference = lane.position(s, 0.0)
        look = lane.position(s + float(self.speed) * ControlledVehicle.TAU_PURSUIT, 0.0)
        self.target_point = (float(look[0]), float(look[1]))
        if self.telemetry is not None:
            _, vx, vy, yaw_rate = bicycle_rates(speed0, heading0, delta, float(self.LENGTH))
            self.telemetry.record(
                t=self.time,
                x=float(self.position[0]),
                y=float(self.position[1]),
                heading=float(self.heading),
                speed=float(self.speed),
                frame_heading=heading0,
                vx=vx,
                vy=vy,
                steering=delta,
                acceleration=acceleration,
                yaw_rate=yaw_rate,
                dt=dt,
                ref_x=float(reference[0]),
                ref_y=float(reference[1]),
                target_x=self.target_point[0],
                target_y=self.target_point[1],
                state=self._state,
            )


class MobilEgo(TrackedEgo, IDMVehicle):
    """highway-env's ``IDMVehicle`` with MOBIL lane changes, routed to a target lane.

    highway-env's IDM (``COMFORT_ACC_MAX`` 3 m/s^2, ``COMFORT_ACC_MIN`` -5 m/s^2, ``TIME_WANTED``
    1.5 s, ``DISTANCE_WANTED`` 10 m) and MOBIL (politeness 0, ``LANE_CHANGE_MAX_BRAKING_IMPOSED``
    2 m/s^2, evaluated every ``LANE_CHANGE_DELAY`` = 1 s) unchanged. With a route whose first lane
    index names the target lane, MOBIL only considers changes towards it and accepts one when
    neither the new follower nor the ego would have to brake harder than 2 m/s^2 (highway-env's
    ``IDMVehicle.mobil``). The change is steered by highway-env's lane-centre controller
    (``ControlledVehicle.steering_control``).

    :param road: the road.
    :param position: centre position [m].
    :param heading: heading [rad].
    :param speed: speed [m/s].
    :param target_lane_index: the lane the ego starts in (and keeps until MOBIL changes it).
    :param route_lane: lane id MOBIL is routed to (the target lane).
    :param target_speed: IDM desired speed [m/s].
    :param acceleration_range: actuator bounds [m/s^2] or ``None``.
    :param telemetry: record an :class:`EgoTelemetry` every frame.
    """

    def __init__(
        self,
        road: Any,
        position: Any,
        heading: float = 0.0,
        speed: float = 0.0,
        *,
        target_lane_index: LaneIndex,
        route_lane: int,
        target_speed: float,
        acceleration_range: Sequence[float] | None = None,
        telemetry: bool = False,
    ) -> None:
        route = [(target_lane_index[0], target_lane_index[1], int(route_lane))]
        IDMVehicle.__init__(
            self,
            road,
            position,
            heading=heading,
            speed=speed,
            target_lane_index=target_lane_index,
            target_speed=target_speed,
            route=route,
            enable_lane_change=True,
        )
        self.init_tracking(acceleration_range, telemetry)


class MetaActionEgo(TrackedEgo, MDPVehicle):
    """highway-env's ``MDPVehicle``: meta-actions set a target lane and a target speed on a grid,
    highway-env's proportional controllers track them.

    :param road: the road.
    :param position: centre position [m].
    :param heading: heading [rad].
    :param speed: speed [m/s].
    :param target_lane_index: the lane the ego starts in.
    :param target_speeds: the speed grid of ``FASTER`` / ``SLOWER`` [m/s].
    :param acceleration_range: actuator bounds [m/s^2] or ``None``.
    :param telemetry: record an :class:`EgoTelemetry` every frame.
    """

    def __init__(
        self,
        road: Any,
        position: Any,
        heading: float = 0.0,
        speed: float = 0.0,
        *,
        target_lane_index: LaneIndex,
        target_speeds: Sequence[float],
        acceleration_range: Sequence[float] | None = None,
        telemetry: bool = False,
    ) -> None:
        MDPVehicle.__init__(
            self,
            road,
            position,
            heading=heading,
            speed=speed,
            target_lane_index=target_lane_index,
            target_speeds=np.asarray(target_speeds, dtype=np.float64),
        )
        self.init_tracking(acceleration_range, telemetry)
