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

from highway_lc_hrl.vehicle.laws import bicycle_step, idm_acceleration, idm_desired_gap, stopping_acceleration

_TWO_PI = 2.0 * math.pi
_QUARTER_PI = math.pi / 4.0


def _not_zero(x: float, eps: float = 1e-2) -> float:
    """Float twin of ``highway_env.utils.not_zero``."""
    if abs(x) > eps:
        return x
    return eps if x >= 0 else -eps


def _clip(x: float, low: float, high: float) -> float:
    """Float twin of ``np.clip`` on a scalar: ``min(max(x, low), high)``."""
    return min(max(x, low), high)


def _wrap_to_pi(x: float) -> float:
    """Float twin of ``highway_env.utils.wrap_to_pi``."""
    return ((x + math.pi) % _TWO_PI) - math.pi


def _straight_coordinates(lane: StraightLane, x: float, y: float) -> tuple[float, float]:
    """(longitudinal, lateral) coordinates [m] of a world point on a straight lane."""
    dx = x - float(lane.start[0])
    dy = y - float(lane.start[1])
    d0 = float(lane.direction[0])
    d1 = float(lane.direction[1])
    return dx * d0 + dy * d1, dx * -d1 + dy * d0


def _velocity(vehicle: Any) -> tuple[float, float]:
    """World velocity [m/s] of a road object, without building a numpy array when possible."""
    if type(vehicle).velocity is Vehicle.velocity:
        speed = float(vehicle.speed)
        heading = float(vehicle.heading)
        return speed * math.cos(heading), speed * math.sin(heading)
    vx, vy = vehicle.velocity
    return float(vx), float(vy)


#: Methods whose parent implementation the fast path reproduces. A subclass overriding any of them
#: gets the parent's (numpy) code path, so that its override is honoured.
_REPRODUCED = ("acceleration", "desired_gap", "steering_control", "follow_road", "change_lane_policy")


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
    """An IDM vehicle that never changes lane (section IV.A: "always travel on its lane").

    Longitudinal behaviour is highway-env's IDM unchanged (``COMFORT_ACC_MAX`` 3 m/s^2,
    ``COMFORT_ACC_MIN`` -5 m/s^2, ``TIME_WANTED`` 1.5 s, ``DISTANCE_WANTED`` 10 m, ``DELTA`` 4);
    the desired speed is the initial speed unless ``target_speed`` is given. As in the parent, the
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

    #: Whether this class still uses the control laws the float fast path reproduces; computed once
    #: per class at class creation (see ``__init_subclass__``), never mutated afterwards.
    FAST_PATH: bool = True

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.FAST_PATH = all(
            getattr(cls, name) is getattr(LaneKeepingIDMVehicle, name) for name in _REPRODUCED
        )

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
        s, lat = _straight_coordinates(lane, x, y)
        if s > lane.length - lane.VEHICLE_LENGTH / 2:
            # The lane ends here: highway-env's follow_road may hand over to a next road.
            super().act(action)
            self._apply_override()
            return
        steering = _clip(
            self._straight_steering(lane, lat), -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE
        )
        front, _ = self.road.neighbour_vehicles(self, self.lane_index)
        acceleration = self._idm_acceleration(lane, s, front)
        acceleration = _clip(acceleration, -self.ACC_MAX, self.ACC_MAX)
        Vehicle.act(self, {"steering": steering, "acceleration": acceleration})
        self._apply_override()

    def _apply_override(self) -> None:
        override = self.acceleration_override
        if override is None:
            return
        idm = float(self.action["acceleration"])
        if override < 0:
            self.action["acceleration"] = min(float(override), idm)
        elif idm >= -self.LANE_CHANGE_MAX_BRAKING_IMPOSED:
            self.action["acceleration"] = float(override)

    def _straight_steering(self, lane: StraightLane, lateral: float) -> float:
        """``ControlledVehicle.steering_control`` on a straight lane, in floats [rad]."""
        speed = float(self.speed)
        lateral_speed_command = -self.KP_LATERAL * lateral
        heading_command = math.asin(_clip(lateral_speed_command / _not_zero(speed), -1.0, 1.0))
        heading_ref = float(lane.heading) + _clip(heading_command, -_QUARTER_PI, _QUARTER_PI)
        heading_rate_command = self.KP_HEADING * _wrap_to_pi(heading_ref - float(self.heading))
        slip_angle = math.asin(_clip(self.LENGTH / 2 / _not_zero(speed) * heading_rate_command, -1.0, 1.0))
        steering_angle = math.atan(2 * math.tan(slip_angle))
        return _clip(steering_angle, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE)

    def _idm_acceleration(self, lane: StraightLane, s: float, front: Any) -> float:
        """``IDMVehicle.acceleration`` for this vehicle on a straight lane, in floats [m/s^2]."""
        speed = float(self.speed)
        target_speed = float(self.target_speed)
        if lane.speed_limit is not None:
            target_speed = _clip(target_speed, 0.0, float(lane.speed_limit))
        if not front:
            return idm_acceleration(
                speed, abs(_not_zero(target_speed)), None, 0.0, self.COMFORT_ACC_MAX, self.DELTA
            )
        fx, fy = front.position.tolist()
        d = _straight_coordinates(lane, fx, fy)[0] - s
        heading = float(self.heading)
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        fvx, fvy = _velocity(front)
        dv = (speed * cos_h - fvx) * cos_h + (speed * sin_h - fvy) * sin_h
        d_star = idm_desired_gap(
            speed,
            dv,
            self.DISTANCE_WANTED + speed * self.TIME_WANTED,
            self.COMFORT_ACC_MAX,
            -self.COMFORT_ACC_MIN,
        )
        return idm_acceleration(
            speed, abs(_not_zero(target_speed)), _not_zero(d), d_star, self.COMFORT_ACC_MAX, self.DELTA
        )

    # ------------------------------------------------------------------ dynamics
    def step(self, dt: float) -> None:
        """``IDMVehicle.step`` (timer, then the kinematic bicycle of ``Vehicle.step``) in floats.

        :param dt: integration step [s].
        """
        self.timer += dt
        self.clip_actions()
        if self.acceleration_override is not None:
            # a scripted brake (a stress event) stops the car within the frame, it never reverses
            self.action["acceleration"] = stopping_acceleration(
                self.action["acceleration"], float(self.speed), dt
            )
        position = self.position
        x, y = position.tolist()
        x, y, heading, speed, _, _, _ = bicycle_step(
            x,
            y,
            float(self.heading),
            float(self.speed),
            self.action["steering"],
            self.action["acceleration"],
            self.LENGTH,
            dt,
        )
        position[0] = x
        position[1] = y
        if self.impact is not None:
            position += self.impact
            self.crashed = True
            self.impact = None
        self.heading = heading
        self.speed = speed
        self.on_state_update()

    def on_state_update(self) -> None:
        """Refresh the lane index, through the road's fast closest-lane search when it has one."""
        road = self.road
        finder = getattr(road, "closest_lane_index", None) if road else None
        if finder is None:
            super().on_state_update()
            return
        x, y = self.position.tolist()
        self.lane_index = finder(x, y, float(self.heading))
        self.lane = road.network.get_lane(self.lane_index)
        if road.record_history:
            self.history.appendleft(self.create_from(self))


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
