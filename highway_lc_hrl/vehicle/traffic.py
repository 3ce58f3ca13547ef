"""Surrounding traffic: highway-env's IDM that keeps its lane, with a float-math fast path.

:class:`LaneKeepingIDMVehicle` is a true :class:`highway_env.vehicle.behavior.IDMVehicle` with lane
changes disabled. On straight lanes it evaluates the very same IDM and lateral laws as its parent
with ``math`` on Python floats instead of numpy on scalars (about 10x cheaper per call); everywhere
else (curved lanes, a lane end that hands over to a next road, a subclass that overrides the
control laws) it defers to the parent. The two agree to rounding (see ``tests/test_fast_road.py``).
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

import numpy as np
from highway_env.road.lane import StraightLane
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Obstacle

from highway_lc_hrl.vehicle.idm_twins import (
    acceleration,
    clip,
    integrate,
    not_zero,
    straight_coordinates,
    straight_steering,
    update_lane,
    world_velocity,
)
from highway_lc_hrl.vehicle.laws import idm_acceleration, idm_desired_gap, stopping_acceleration

#: Methods whose parent implementation the fast path reproduces. A subclass overriding any of them
#: gets the parent's (numpy) code path, so that its override is honoured.
_REPRODUCED = ("acceleration", "desired_gap", "steering_control", "follow_road", "change_lane_policy")
#: Geometry members the own-lane IDM (``_own_lane_acceleration``) reads in their stock form.
_GEOMETRY = ("velocity", "direction", "lane_distance_to")


@runtime_checkable
class ScriptableTraffic(Protocol):
    """What the stress events (:mod:`highway_lc_hrl.envs.events`) script on a traffic vehicle: an
    acceleration override [m/s^2] (``None``: its own model drives), its desired time headway
    ``TIME_WANTED`` [s] and its ``target_lane_index`` (a lane change when it differs from its lane).

    :class:`LaneKeepingIDMVehicle` has them; so has a co-simulated vehicle that forwards them to
    its simulator (:class:`highway_lc_hrl.sumo.road.SumoVehicle`).
    """

    acceleration_override: float | None
    TIME_WANTED: float
    target_lane_index: Any


class LaneKeepingIDMVehicle(IDMVehicle):
    """An IDM vehicle that never changes lane (section IV.A: "always travel on its lane") and never
    reverses.

    Longitudinal behaviour is highway-env's IDM unchanged (``COMFORT_ACC_MAX`` 3 m/s^2,
    ``COMFORT_ACC_MIN`` -5 m/s^2, ``TIME_WANTED`` 1.5 s, ``DISTANCE_WANTED`` 10 m, ``DELTA`` 4);
    the desired speed is the initial speed unless ``target_speed`` is given. One departure: it
    stops at 0 m/s instead of reversing (:attr:`MIN_SPEED`). As in the parent, the
    desired speed is capped by the lane's ``speed_limit`` [m/s]: the scenario builds lanes whose
    limit is at least the fastest initial speed, so that 136 km/h traffic does not brake to the
    limit.

    :param road: the road the vehicle drives on.
    :param position: world position [m].
    :param heading: heading [rad].
    :param speed: speed [m/s].
    :param target_lane_index: the lane to follow; defaults to the closest lane.
    :param target_speed: IDM desired speed [m/s]; defaults to ``speed``.
    :param route: highway-env route, unused on a single segment.
    :param enable_lane_change: must be ``False``; this class exists to keep its lane.
    :param timer: highway-env's lane-change timer [s], kept for ``create_from`` compatibility.
    """

    heading: float
    speed: float
    impact: np.ndarray | None
    #: Scripted acceleration [m/s^2] for stress scenarios, or ``None``. A negative override (a hard
    #: brake) gives ``min(override, IDM)``: IDM can only make it harder. A positive one (an aggressive
    #: driver closing a gap) is applied unless IDM asks for braking harder than
    #: ``LANE_CHANGE_MAX_BRAKING_IMPOSED`` (2 m/s^2), in which case IDM's command is kept.
    acceleration_override: float | None = None
    #: Lowest speed [m/s]. highway-env's ``Vehicle`` allows -40: its IDM, told to brake at a
    #: standstill (a car stopped too close behind another), drives backwards, up to -4 m/s measured
    #: in ``cut-in`` episodes. Traffic on a highway does not reverse: with 0 a braking step stops at
    #: 0 within the frame (as the scripted brakes and the ego do). A subclass that sets a negative
    #: value gets highway-env's reversing IDM back.
    MIN_SPEED: float = 0.0

    #: Whether this class still uses the control laws the float fast path reproduces; computed once
    #: per class at class creation (see ``__init_subclass__``), never mutated afterwards.
    FAST_PATH: bool = True
    #: Whether the fast path may also specialise the IDM call to the vehicle's own straight lane
    #: (its own ``velocity``, ``direction`` and ``lane_distance_to`` are highway-env's); computed
    #: once per class like :attr:`FAST_PATH`.
    OWN_LANE_IDM: bool = True

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.FAST_PATH = all(
            getattr(cls, name) is getattr(LaneKeepingIDMVehicle, name) for name in _REPRODUCED
        )
        cls.OWN_LANE_IDM = all(getattr(cls, name) is getattr(Vehicle, name) for name in _GEOMETRY)

    def __init__(
        self,
        road: Any,
        position: Any,
        heading: float = 0,
        speed: float = 0,
        target_lane_index: Any = None,
        target_speed: float | None = None,
        route: Any = None,
        enable_lane_change: bool = False,
        timer: float | None = None,
    ) -> None:
        if enable_lane_change:
            raise ValueError(
                "LaneKeepingIDMVehicle never changes lane (enable_lane_change=True given); "
                "use highway_env.vehicle.behavior.IDMVehicle for MOBIL lane changes"
            )
        super().__init__(
            road,
            position,
            heading=heading,
            speed=speed,
            target_lane_index=target_lane_index,
            target_speed=target_speed,
            route=route,
            enable_lane_change=False,
            timer=timer,
        )

    # ------------------------------------------------------------------ control
    def act(self, action: dict | str | None = None) -> None:
        """IDM longitudinal control and lane-centre steering, as ``IDMVehicle.act``.

        :param action: ignored, as in the parent: the vehicle decides on its own.
        """
        if self.crashed:
            return
        lane = self.lane
        if not self.FAST_PATH or self.lane_index != self.target_lane_index or type(lane) is not StraightLane:
            super().act(action)
            self._apply_override()
            return
        x, y = self.position.tolist()
        s, lat = straight_coordinates(lane, x, y)
        if s > lane.length - lane.VEHICLE_LENGTH / 2:
            # The lane ends here: highway-env's follow_road may hand over to a next road.
            super().act(action)
            self._apply_override()
            return
        limit = self.MAX_STEERING_ANGLE
        steering = clip(straight_steering(self, float(lane.heading), lat), -limit, limit)
        front, _ = self.road.neighbour_vehicles(self, self.lane_index)
        if self.OWN_LANE_IDM:
            command = self._own_lane_acceleration(lane, s, front)
        else:
            command = acceleration(self, self, front)
        command = clip(command, -self.ACC_MAX, self.ACC_MAX)
        Vehicle.act(self, {"steering": steering, "acceleration": command})
        self._apply_override()

    def _own_lane_acceleration(self, lane: StraightLane, s: float, front: Any) -> float:
        """``idm_twins.acceleration(self, self, front)`` on its own straight lane, whose longitudinal
        coordinate ``s`` [m] the caller has (:meth:`own_lane_idm` on the lane's numbers) [m/s^2]."""
        if not front:
            return self.own_lane_idm(lane.speed_limit, s, None, 0.0)
        fx, fy = front.position.tolist()
        front_s, _ = straight_coordinates(lane, fx, fy)
        return self.own_lane_idm(lane.speed_limit, s, front, front_s)

    def own_lane_idm(self, speed_limit: float | None, s: float, front: Any, front_s: float) -> float:
        """``idm_twins.acceleration(self, self, front)`` on the vehicle's own straight lane: the same
        operations in the same order, without the generic function's checks (valid while
        :attr:`OWN_LANE_IDM` holds). :class:`~highway_lc_hrl.road.FastRoad` calls it with the lane's
        numbers from its lane table, the vehicle's own ``act`` through ``_own_lane_acceleration``.

        :param speed_limit: the lane's ``speed_limit`` [m/s], ``None`` for none.
        :param s: the vehicle's longitudinal coordinate on the lane [m].
        :param front: its leader on the lane, or ``None``.
        :param front_s: the leader's longitudinal coordinate on the lane [m] (unused without one).
        :return: the IDM acceleration [m/s^2], before the ``ACC_MAX`` clip.
        """
        target_speed = float(self.target_speed)
        if speed_limit is not None:
            target_speed = clip(target_speed, 0.0, float(speed_limit))
        target_speed = abs(not_zero(target_speed))
        speed = float(self.speed)
        if not front:
            return idm_acceleration(speed, target_speed, None, 0.0, self.COMFORT_ACC_MAX, self.DELTA)
        heading = float(self.heading)
        d0, d1 = math.cos(heading), math.sin(heading)
        fvx, fvy = world_velocity(front)
        closing = (speed * d0 - fvx) * d0 + (speed * d1 - fvy) * d1
        desired = idm_desired_gap(
            speed,
            closing,
            self.DISTANCE_WANTED + speed * self.TIME_WANTED,
            self.COMFORT_ACC_MAX,
            -self.COMFORT_ACC_MIN,
        )
        return idm_acceleration(
            speed, target_speed, not_zero(front_s - s), desired, self.COMFORT_ACC_MAX, self.DELTA
        )

    def _apply_override(self) -> None:
        override = self.acceleration_override
        if override is None:
            return
        idm = float(self.action["acceleration"])
        if override < 0:
            self.action["acceleration"] = min(float(override), idm)
        elif idm >= -self.LANE_CHANGE_MAX_BRAKING_IMPOSED:
            self.action["acceleration"] = float(override)

    # ------------------------------------------------------------------ dynamics
    def step(self, dt: float) -> None:
        """``IDMVehicle.step`` (timer, then the kinematic bicycle of ``Vehicle.step``) in floats,
        braking limited to stop at 0 (see :attr:`MIN_SPEED`).

        :param dt: integration step [s].
        """
        self.timer += dt
        self.clip_actions()
        if self.MIN_SPEED >= 0.0 or self.acceleration_override is not None:
            # braking stops the car within the frame, it never reverses; a scripted brake (a stress
            # event) stops even a subclass that allows reversing
            self.action["acceleration"] = stopping_acceleration(
                self.action["acceleration"], float(self.speed), dt
            )
        integrate(self, dt)
        self.on_state_update()

    def on_state_update(self) -> None:
        """Refresh the lane index, through the road's fast closest-lane search when it has one."""
        update_lane(self)


class StalledCar(Obstacle):
    """A stopped car: highway-env's static ``Obstacle`` with a car's footprint (the
    ``stalled_vehicle`` stress event).

    :param road: the road.
    :param position: centre position [m].
    :param heading: heading [rad].
    """

    LENGTH: float = 5.0
    WIDTH: float = 2.0

    def __init__(self, road: Any, position: Any, heading: float = 0.0) -> None:
        super().__init__(road, position, heading=heading, speed=0.0)
