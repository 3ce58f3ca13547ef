"""The laws written once (highway_lc_hrl.vehicle.laws): IDM and the kinematic bicycle, against
highway-env and against values worked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.control import pure_pursuit_steering, pure_pursuit_steering_sin
from highway_lc_hrl.vehicle.laws import (
    bicycle_rates,
    bicycle_step,
    even_stopping_acceleration,
    idm_acceleration,
    idm_desired_gap,
    recovery_travel,
    stopping_acceleration,
)


def test_even_stopping_by_hand() -> None:
    # 25 m/s to rest in 100 m: -625 / 200; to 5 m/s: -(625 - 25) / 200
    assert even_stopping_acceleration(25.0, 100.0) == pytest.approx(-3.125)
    assert even_stopping_acceleration(25.0, 100.0, final_speed=5.0) == pytest.approx(-3.0)
    assert even_stopping_acceleration(1.0, 10.0, final_speed=1.5) == pytest.approx(0.0625)  # speeding up


def test_idm_by_hand() -> None:
    # v = 20, v0 = 40, delta = 4: free term 2 (1 - 1/16) = 1.875.
    assert idm_acceleration(20.0, 40.0, None, 0.0, 2.0, 4.0) == pytest.approx(1.875, abs=1e-15)
    # s* = (2 + 20 * 1.5) + 20 * 5 / (2 sqrt(2 * 2)) = 32 + 25 = 57; s = 57: 1.875 - 2 = -0.125.
    s_star = idm_desired_gap(20.0, 5.0, 2.0 + 20.0 * 1.5, 2.0, 2.0)
    assert s_star == pytest.approx(57.0, abs=1e-12)
    assert idm_acceleration(20.0, 40.0, 57.0, s_star, 2.0, 4.0) == pytest.approx(-0.125, abs=1e-12)
    # An unbounded desired speed leaves the free term a; a negative speed counts as standing still.
    assert idm_acceleration(50.0, None, None, 0.0, 2.0, 4.0) == 2.0
    assert idm_acceleration(-3.0, 40.0, None, 0.0, 2.0, 4.0) == 2.0


def test_idm_is_highway_envs_idm() -> None:
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [1000.0, 0.0], speed_limit=None))
    road = Road(net)
    ego = IDMVehicle(road, [100.0, 0.0], speed=27.0, target_speed=33.0)
    front = Vehicle(road, [140.0, 0.0], speed=22.0)
    road.vehicles += [ego, front]
    stock = ego.acceleration(ego, front)
    s_star = idm_desired_gap(
        27.0,
        27.0 - 22.0,
        ego.DISTANCE_WANTED + 27.0 * ego.TIME_WANTED,
        ego.COMFORT_ACC_MAX,
        -ego.COMFORT_ACC_MIN,
    )
    ours = idm_acceleration(27.0, 33.0, 40.0, s_star, ego.COMFORT_ACC_MAX, ego.DELTA)
    assert ours == pytest.approx(stock, abs=1e-12)
    assert ours < 0.0  # 40 m at 5 m/s closing is too close: it brakes


@pytest.mark.parametrize("steering", [0.0, 0.05, -0.3, 1.0])
def test_bicycle_step_is_highway_envs_vehicle_step(steering: float) -> None:
    vehicle = Vehicle(None, [3.0, -1.0], heading=0.2, speed=25.0)
    vehicle.MAX_SPEED, vehicle.MIN_SPEED = 1e3, -1e3  # no speed clipping in the comparison
    vehicle.action = {"steering": steering, "acceleration": 1.5}
    ours = bicycle_step(3.0, -1.0, 0.2, 25.0, steering, 1.5, vehicle.LENGTH, 0.1)
    vehicle.step(0.1)
    np.testing.assert_allclose(
        ours[:4],
        [*vehicle.position, vehicle.heading, vehicle.speed],
        atol=1e-12,
    )


def test_bicycle_by_hand() -> None:
    # Straight ahead: no slip, no yaw, v along the heading.
    slip, vx, vy, yaw_rate = bicycle_rates(10.0, math.pi / 2, 0.0, 5.0)
    assert (slip, yaw_rate) == (0.0, 0.0)
    assert vx == pytest.approx(0.0, abs=1e-12) and vy == pytest.approx(10.0)
    # tan(delta) = 2: beta = atan(1) = pi/4, yaw rate = v sin(pi/4) / 2.5.
    slip, _, _, yaw_rate = bicycle_rates(10.0, 0.0, math.atan(2.0), 5.0)
    assert slip == pytest.approx(math.pi / 4) and yaw_rate == pytest.approx(10.0 * math.sqrt(0.5) / 2.5)


def test_eq18_sin_form_is_the_angle_form() -> None:
    for alpha in (-1.0, -0.2, 0.0, 0.3, 1.2):
        assert pure_pursuit_steering_sin(math.sin(alpha), 12.0, 5.0) == pure_pursuit_steering(
            alpha, 12.0, 5.0
        )
    # sin(alpha) = 0.3, l_d = 10, L = 5: atan(2 * 5 * 0.3 / 10) = atan(0.3).
    assert pure_pursuit_steering_sin(0.3, 10.0, 5.0) == pytest.approx(math.atan(0.3))


def test_stopping_acceleration_stops_at_zero_and_never_reverses() -> None:
    assert stopping_acceleration(-8.0, 0.2, 0.1) == pytest.approx(-2.0)  # 0.2 m/s gone in one 0.1 s step
    assert stopping_acceleration(-8.0, 5.0, 0.1) == -8.0  # far from a stop: unchanged
    assert stopping_acceleration(-8.0, -0.1, 0.1) == 0.0  # a negative speed counts as 0
    assert stopping_acceleration(1.5, 0.0, 0.1) == 1.5  # never touches a positive command


def _integrated_travel(
    speed: float, acceleration: float, jerk: float, horizon: float, dt: float = 1e-4
) -> float:
    """The travel of ``recovery_travel``'s motion, integrated step by step (trapezoids, speed >= 0)."""
    travel, v = 0.0, speed
    for i in range(round(horizon / dt)):
        a = min(0.0, acceleration + jerk * (i + 0.5) * dt)
        v_next = max(0.0, v + a * dt)
        travel += 0.5 * (v + v_next) * dt
        v = v_next
    return travel


def test_recovery_travel_worked_by_hand() -> None:
    # 3 m/s braking at 3 m/s^2, easing off at 2 m/s^3: 0 at t1 = 1.5 s at 3 - 9/4 = 0.75 m/s, so
    # 3 (1.5) - 3 (1.5)^2 / 2 + 2 (1.5)^3 / 6 = 2.25 m, then 0.75 m/s for 2.5 s: 4.125 m in 4 s
    assert recovery_travel(3.0, -3.0, 2.0, 4.0) == pytest.approx(4.125)
    assert recovery_travel(3.0, -3.0, 2.0, 1.5) == pytest.approx(2.25)
    # not braking, or an instant recovery: constant speed
    assert recovery_travel(10.0, 1.0, 2.0, 3.0) == 30.0
    assert recovery_travel(10.0, -3.0, None, 3.0) == 30.0
    assert recovery_travel(-1.0, 1.0, 2.0, 3.0) == 0.0  # a negative speed counts as 0
    assert recovery_travel(5.0, -4.0, 2.0, 0.0) == 0.0


@pytest.mark.parametrize(
    ("speed", "acceleration", "jerk", "horizon"),
    [(6.36, -4.6, 2.0, 4.5), (1.0, -4.0, 2.0, 3.0), (20.0, -2.0, 2.0, 0.5), (0.5, -8.0, 2.5, 6.0)],
)
def test_recovery_travel_is_the_integrated_motion(
    speed: float, acceleration: float, jerk: float, horizon: float
) -> None:
    """Closed form against the motion integrated in 0.1 ms steps, the ones that come to rest
    (1 m/s at -4 m/s^2, 0.5 m/s at -8 m/s^2) included; less than at constant speed."""
    travel = recovery_travel(speed, acceleration, jerk, horizon)
    assert travel == pytest.approx(_integrated_travel(speed, acceleration, jerk, horizon), abs=1e-6)
    assert 0.0 <= travel < speed * horizon
