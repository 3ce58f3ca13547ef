"""highway-env's ``IDMVehicle`` (IDM + MOBIL lane changes) in Python floats: its methods as functions.

highway-env evaluates every traffic vehicle's decision with numpy on scalars (``np.clip``,
``np.power``, ``np.dot`` on 2-vectors, a lane's ``local_coordinates`` building arrays): on its own
highway about three quarters of an env step. The functions here compute the same quantities with
``math`` on floats wherever the lane involved is a ``StraightLane`` and the object involved uses
highway-env's own method, and call highway-env's method everywhere else (a curved or sine lane, a
lane end handing over to the next road, an ego class with its own ``lane_distance_to``...). They
agree with the stock methods to rounding (``tests/test_idm_twins.py`` runs both on the same states,
MOBIL decisions included).

- :func:`act` is ``IDMVehicle.act`` (``follow_road``, ``change_lane_policy`` with :func:`mobil`,
  ``steering_control``, IDM :func:`acceleration` on the current and the target lane).
- :func:`step` is ``IDMVehicle.step`` (timer, then ``Vehicle.step``: kinematic bicycle, lane update).
- :func:`fast_path_ok` says whether a class still runs the stock methods these reproduce; a subclass
  that overrides any of them (highway-env's ``LinearVehicle`` family overrides ``acceleration``)
  keeps its own code. :class:`~highway_lc_hrl.road.FastRoad` calls :func:`act` / :func:`step` for
  the vehicles that pass; the vehicles stay highway-env's own class.

The helpers (:func:`not_zero`, :func:`clip`, :func:`wrap_to_pi`, :func:`straight_coordinates`,
:func:`world_velocity`, :func:`straight_steering`, :func:`integrate`) are shared with
:class:`~highway_lc_hrl.vehicle.LaneKeepingIDMVehicle`'s fast path. The IDM laws themselves live in
:mod:`highway_lc_hrl.vehicle.laws`.
"""

from __future__ import annotations

import math
from typing import Any

from highway_env.road.lane import StraightLane
from highway_env.road.road import LaneIndex
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import RoadObject

from highway_lc_hrl.vehicle.laws import bicycle_step, idm_acceleration, idm_desired_gap

__all__ = [
    "REPRODUCED",
    "acceleration",
    "act",
    "clip",
    "desired_gap",
    "fast_path_ok",
    "integrate",
    "lane_distance",
    "mobil",
    "not_zero",
    "step",
    "straight_coordinates",
    "straight_steering",
    "update_lane",
    "world_velocity",
    "wrap_to_pi",
]

_TWO_PI = 2.0 * math.pi
#: ``speed * direction``: highway-env's ``RoadObject.velocity`` and ``Vehicle.velocity``.
_STANDARD_VELOCITY = (RoadObject.velocity, Vehicle.velocity)
_QUARTER_PI = math.pi / 4.0

#: ``IDMVehicle`` members whose stock implementation :func:`act` and :func:`step` reproduce.
REPRODUCED: tuple[str, ...] = (
    "act",
    "step",
    "follow_road",
    "change_lane_policy",
    "mobil",
    "acceleration",
    "desired_gap",
    "steering_control",
    "lane_distance_to",
    "clip_actions",
    "on_state_update",
    "velocity",
    "direction",
)


def fast_path_ok(cls: type) -> bool:
    """Whether ``cls`` is an ``IDMVehicle`` running every stock method in :data:`REPRODUCED`."""
    return issubclass(cls, IDMVehicle) and all(
        getattr(cls, name) is getattr(IDMVehicle, name) for name in REPRODUCED
    )


# ============================================================================ scalar helpers


def not_zero(x: float, eps: float = 1e-2) -> float:
    """Float twin of ``highway_env.utils.not_zero``."""
    if abs(x) > eps:
        return x
    return eps if x >= 0 else -eps


def clip(x: float, low: float, high: float) -> float:
    """Float twin of ``np.clip`` on a scalar: ``min(max(x, low), high)``."""
    return min(max(x, low), high)


def wrap_to_pi(x: float) -> float:
    """Float twin of ``highway_env.utils.wrap_to_pi`` [rad]."""
    return ((x + math.pi) % _TWO_PI) - math.pi


def straight_coordinates(lane: StraightLane, x: float, y: float) -> tuple[float, float]:
    """(longitudinal, lateral) coordinates [m] of the world point (x, y) [m] on a straight lane."""
    dx = x - float(lane.start[0])
    dy = y - float(lane.start[1])
    d0 = float(lane.direction[0])
    d1 = float(lane.direction[1])
    return dx * d0 + dy * d1, dx * -d1 + dy * d0


def world_velocity(obj: Any) -> tuple[float, float]:
    """World velocity [m/s] of a road object, without building a numpy array when it is standard."""
    if type(obj).velocity in _STANDARD_VELOCITY:
        speed = float(obj.speed)
        heading = float(obj.heading)
        return speed * math.cos(heading), speed * math.sin(heading)
    vx, vy = obj.velocity
    return float(vx), float(vy)


def _direction(obj: Any) -> tuple[float, float]:
    """Unit heading vector of a road object (``RoadObject.direction``)."""
    if type(obj).direction is RoadObject.direction:
        heading = float(obj.heading)
        return math.cos(heading), math.sin(heading)
    d0, d1 = obj.direction
    return float(d0), float(d1)


def _position(obj: Any) -> tuple[float, float]:
    x, y = obj.position.tolist()
    return x, y


def _sign(x: int | float) -> int:
    """``np.sign`` of a lane id difference."""
    return (x > 0) - (x < 0)


# ============================================================================ lateral control


def straight_steering(vehicle: Any, lane_heading: float, lateral: float) -> float:
    """``ControlledVehicle.steering_control`` towards a straight lane, in floats [rad].

    :param vehicle: the controlled vehicle (its speed, heading and gains are read).
    :param lane_heading: the lane's heading, ``float(lane.heading)`` [rad].
    :param lateral: the vehicle's lateral coordinate on the lane [m].
    """
    # clip and not_zero written out (this runs for every traffic vehicle at every step; the same
    # comparisons, so the same numbers)
    speed = float(vehicle.speed)
    nz_speed = speed if abs(speed) > 1e-2 else (1e-2 if speed >= 0 else -1e-2)
    ratio = -vehicle.KP_LATERAL * lateral / nz_speed
    heading_command = math.asin(min(max(ratio, -1.0), 1.0))
    heading_ref = lane_heading + min(max(heading_command, -_QUARTER_PI), _QUARTER_PI)
    heading_rate_command = vehicle.KP_HEADING * (
        ((heading_ref - float(vehicle.heading) + math.pi) % _TWO_PI) - math.pi
    )
    slip = vehicle.LENGTH / 2 / nz_speed * heading_rate_command
    slip_angle = math.asin(min(max(slip, -1.0), 1.0))
    steering_angle = math.atan(2 * math.tan(slip_angle))
    limit = vehicle.MAX_STEERING_ANGLE
    return min(max(steering_angle, -limit), limit)


def _steering(vehicle: Any, target_lane_index: LaneIndex) -> float:
    lane = vehicle.road.network.get_lane(target_lane_index)
    if type(lane) is not StraightLane:
        return float(vehicle.steering_control(target_lane_index))
    x, y = _position(vehicle)
    return straight_steering(vehicle, float(lane.heading), straight_coordinates(lane, x, y)[1])


# ============================================================================ IDM


def lane_distance(ego: Any, other: Any) -> float:
    """``ego.lane_distance_to(other)`` [m]: signed distance along ego's lane (``other`` given)."""
    lane = ego.lane
    if type(ego).lane_distance_to is not RoadObject.lane_distance_to or type(lane) is not StraightLane:
        return float(ego.lane_distance_to(other))
    ox, oy = _position(other)
    ex, ey = _position(ego)
    return straight_coordinates(lane, ox, oy)[0] - straight_coordinates(lane, ex, ey)[0]


def desired_gap(driver: Any, ego: Any, front: Any) -> float:
    """``driver.desired_gap(ego, front)`` (projected): IDM's s* [m] with ``driver``'s parameters.

    :param driver: the IDM vehicle whose parameters apply.
    :param ego: the vehicle whose gap is wanted (any road object).
    :param front: its leader.
    """
    speed = float(ego.speed)
    d0, d1 = _direction(ego)
    evx, evy = world_velocity(ego)
    fvx, fvy = world_velocity(front)
    dv = (evx - fvx) * d0 + (evy - fvy) * d1
    return idm_desired_gap(
        speed,
        dv,
        driver.DISTANCE_WANTED + speed * driver.TIME_WANTED,
        driver.COMFORT_ACC_MAX,
        -driver.COMFORT_ACC_MIN,
    )


def acceleration(driver: Any, ego: Any, front: Any = None) -> float:
    """``driver.acceleration(ego_vehicle=ego, front_vehicle=front)``: IDM [m/s^2].

    As highway-env, ``driver``'s parameters apply to ``ego`` (any vehicle, or ``None``: 0).

    :param driver: the IDM vehicle whose parameters apply.
    :param ego: the vehicle whose acceleration is wanted.
    :param front: its leader, or ``None``.
    """
    if not ego or not isinstance(ego, Vehicle):
        return 0.0
    target_speed = float(getattr(ego, "target_speed", 0))
    lane = ego.lane
    if lane and lane.speed_limit is not None:
        target_speed = clip(target_speed, 0.0, float(lane.speed_limit))
    speed = float(ego.speed)
    if not front:
        return idm_acceleration(
            speed, abs(not_zero(target_speed)), None, 0.0, driver.COMFORT_ACC_MAX, driver.DELTA
        )
    return idm_acceleration(
        speed,
        abs(not_zero(target_speed)),
        not_zero(lane_distance(ego, front)),
        desired_gap(driver, ego, front),
        driver.COMFORT_ACC_MAX,
        driver.DELTA,
    )


# ============================================================================ MOBIL


def mobil(vehicle: Any, lane_index: LaneIndex) -> bool:
    """``IDMVehicle.mobil``: whether MOBIL recommends the lane change to ``lane_index``."""
    road = vehicle.road
    new_preceding, new_following = road.neighbour_vehicles(vehicle, lane_index)
    new_following_a = acceleration(vehicle, new_following, new_preceding)
    new_following_pred_a = acceleration(vehicle, new_following, vehicle)
    if new_following_pred_a < -vehicle.LANE_CHANGE_MAX_BRAKING_IMPOSED:
        return False
    old_preceding, old_following = road.neighbour_vehicles(vehicle)
    self_pred_a = acceleration(vehicle, vehicle, new_preceding)
    route = vehicle.route
    if route and route[0][2] is not None:
        target_id = vehicle.target_lane_index[2]
        if _sign(lane_index[2] - target_id) != _sign(route[0][2] - target_id):
            return False
        if self_pred_a < -vehicle.LANE_CHANGE_MAX_BRAKING_IMPOSED:
            return False
        return True
    self_a = acceleration(vehicle, vehicle, old_preceding)
    old_following_a = acceleration(vehicle, old_following, vehicle)
    old_following_pred_a = acceleration(vehicle, old_following, old_preceding)
    jerk = (
        self_pred_a
        - self_a
        + vehicle.POLITENESS
        * (new_following_pred_a - new_following_a + old_following_pred_a - old_following_a)
    )
    return not jerk < vehicle.LANE_CHANGE_MIN_ACC_GAIN


def _reachable(vehicle: Any, lane: Any) -> bool:
    """``lane.is_reachable_from(vehicle.position)``."""
    if type(lane) is not StraightLane:
        return bool(lane.is_reachable_from(vehicle.position))
    if lane.forbidden:
        return False
    x, y = _position(vehicle)
    s, lateral = straight_coordinates(lane, x, y)
    return abs(lateral) <= 2 * float(lane.width) and 0 <= s < lane.length + lane.VEHICLE_LENGTH


def change_lane_policy(vehicle: Any) -> None:
    """``IDMVehicle.change_lane_policy``: abort a conflicting lane change, or decide one by MOBIL."""
    road = vehicle.road
    if vehicle.lane_index != vehicle.target_lane_index:
        if vehicle.lane_index[:2] == vehicle.target_lane_index[:2]:
            target = vehicle.target_lane_index
            for v in road.vehicles:
                if (
                    v is not vehicle
                    and v.lane_index != target
                    and isinstance(v, ControlledVehicle)
                    and v.target_lane_index == target
                ):
                    d = lane_distance(vehicle, v)
                    d_star = desired_gap(vehicle, vehicle, v)
                    if 0 < d < d_star:
                        vehicle.target_lane_index = vehicle.lane_index
                        break
        return
    if not vehicle.LANE_CHANGE_DELAY < vehicle.timer:
        return
    vehicle.timer = 0
    network = road.network
    for lane_index in network.side_lanes(vehicle.lane_index):
        if not _reachable(vehicle, network.get_lane(lane_index)):
            continue
        if abs(float(vehicle.speed)) < 1:
            continue
        if mobil(vehicle, lane_index):
            vehicle.target_lane_index = lane_index


def _follow_road(vehicle: Any) -> None:
    """``ControlledVehicle.follow_road``: highway-env's own call when the lane may end here."""
    lane = vehicle.road.network.get_lane(vehicle.target_lane_index)
    if type(lane) is StraightLane:
        x, y = _position(vehicle)
        if straight_coordinates(lane, x, y)[0] <= lane.length - lane.VEHICLE_LENGTH / 2:
            return
    vehicle.follow_road()


# ============================================================================ act and step


def act(vehicle: Any) -> None:
    """``IDMVehicle.act`` for ``vehicle`` (a vehicle whose class passes :func:`fast_path_ok`)."""
    if vehicle.crashed:
        return
    _follow_road(vehicle)
    if vehicle.enable_lane_change:
        change_lane_policy(vehicle)
    limit = vehicle.MAX_STEERING_ANGLE
    steering = clip(_steering(vehicle, vehicle.target_lane_index), -limit, limit)
    road = vehicle.road
    front, _ = road.neighbour_vehicles(vehicle, vehicle.lane_index)
    command = acceleration(vehicle, vehicle, front)
    if vehicle.lane_index != vehicle.target_lane_index:
        front, _ = road.neighbour_vehicles(vehicle, vehicle.target_lane_index)
        command = min(command, acceleration(vehicle, vehicle, front))
    command = clip(command, -vehicle.ACC_MAX, vehicle.ACC_MAX)
    Vehicle.act(vehicle, {"steering": steering, "acceleration": command})


def integrate(vehicle: Any, dt: float) -> None:
    """``Vehicle.step`` between ``clip_actions`` and ``on_state_update``: the kinematic bicycle over
    ``dt`` [s], then the impact of a collision. The caller updates the lane.
    """
    position = vehicle.position
    x, y = position.tolist()
    x, y, heading, speed, _, _, _ = bicycle_step(
        x,
        y,
        float(vehicle.heading),
        float(vehicle.speed),
        vehicle.action["steering"],
        vehicle.action["acceleration"],
        vehicle.LENGTH,
        dt,
    )
    position[0] = x
    position[1] = y
    if vehicle.impact is not None:
        position += vehicle.impact
        vehicle.crashed = True
        vehicle.impact = None
    vehicle.heading = heading
    vehicle.speed = speed


def update_lane(vehicle: Any) -> None:
    """``Vehicle.on_state_update``, through the road's float ``closest_lane_index`` when it has one."""
    road = vehicle.road
    finder = getattr(road, "closest_lane_index", None) if road else None
    if finder is None:
        Vehicle.on_state_update(vehicle)
        return
    x, y = _position(vehicle)
    vehicle.lane_index = finder(x, y, float(vehicle.heading))
    vehicle.lane = road.network.get_lane(vehicle.lane_index)
    if road.record_history:
        vehicle.history.appendleft(vehicle.create_from(vehicle))


def step(vehicle: Any, dt: float) -> None:
    """``IDMVehicle.step``: the lane-change timer, then ``Vehicle.step`` (see :func:`integrate`).

    :param vehicle: a vehicle whose class passes :func:`fast_path_ok`.
    :param dt: integration step [s].
    """
    vehicle.timer += dt
    vehicle.clip_actions()
    integrate(vehicle, dt)
    update_lane(vehicle)
