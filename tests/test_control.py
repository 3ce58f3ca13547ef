"""Pure control math: quintic references (eq. 14-16) and Pure Pursuit (eq. 17-18)."""

from __future__ import annotations

import math
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest

from highway_lc_hrl.control import (
    REST_TO_REST_PEAK_ACCELERATION,
    REST_TO_REST_PEAK_JERK,
    QuinticTrajectory,
    comfortable_duration,
    lookahead_distance,
    lookahead_point,
    path_speed_limit,
    pure_pursuit_steering,
    pursuit_radius,
    quintic_coefficients,
    rear_axle_position,
    target_angle,
    wrap_angle,
)

W = 3.75

# (t_i, duration, start, end): rest-to-rest lane changes, moving starts, arbitrary states.
CASES = [
    (0.0, 4.5, (0.0, 0.0, 0.0), (W, 0.0, 0.0)),
    (0.5, 4.0, (1.875, 1.5625, 0.0), (0.0, 0.0, 0.0)),
    (10.0, 4.5, (50.0, 30.0, 0.0), (185.0, 30.0, 0.0)),
    (37.25, 2.0, (-1.0, 0.7, -0.4), (2.5, -0.3, 0.9)),
    (3.0, 0.25, (0.0, 0.0, 0.0), (1e-3, 0.0, 0.0)),
]


def _eval_exact(coefficients: np.ndarray, t: float, order: int) -> float:
    """Exact rational evaluation of the ``order``-th derivative (coefficients highest power first)."""
    c = [Fraction(float(a)) for a in coefficients]
    n = len(c) - 1
    acc = Fraction(0)
    tf = Fraction(t)
    for i, a in enumerate(c):
        power = n - i
        if power < order:
            continue
        factor = math.perm(power, order)
        acc += factor * a * tf ** (power - order)
    return float(acc)


def _term_magnitude(coefficients: np.ndarray, t: float, order: int) -> float:
    """``sum |a_k| k!/(k-order)! |t|^(k-order)``: the size of the terms summed at ``t``."""
    n = len(coefficients) - 1
    return sum(
        math.perm(n - i, order) * abs(float(a)) * abs(t) ** (n - i - order)
        for i, a in enumerate(coefficients)
        if n - i >= order
    )


def _bc_residuals(coefficients: np.ndarray, t_i: float, t_t: float, start, end, origin: float):
    out = []
    for t, state in ((t_i, start), (t_t, end)):
        for order in range(3):
            value = _eval_exact(coefficients, t - origin, order)
            out.append((value, state[order], _term_magnitude(coefficients, t - origin, order)))
    return out


# Paper-form (absolute time) coefficients are exact to 1e-9 relative while t_t / (t_t - t_i) stays
# moderate; see test_absolute_time_coefficients_are_accurate_to_rounding_of_their_terms beyond.
PAPER_FORM_CASES = [*CASES[:3], (0.0, 2.0, CASES[3][2], CASES[3][3]), CASES[4]]


@pytest.mark.parametrize(("t_i", "duration", "start", "end"), PAPER_FORM_CASES)
def test_quintic_meets_the_six_boundary_conditions(t_i, duration, start, end):
    t_t = t_i + duration
    c = quintic_coefficients(t_i, t_t, start, end)
    assert c.shape == (6,)
    scale = max(1.0, *map(abs, start), *map(abs, end))
    for value, target, _ in _bc_residuals(c, t_i, t_t, start, end, 0.0):
        assert abs(value - target) <= 1e-9 * scale, (value, target)


@pytest.mark.parametrize("t_i", [0.0, 1.0, 100.0, 1000.0, 12345.6])
@pytest.mark.parametrize(("duration", "start", "end"), [(c[1], c[2], c[3]) for c in CASES])
def test_quintic_is_well_conditioned_at_large_initial_time(t_i, duration, start, end):
    """In powers of ``t - t_i`` the conditions hold to 1e-9 relative whatever ``t_i``."""
    t_t = t_i + duration
    c = quintic_coefficients(t_i, t_t, start, end, time_origin=t_i)
    scale = max(1.0, *map(abs, start), *map(abs, end))
    for value, target, _ in _bc_residuals(c, t_i, t_t, start, end, t_i):
        assert abs(value - target) <= 1e-9 * scale, (value, target)
    # Same polynomial as the reference at t_i = 0, shifted: the solution does not depend on t_i.
    c0 = quintic_coefficients(0.0, duration, start, end)
    np.testing.assert_allclose(c, c0, rtol=1e-9, atol=1e-12 * scale)


@pytest.mark.parametrize("t_i", [37.25, 100.0, 1000.0, 12345.6])
@pytest.mark.parametrize(("duration", "start", "end"), [(c[1], c[2], c[3]) for c in CASES])
def test_absolute_time_coefficients_are_accurate_to_rounding_of_their_terms(t_i, duration, start, end):
    """Eq. (14) in absolute time at large t_i: the residual is at the rounding level of the terms
    ``|a_k| t^k`` summed (no solver error on top); the form itself cannot do better, which is why
    :class:`QuinticTrajectory` evaluates in powers of ``t - t_i``."""
    t_t = t_i + duration
    c = quintic_coefficients(t_i, t_t, start, end)
    for value, target, magnitude in _bc_residuals(c, t_i, t_t, start, end, 0.0):
        assert abs(value - target) <= 1e-14 * magnitude
    # The dominant coefficient off by 1e-9 relative is caught by the same check.
    bad = c.copy()
    dominant = int(np.argmax(np.abs(c) * abs(t_i) ** np.arange(5, -1, -1)))
    bad[dominant] *= 1.0 + 1e-9
    residuals = _bc_residuals(bad, t_i, t_t, start, end, 0.0)
    assert any(abs(v - tgt) > 1e-14 * m for v, tgt, m in residuals)


@pytest.mark.parametrize(("t_i", "duration", "start", "end"), PAPER_FORM_CASES)
def test_quintic_solves_the_paper_system_of_eq_16(t_i, duration, start, end):
    t_t = t_i + duration

    def rows(t: float) -> list[list[float]]:
        return [
            [t**5, t**4, t**3, t**2, t, 1.0],
            [5 * t**4, 4 * t**3, 3 * t**2, 2 * t, 1.0, 0.0],
            [20 * t**3, 12 * t**2, 6 * t, 2.0, 0.0, 0.0],
        ]

    matrix = np.array(rows(t_i) + rows(t_t))
    rhs = np.array([*start, *end])
    expected = np.linalg.solve(matrix, rhs)
    got = quintic_coefficients(t_i, t_t, start, end)
    np.testing.assert_allclose(matrix @ got, rhs, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-9 * np.max(np.abs(expected)))


@pytest.mark.parametrize(
    ("t_i", "t_t", "start", "end"),
    [
        (1.0, 1.0, (0, 0, 0), (1, 0, 0)),
        (2.0, 1.0, (0, 0, 0), (1, 0, 0)),
        (0.0, math.nan, (0, 0, 0), (1, 0, 0)),
        (math.inf, 5.0, (0, 0, 0), (1, 0, 0)),
        (0.0, 4.0, (0, math.nan, 0), (1, 0, 0)),
        (0.0, 4.0, (0, 0, 0), (1, 0, math.inf)),
        (0.0, 4.0, (0, 0), (1, 0, 0)),
        (0.0, 4.0, (0, 0, 0), "abc"),
    ],
)
def test_quintic_rejects_bad_input(t_i, t_t, start, end):
    with pytest.raises(ValueError):
        quintic_coefficients(t_i, t_t, start, end)
    with pytest.raises(ValueError):
        QuinticTrajectory(t_i, t_t, start, end, start, end)


def test_quintic_rejects_non_finite_time_origin():
    with pytest.raises(ValueError, match="time_origin"):
        quintic_coefficients(0.0, 1.0, (0, 0, 0), (1, 0, 0), time_origin=math.nan)


def _lane_change(t_i: float = 0.0, speed: float = 30.0, duration: float = 4.5) -> QuinticTrajectory:
    return QuinticTrajectory(
        t_i,
        t_i + duration,
        (10.0, speed, 0.0),
        (10.0 + speed * duration, speed, 0.0),
        (0.0, 0.0, 0.0),
        (W, 0.0, 0.0),
    )


@pytest.mark.parametrize("t_i", [0.0, 7.3, 1000.0])
def test_trajectory_boundary_states_and_absolute_coefficients(t_i):
    traj = QuinticTrajectory(
        t_i, t_i + 3.0, (5.0, 20.0, 0.5), (66.0, 21.0, 0.0), (0.2, 0.1, -0.3), (W, 0.0, 0.0)
    )
    assert traj.position(t_i) == pytest.approx((5.0, 0.2), abs=1e-12)
    assert traj.velocity(t_i) == pytest.approx((20.0, 0.1), abs=1e-12)
    assert traj.acceleration(t_i) == pytest.approx((0.5, -0.3), abs=1e-12)
    assert traj.position(t_i + 3.0) == pytest.approx((66.0, W), abs=1e-9)
    assert traj.velocity(t_i + 3.0) == pytest.approx((21.0, 0.0), abs=1e-9)
    assert traj.acceleration(t_i + 3.0) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert traj.duration == pytest.approx(3.0)
    expected = quintic_coefficients(t_i, t_i + 3.0, (5.0, 20.0, 0.5), (66.0, 21.0, 0.0))
    np.testing.assert_allclose(traj.x_coefficients, expected, rtol=1e-9)
    np.testing.assert_allclose(
        traj.local_y_coefficients,
        quintic_coefficients(t_i, t_i + 3.0, (0.2, 0.1, -0.3), (W, 0.0, 0.0), time_origin=t_i),
        rtol=1e-12,
    )


@pytest.mark.parametrize("t_i", [0.0, 1000.0])
def test_trajectory_derivatives_match_finite_differences(t_i):
    traj = QuinticTrajectory(
        t_i, t_i + 4.0, (0.0, 25.0, 1.0), (104.0, 27.0, 0.0), (0.0, 0.3, 0.0), (W, 0.0, 0.0)
    )
    h = 1e-4
    for t in np.linspace(t_i + 0.2, t_i + 3.8, 7):
        for deriv, lower in (
            (traj.velocity, traj.position),
            (traj.acceleration, traj.velocity),
            (traj.jerk, traj.acceleration),
        ):
            plus, minus = lower(t + h), lower(t - h)
            fd = ((plus[0] - minus[0]) / (2 * h), (plus[1] - minus[1]) / (2 * h))
            assert deriv(t) == pytest.approx(fd, rel=1e-6, abs=1e-6)


def test_sample_matches_scalar_evaluation_and_waypoints():
    traj = _lane_change(t_i=2.0)
    times = np.linspace(1.5, 7.0, 13)
    for order, method in enumerate((traj.position, traj.velocity, traj.acceleration, traj.jerk)):
        sampled = traj.sample(times, order)
        assert sampled.shape == (13, 2)
        for t, row in zip(times, sampled, strict=True):
            assert tuple(row) == pytest.approx(method(t), rel=1e-12, abs=1e-12)
    wp = traj.waypoints(10)
    assert wp.shape == (10, 2)
    assert tuple(wp[0]) == pytest.approx(traj.position(2.0))
    assert tuple(wp[-1]) == pytest.approx(traj.position(6.5))
    for k, t in enumerate(np.linspace(2.0, 6.5, 10)):
        assert tuple(wp[k]) == pytest.approx(traj.position(t), abs=1e-12)
    with pytest.raises(ValueError):
        traj.waypoints(1)
    with pytest.raises(ValueError):
        traj.sample(times, 6)


@pytest.mark.parametrize("duration", [3.0, 4.5, 6.0])
def test_rest_to_rest_peaks(duration):
    traj = _lane_change(duration=duration)
    assert traj.peak_abs("y", 2) == pytest.approx(REST_TO_REST_PEAK_ACCELERATION * W / duration**2, rel=1e-9)
    assert traj.peak_abs("y", 3) == pytest.approx(REST_TO_REST_PEAK_JERK * W / duration**3, rel=1e-9)
    assert traj.peak_abs("y", 0) == pytest.approx(W, rel=1e-12)
    dense = traj.sample(np.linspace(traj.t_i, traj.t_t, 20001), 2)[:, 1]
    assert traj.peak_abs("y", 2) == pytest.approx(np.max(np.abs(dense)), rel=1e-6)
    assert REST_TO_REST_PEAK_ACCELERATION == pytest.approx(5.7735, abs=1e-4)


def test_path_queries():
    traj = _lane_change(t_i=5.0, speed=30.0)
    for x in np.linspace(10.0, 145.0, 11):
        t = traj.time_at_x(x)
        assert traj.position(t)[0] == pytest.approx(x, abs=1e-9)
        assert traj.y_at_x(x) == pytest.approx(traj.position(t)[1], abs=1e-12)
    # Beyond the end the path is the target lane centre; before the start, the start tangent.
    assert traj.end_x == pytest.approx(145.0)
    assert traj.start_x == pytest.approx(10.0)
    assert traj.y_at_x(200.0) == pytest.approx(W, abs=1e-12)
    assert traj.y_at_x(0.0) == pytest.approx(0.0, abs=1e-12)
    assert traj.time_at_x(175.0) == pytest.approx(traj.t_t + 1.0)
    # A curved longitudinal profile is inverted too.
    curved = QuinticTrajectory(0.0, 4.0, (0.0, 20.0, 2.0), (96.0, 28.0, 0.0), (0.0, 0.0, 0.0), (W, 0.0, 0.0))
    assert curved.x_increasing
    for x in (1.0, 33.3, 95.0):
        assert curved.position(curved.time_at_x(x))[0] == pytest.approx(x, abs=1e-9)


def test_path_queries_need_increasing_x():
    backwards = QuinticTrajectory(
        0.0, 4.0, (0.0, 5.0, 0.0), (-10.0, 5.0, 0.0), (0.0, 0.0, 0.0), (W, 0.0, 0.0)
    )
    assert not backwards.x_increasing
    with pytest.raises(ValueError, match="increasing"):
        backwards.y_at_x(1.0)
    with pytest.raises(ValueError, match="increasing"):
        backwards.time_at_x(1.0)


def test_comfortable_duration_is_the_shortest_admissible():
    kw = {"max_acceleration": 1.5, "max_jerk": 2.5, "min_duration": 4.0, "max_duration": 10.0}
    duration = comfortable_duration((0.0, 0.0, 0.0), W, **kw)
    # Jerk-limited: (60 W / 2.5)^(1/3) = 4.48 s -> 4.5 s on the 0.05 s grid.
    assert duration == pytest.approx(4.5)
    assert REST_TO_REST_PEAK_JERK * W / duration**3 <= 2.5
    assert REST_TO_REST_PEAK_JERK * W / (duration - 0.05) ** 3 > 2.5
    # From a moving start (an abort halfway through a 4.5 s change) the result meets both bounds.
    start = (W / 2, 15 * W / (8 * 4.5), 0.0)
    d = comfortable_duration(
        start, 0.0, max_acceleration=2.5, max_jerk=5.0, min_duration=2.0, max_duration=10.0
    )
    traj = QuinticTrajectory(0.0, d, (0, 20, 0), (20 * d, 20, 0), start, (0.0, 0.0, 0.0))
    assert traj.peak_abs("y", 2) <= 2.5
    assert traj.peak_abs("y", 3) <= 5.0
    shorter = QuinticTrajectory(0.0, d - 0.05, (0, 20, 0), (20 * d, 20, 0), start, (0.0, 0.0, 0.0))
    assert shorter.peak_abs("y", 3) > 5.0 or shorter.peak_abs("y", 2) > 2.5
    # Infeasible within the bounds: the longest duration.
    assert comfortable_duration((0, 0, 0), 100.0, **kw) == pytest.approx(10.0)
    assert comfortable_duration((0, 0, 0), 0.0, **kw) == pytest.approx(4.0)
    with pytest.raises(ValueError):
        comfortable_duration(
            (0, 0, 0), W, max_acceleration=0.0, max_jerk=1.0, min_duration=1.0, max_duration=2.0
        )
    with pytest.raises(ValueError):
        comfortable_duration(
            (0, 0, 0), W, max_acceleration=1.0, max_jerk=1.0, min_duration=3.0, max_duration=2.0
        )


@pytest.mark.parametrize("alpha", [-1.2, -0.3, -1e-3, 0.0, 1e-3, 0.05, 0.7, 1.5])
@pytest.mark.parametrize("lookahead", [3.0, 12.5, 40.0])
@pytest.mark.parametrize("wheelbase", [2.7, 5.0])
def test_pure_pursuit_matches_eq_18(alpha, lookahead, wheelbase):
    delta = pure_pursuit_steering(alpha, lookahead, wheelbase)
    assert delta == pytest.approx(
        math.atan(2.0 * wheelbase * math.sin(alpha) / lookahead), rel=1e-15, abs=0.0
    )
    assert pure_pursuit_steering(-alpha, lookahead, wheelbase) == pytest.approx(-delta, abs=1e-15)
    if alpha == 0.0:
        assert delta == 0.0
    else:
        assert math.copysign(1.0, delta) == math.copysign(1.0, alpha)
        # Eq. (17): the pursuit circle of radius l_d / (2 sin alpha) through the rear axle (origin,
        # heading +x, centre at (0, R)) passes through the target point, and delta = atan(L / R).
        radius = pursuit_radius(alpha, lookahead)
        tx, ty = lookahead * math.cos(alpha), lookahead * math.sin(alpha)
        assert math.hypot(tx, ty - radius) == pytest.approx(abs(radius), rel=1e-12)
        assert math.atan(wheelbase / radius) == pytest.approx(delta, rel=1e-12)


def test_pure_pursuit_rejects_bad_input():
    assert pursuit_radius(0.0, 10.0) == math.inf
    for args in (
        (0.1, 0.0, 5.0),
        (0.1, -1.0, 5.0),
        (0.1, 10.0, 0.0),
        (math.nan, 10.0, 5.0),
        (0.1, math.inf, 5.0),
    ):
        with pytest.raises(ValueError):
            pure_pursuit_steering(*args)


def test_lookahead_distance_rule():
    kw = {"gain": 0.5, "minimum": 6.0, "maximum": 40.0}
    assert lookahead_distance(30.0, **kw) == pytest.approx(15.0)
    assert lookahead_distance(2.0, **kw) == pytest.approx(6.0)
    assert lookahead_distance(100.0, **kw) == pytest.approx(40.0)
    assert lookahead_distance(-30.0, **kw) == pytest.approx(15.0)


def test_geometry_helpers():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-0.3) == pytest.approx(-0.3)
    assert rear_axle_position(10.0, 2.0, math.pi / 2, 2.5) == pytest.approx((10.0, -0.5))
    alpha, dist = target_angle(0.0, 0.0, 0.1, 3.0, 4.0)
    assert dist == pytest.approx(5.0)
    assert alpha == pytest.approx(math.atan2(4.0, 3.0) - 0.1)
    alpha, _ = target_angle(0.0, 0.0, 2 * math.pi + 0.1, 1.0, 0.0)
    assert alpha == pytest.approx(-0.1)


def test_lookahead_point_on_a_straight_line():
    x, y = lookahead_point(lambda _x: 1.0, 0.0, 0.0, 10.0)
    assert (x, y) == pytest.approx((math.sqrt(99.0), 1.0), abs=1e-9)


@pytest.mark.parametrize("rear", [(0.0, 0.0), (50.0, 0.4), (80.0, 2.5), (140.0, 3.6), (200.0, 3.0)])
@pytest.mark.parametrize("lookahead", [6.0, 15.0, 30.0])
def test_lookahead_point_lies_on_the_path_at_the_lookahead_distance(rear, lookahead):
    traj = _lane_change()
    rx, ry = rear
    x, y = lookahead_point(traj.y_at_x, rx, ry, lookahead)
    assert x > rx
    assert y == pytest.approx(traj.y_at_x(x), abs=1e-12)
    assert math.hypot(x - rx, y - ry) == pytest.approx(lookahead, abs=1e-8)


def test_lookahead_point_falls_back_when_the_path_is_out_of_reach():
    x, y = lookahead_point(lambda _x: 20.0, 0.0, 0.0, 10.0)
    assert (x, y) == (10.0, 20.0)
    with pytest.raises(ValueError):
        lookahead_point(lambda _x: 0.0, 0.0, 0.0, 0.0)


def test_control_does_not_import_highway_env():
    code = (
        "import sys, highway_lc_hrl.control, highway_lc_hrl.control.quintic, "
        "highway_lc_hrl.control.pure_pursuit;"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('highway_env', 'torch', 'pygame')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_path_speed_limit_by_hand() -> None:
    # a_lat = v^2 y''(x): planned at 10 m/s for 1.5 m/s^2, the limit 3 m/s^2 is reached at 10 sqrt(2)
    assert path_speed_limit(10.0, 1.5, 3.0) == pytest.approx(10.0 * math.sqrt(2.0))
    assert path_speed_limit(10.0, 4.0, 3.0) == 10.0  # planned above the limit: its own speed
    assert path_speed_limit(10.0, 0.0, 3.0) == math.inf  # straight
    for bad in ((-1.0, 1.0, 3.0), (10.0, -1.0, 3.0), (10.0, 1.0, 0.0), (math.nan, 1.0, 3.0)):
        with pytest.raises(ValueError, match="must be"):
            path_speed_limit(*bad)


def test_peak_abs_over_the_rest_of_a_quintic() -> None:
    q = QuinticTrajectory(0.0, 4.0, (0.0, 20.0, 0.0), (80.0, 20.0, 0.0), (0.0, 0.0, 0.0), (3.75, 0.0, 0.0))
    whole = q.peak_abs("y", 2)
    assert whole == pytest.approx(REST_TO_REST_PEAK_ACCELERATION * 3.75 / 16.0)
    assert q.peak_abs("y", 2, t_from=-1.0) == pytest.approx(whole)  # clipped to t_i
    # past the middle only the decelerating lobe is left (its peak equals the first's: symmetric)
    assert q.peak_abs("y", 2, t_from=2.0) == pytest.approx(whole)
    late = q.peak_abs("y", 2, t_from=3.5)
    assert late == pytest.approx(abs(q.acceleration(3.5)[1])) and late < whole
    assert q.peak_abs("y", 2, t_from=9.0) == pytest.approx(0.0, abs=1e-9)  # clipped to t_t


def test_quintic_end_lateral_position_and_planned_speed():
    traj = QuinticTrajectory(2.0, 6.0, (10.0, 20.0, 0.0), (90.0, 20.0, 0.0), (0.5, 0.1, 0.0), (3.5, 0.0, 0.0))
    assert traj.end_y == pytest.approx(3.5)
    assert traj.planned_speed == pytest.approx(20.0)
    assert traj.planned_speed == pytest.approx(traj.velocity(traj.t_i)[0])


def test_lane_change_timing_by_hand_and_its_checks() -> None:
    from highway_lc_hrl.control.lane_change_timing import LaneChangeTiming

    timing = LaneChangeTiming()
    # rest to rest over 3.75 m: 10/sqrt(3) W / T^2 <= 1.5 and 60 W / T^3 <= 2.5 first hold at 4.5 s
    assert timing.duration((0.0, 0.0, 0.0), 3.75, abort=False) == pytest.approx(4.5)
    # a slow start: the path is at least design_speed * sqrt(10/sqrt(3) W / a) long in x
    length = 15.0 * math.sqrt(REST_TO_REST_PEAK_ACCELERATION * 3.75 / 1.5)
    assert timing.duration((0.0, 0.0, 0.0), 3.75, abort=False, longitudinal_speed=8.0) == pytest.approx(
        length / 8.0
    )
    # ... never beyond max_lane_change_duration; aborts and emergencies have their own bounds
    assert timing.duration((0.0, 0.0, 0.0), 3.75, abort=False, longitudinal_speed=1.0) == 10.0
    assert timing.duration((0.0, 0.0, 0.0), 3.75, abort=True) < 4.5
    assert timing.duration((0.0, 0.0, 0.0), 3.75, abort=True, emergency=True) < timing.duration(
        (0.0, 0.0, 0.0), 3.75, abort=True
    )
    assert LaneChangeTiming(fixed_duration=3).duration((0.0, 0.0, 0.0), 3.75, abort=True) == 3.0
    with pytest.raises(ValueError, match="design_lateral_jerk must be a finite number > 0, got 0"):
        LaneChangeTiming(design_lateral_jerk=0)
    with pytest.raises(ValueError, match="lane_change_duration must be a finite number > 0"):
        LaneChangeTiming(fixed_duration=float("nan"))
    with pytest.raises(ValueError, match="max_lane_change_duration must be >= min_lane_change_duration"):
        LaneChangeTiming(max_lane_change_duration=3.0)
