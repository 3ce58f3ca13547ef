"""Episode metrics: the pure definitions on hand-built numbers, the statistics against textbook values,
the aggregation with NaNs, and recorded episodes of the envs with known outcomes."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import highway_lc_hrl  # noqa: F401  (registers the envs)
from highway_lc_hrl.metrics import (
    CSV_FIELDS,
    EpisodeMetrics,
    EpisodeRecorder,
    VehicleState,
    aggregate,
    finite_difference_acceleration,
    footprint_half_extents,
    format_markdown_table,
    hard_braking_demanded,
    instant_safety,
    json_safe,
    lateral_acceleration_from_positions,
    lateral_overlap,
    mean_confidence_interval,
    moving_average_jerk,
    peak_abs,
    peak_deceleration,
    peak_windowed_deceleration,
    run_episode,
    student_t_quantile,
    time_average,
    time_to_collision,
    wilson_interval,
    windowed_mean_deceleration,
    write_csv,
)
from highway_lc_hrl.vehicle.telemetry import moving_average_jerk as telemetry_moving_average_jerk

#: A rear-end crash (the safety guard, which would prevent it, is off).
CRASH = {
    "initial_condition": {"ego_speed": 37.0, "leader_speed": 21.0, "leader_distance": 60.0},
    "safety_guard": None,
}
#: A wide, safe target gap at one common speed: the lane change starts after the first control step.
#: (The safety guard is off so that the commanded acceleration is the applied one.)
SAFE_GAP = {
    "safety_guard": None,
    "initial_gap": "beside",
    "initial_condition": {
        "ego_speed": 25.0,
        "leader_speed": 25.0,
        "leader_distance": 80.0,
        "target_leader_speed": 25.0,
        "target_follower_speed": 25.0,
        "gap_length": 90.0,
        "gap_offset": 0.0,
    },
}


def _base(env: gym.Env) -> Any:
    """The unwrapped lane-change env (typed ``Any``: its attributes are the env's state)."""
    return env.unwrapped


def _constant(a: float) -> Any:
    return lambda obs: np.array([a], dtype=np.float32)


# ============================================================================== safety definitions


def test_time_to_collision_hand_values() -> None:
    assert time_to_collision(20.0, 30.0, 20.0) == pytest.approx(2.0)
    assert time_to_collision(20.0, 20.0, 30.0) == math.inf  # opening
    assert time_to_collision(20.0, 25.0, 25.0) == math.inf  # constant gap
    assert time_to_collision(0.0, 20.0, 30.0) == 0.0  # touching
    assert time_to_collision(-0.5, 30.0, 20.0) == 0.0  # overlapping


def test_footprint_half_extents() -> None:
    assert footprint_half_extents(5.0, 2.0, 0.0) == pytest.approx((2.5, 1.0))
    assert footprint_half_extents(5.0, 2.0, math.pi / 2) == pytest.approx((1.0, 2.5))
    hx, hy = footprint_half_extents(5.0, 2.0, -0.1)
    assert hx == pytest.approx(2.5 * math.cos(0.1) + 1.0 * math.sin(0.1))
    assert hy == pytest.approx(2.5 * math.sin(0.1) + 1.0 * math.cos(0.1))


def test_lateral_overlap_excludes_touching_edges() -> None:
    assert lateral_overlap(0.0, 1.0, 1.9, 1.0)
    assert not lateral_overlap(0.0, 1.0, 2.0, 1.0)
    assert not lateral_overlap(0.0, 1.0, 3.75, 1.0)


def test_instant_safety_same_lane_and_adjacent_lane() -> None:
    ego = VehicleState(x=0.0, y=0.0, speed=30.0, heading=0.0)
    ahead = VehicleState(x=30.0, y=0.0, speed=20.0, heading=0.0)  # gap 25 m, closing 10 m/s
    behind = VehicleState(x=-20.0, y=0.0, speed=40.0, heading=0.0)  # gap 15 m, closing 10 m/s
    adjacent = VehicleState(x=10.0, y=3.75, speed=0.0, heading=0.0)  # other lane: ignored for TTC
    sample = instant_safety(ego, [ahead, behind, adjacent])
    assert sample.ttc == pytest.approx(15.0 / 10.0)  # the follower closing in on the ego
    assert sample.gap == pytest.approx(15.0)
    assert sample.centre_distance == pytest.approx(math.hypot(10.0, 3.75))


def test_instant_safety_during_a_lane_change_sees_both_lanes() -> None:
    # Ego half-way between the lanes, heading 0.1 rad: its box reaches y = 1.8 + 1.2446.
    ego = VehicleState(x=0.0, y=1.8, speed=30.0, heading=0.1)
    adjacent = VehicleState(x=10.0, y=3.75, speed=0.0, heading=0.0)
    hx = 2.5 * math.cos(0.1) + 1.0 * math.sin(0.1)
    gap = 10.0 - hx - 2.5
    sample = instant_safety(ego, [adjacent])
    assert sample.gap == pytest.approx(gap)
    assert sample.ttc == pytest.approx(gap / (30.0 * math.cos(0.1)))
    # Back in its own lane centre the same vehicle does not overlap laterally.
    assert math.isnan(instant_safety(ego._replace(y=0.0, heading=0.0), [adjacent]).gap)


def test_instant_safety_without_other_vehicles() -> None:
    sample = instant_safety(VehicleState(0.0, 0.0, 20.0, 0.0), [])
    assert sample.ttc == math.inf
    assert math.isnan(sample.gap) and math.isnan(sample.centre_distance)


# ================================================================================ kinematics


def _quintic(t: np.ndarray, width: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Rest-to-rest quintic y(t) = W (10 s^3 - 15 s^4 + 6 s^5), s = t / T, and its y''."""
    s = np.clip(t / duration, 0.0, 1.0)
    y = width * (10 * s**3 - 15 * s**4 + 6 * s**5)
    a = width / duration**2 * (60 * s - 180 * s**2 + 120 * s**3)
    return y, a


def test_quintic_lane_change_peaks() -> None:
    width, duration, window = 3.75, 4.0, 0.5
    t = np.round(np.arange(-1.0, duration + 1.0 + 1e-9, 0.01), 10)
    y, a = _quintic(t, width, duration)
    # Peak lateral acceleration 10 / sqrt(3) W / T^2 (platform notes: 1.35 m/s^2).
    expected_acc = 10.0 / math.sqrt(3.0) * width / duration**2
    assert expected_acc == pytest.approx(1.353, abs=1e-3)
    assert peak_abs(finite_difference_acceleration(t, y)) == pytest.approx(expected_acc, rel=1e-3)
    # The 0.5 s averaged jerk peaks over the first (and last) half second, where the raw jerk is
    # largest: (a(0.5) - a(0)) / 0.5.
    s = window / duration
    expected_jerk = width / duration**2 * (60 * s - 180 * s**2 + 120 * s**3) / window
    assert expected_jerk == pytest.approx(2.3071, abs=1e-4)
    assert peak_abs(moving_average_jerk(t, a, window)) == pytest.approx(expected_jerk, rel=1e-9)
    # From positions only (the recorder's fallback), within the sampling error.
    lateral = lateral_acceleration_from_positions(t, 25.0 * t, y, np.zeros_like(t))
    assert peak_abs(moving_average_jerk(t, lateral, window)) == pytest.approx(expected_jerk, rel=1e-2)


def test_sinusoid_peaks() -> None:
    amplitude, omega, window = 0.5, 2.0 * math.pi / 4.0, 0.5
    t = np.round(np.arange(0.0, 8.0 + 1e-9, 0.01), 10)  # holds the peak at t = 0.25 s
    y = amplitude * np.sin(omega * t)
    a = -amplitude * omega**2 * np.sin(omega * t)
    assert peak_abs(finite_difference_acceleration(t, y)) == pytest.approx(amplitude * omega**2, rel=1e-3)
    # |a(t) - a(t - w)| / w peaks at 2 A omega^2 sin(omega w / 2) / w.
    expected = 2.0 * amplitude * omega**2 * math.sin(omega * window / 2.0) / window
    assert peak_abs(moving_average_jerk(t, a, window)) == pytest.approx(expected, rel=1e-9)


def test_finite_difference_is_exact_for_a_parabola_on_an_uneven_grid() -> None:
    t = np.array([0.0, 0.1, 0.35, 0.4, 1.0])
    a = finite_difference_acceleration(t, 0.5 * 3.0 * t**2 + 2.0 * t + 1.0)
    assert np.isnan(a[0]) and np.isnan(a[-1])
    np.testing.assert_allclose(a[1:-1], 3.0, rtol=1e-10)


def test_moving_average_jerk_matches_the_telemetry_definition() -> None:
    rng = np.random.default_rng(0)
    t = 0.1 * np.arange(1, 81)
    a = rng.normal(size=t.size)
    a[0] = np.nan  # as the telemetry's first frame
    ours = moving_average_jerk(t, a, 0.5)
    theirs = telemetry_moving_average_jerk(t, a, 0.5)
    np.testing.assert_array_equal(np.isnan(ours), np.isnan(theirs))
    np.testing.assert_allclose(ours[~np.isnan(ours)], theirs[~np.isnan(theirs)], rtol=1e-9, atol=1e-12)


def test_moving_average_jerk_on_samples_sparser_than_the_window() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    out = moving_average_jerk(t, np.array([0.0, 1.0, 3.0, 6.0]), 0.5)
    assert np.isnan(out[0])
    np.testing.assert_allclose(out[1:], [1.0, 2.0, 3.0])  # the slope of each sample interval
    with pytest.raises(ValueError, match="window"):
        moving_average_jerk(t, t, 0.0)


def test_peaks_and_time_average() -> None:
    assert peak_deceleration([1.0, -2.0, -0.5, math.nan]) == pytest.approx(2.0)
    assert peak_deceleration([1.0, 2.0]) == 0.0
    assert math.isnan(peak_deceleration([]))
    assert peak_abs([-3.0, 2.0, math.nan]) == 3.0
    assert math.isnan(peak_abs([math.nan]))
    assert time_average([0.0, 1.0, 3.0], [0.0, 2.0, 2.0]) == pytest.approx(5.0 / 3.0)
    assert time_average([2.0], [7.0]) == 7.0
    assert math.isnan(time_average([], []))


# ====================================================================== longitudinal comfort

#: 10 Hz boundaries of 5 s: the acceleration ``a[i]`` holds on ``(B[i], B[i + 1]]``.
B = np.round(np.arange(0.0, 5.0 + 1e-9, 0.1), 10)


def _held(until: float, value: float, boundaries: np.ndarray = B) -> np.ndarray:
    """``value`` up to ``until`` [s], then 0 (on the pieces of ``boundaries``)."""
    return np.where(boundaries[1:] <= until + 1e-9, value, 0.0)


def test_constant_jerk_ramp_gives_its_jerk() -> None:
    # a = j t sampled at the end of each piece: the 0.5 s averaged jerk is j once 0.5 s are recorded.
    jerk = 1.5
    a = -jerk * B[1:]
    averaged = moving_average_jerk(B[1:], a)
    assert np.all(np.isnan(averaged[B[1:] < 0.6 - 1e-9]))
    np.testing.assert_allclose(averaged[B[1:] >= 0.6 - 1e-9], -jerk, rtol=1e-9)
    assert peak_abs(averaged) == pytest.approx(jerk, rel=1e-9)
    # A step of 4 m/s^2 shows as 4 / 0.5 = 8 m/s^3 for 0.5 s.
    assert peak_abs(moving_average_jerk(B[1:], _held(3.0, -4.0))) == pytest.approx(8.0)


def test_deceleration_over_two_seconds_hand_values() -> None:
    assert peak_windowed_deceleration(B, _held(3.0, -4.0)) == pytest.approx(4.0)  # 3 s at 4 m/s^2
    assert peak_windowed_deceleration(B, _held(1.0, -4.0)) == pytest.approx(2.0)  # 1 s at 4, then 0
    assert peak_windowed_deceleration(B, np.full(50, 1.0)) == 0.0  # never braking
    assert peak_windowed_deceleration(B, _held(5.0, -1.0) + _held(0.5, -3.0)) == pytest.approx(1.75)
    # Shorter than the window: undefined; exactly the window: one window.
    assert math.isnan(peak_windowed_deceleration(B[:20], np.full(19, -5.0)))
    assert peak_windowed_deceleration(B[:21], np.full(20, -5.0)) == pytest.approx(5.0)
    # An undefined piece leaves out the windows that overlap it.
    a = _held(3.0, -4.0)
    a[0] = math.nan
    starts, deceleration = windowed_mean_deceleration(B, a)
    assert np.all(np.isnan(deceleration[starts < 0.1 - 1e-9])) and np.all(np.isfinite(deceleration[1:]))
    assert peak_windowed_deceleration(B, a) == pytest.approx(4.0)
    with pytest.raises(ValueError, match="one more boundary"):
        peak_windowed_deceleration(B, np.zeros(B.size))
    with pytest.raises(ValueError, match="increasing"):
        peak_windowed_deceleration([0.0, 1.0, 1.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="window"):
        peak_windowed_deceleration(B, np.zeros(50), window=0.0)


def test_deceleration_over_two_seconds_is_the_maximum_over_every_window_position() -> None:
    # Uneven pieces: the maximum sits where a window starts or ends on a boundary; check it
    # against a dense scan of the window positions.
    rng = np.random.default_rng(1)
    for _ in range(20):
        b = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 1.3, size=12))])
        a = rng.uniform(-6.0, 3.0, size=12)
        scan = np.linspace(b[0], b[-1] - 2.0, 20001)
        integral = np.concatenate([[0.0], np.cumsum(a * np.diff(b))])
        dense = -(np.interp(scan + 2.0, b, integral) - np.interp(scan, b, integral)) / 2.0
        peak = peak_windowed_deceleration(b, a)
        assert peak >= max(0.0, float(np.max(dense))) - 1e-12
        assert peak == pytest.approx(max(0.0, float(np.max(dense))), abs=2e-3)


def test_hard_braking_demanded_or_not() -> None:
    a = _held(3.0, -4.0)  # windows above 3.5 m/s^2 start in [0, 1.25): all of them hold [1.25, 2]
    assert not hard_braking_demanded(B, a, [])  # nothing acted: undemanded
    assert hard_braking_demanded(B, a, [(0.0, 5.0)])
    assert hard_braking_demanded(B, a, [(1.3, 1.4)])  # inside every hard window
    assert hard_braking_demanded(B, a, [(1.2, 1.3)])
    # The safety layer acted early only: the window [1.2, 3.2] is hard and saw nothing.
    assert not hard_braking_demanded(B, a, [(0.0, 0.1)])
    assert not hard_braking_demanded(B, a, [(0.0, 0.1), (2.9, 3.0)])
    assert not hard_braking_demanded(B, a, [(2.0, 2.1)])  # touches the window [0, 2] at its end only
    # Without hard braking nothing is demanded, whatever the safety layer did.
    assert not hard_braking_demanded(B, _held(1.0, -4.0), [(0.0, 5.0)])
    assert not hard_braking_demanded(B[:15], np.full(14, -5.0), [(0.0, 1.4)])  # shorter than 2 s


def test_hard_braking_demanded_against_a_dense_scan_of_the_windows() -> None:
    rng = np.random.default_rng(2)
    outcomes = set()
    for _ in range(40):
        b = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 0.8, size=15))])
        a = rng.uniform(-7.0, 1.0, size=15)
        picked = rng.choice(15, size=rng.integers(0, 4), replace=False)
        spans = np.array([(b[i], b[i + 1]) for i in picked]).reshape(-1, 2)
        scan = np.linspace(b[0], b[-1] - 2.0, 4001)
        integral = np.concatenate([[0.0], np.cumsum(a * np.diff(b))])
        dense = -(np.interp(scan + 2.0, b, integral) - np.interp(scan, b, integral)) / 2.0
        hard = scan[dense > 3.5]
        covered = [bool(np.any((s < spans[:, 1]) & (s + 2.0 > spans[:, 0]))) for s in hard]
        expected = bool(hard.size) and all(covered)
        assert hard_braking_demanded(b, a, spans) == expected
        outcomes.add((bool(hard.size), expected))
    assert outcomes == {(False, False), (True, False), (True, True)}  # every case was met


# ================================================================================ statistics


@pytest.mark.parametrize(
    ("p", "df", "table"),
    [
        (0.975, 1, 12.706),
        (0.975, 2, 4.303),
        (0.975, 4, 2.776),
        (0.975, 9, 2.262),
        (0.975, 29, 2.045),
        (0.975, 120, 1.980),
        (0.995, 10, 3.169),
        (0.95, 5, 2.015),
        (0.975, 1000, 1.962),
    ],
)
def test_student_t_quantile_textbook_values(p: float, df: int, table: float) -> None:
    assert student_t_quantile(p, df) == pytest.approx(table, abs=5e-4)
    assert student_t_quantile(1.0 - p, df) == pytest.approx(-student_t_quantile(p, df))


#: The hand-written Student t quantile (A&S 26.7.3-4 bisection, Cornish-Fisher above df 300) and
#: Wilson interval that scipy.stats replaced, evaluated before the switch: (p, df) -> t_p and
#: (successes, n, confidence) -> (low, high).
_OLD_T_QUANTILES: dict[tuple[float, int], float] = {
    (0.9, 1): 3.0776835371752895,
    (0.9, 2): 1.8856180831635356,
    (0.9, 3): 1.6377443536962346,
    (0.9, 5): 1.475884048824355,
    (0.9, 10): 1.3721836411100412,
    (0.9, 29): 1.3114336473013282,
    (0.9, 100): 1.2900747613462045,
    (0.9, 300): 1.2843798675789913,
    (0.9, 301): 1.284370450159505,
    (0.9, 1000): 1.282398721460925,
    (0.95, 1): 6.3137515146754595,
    (0.95, 2): 2.9199855803535684,
    (0.95, 3): 2.3533634348013948,
    (0.95, 5): 2.0150483733332294,
    (0.95, 10): 1.8124611228117828,
    (0.95, 29): 1.6991270265339153,
    (0.95, 100): 1.660234326085174,
    (0.95, 300): 1.64994867393807,
    (0.95, 301): 1.6499316943787292,
    (0.95, 1000): 1.6463788172854632,
    (0.975, 1): 12.706204736172367,
    (0.975, 2): 4.302652729749752,
    (0.975, 3): 3.1824463052844294,
    (0.975, 5): 2.570581835635494,
    (0.975, 10): 2.2281388519868415,
    (0.975, 29): 2.0452296421326537,
    (0.975, 100): 1.9839715185235036,
    (0.975, 300): 1.9679030112611144,
    (0.975, 301): 1.9678765312853972,
    (0.975, 1000): 1.9623390808264072,
    (0.995, 1): 63.65674116284936,
    (0.995, 2): 9.924843200915348,
    (0.995, 3): 5.840909309734343,
    (0.995, 5): 4.032142983554877,
    (0.995, 10): 3.1692726726168985,
    (0.995, 29): 2.7563859036699796,
    (0.995, 100): 2.6258905214372135,
    (0.995, 300): 2.592316410847161,
    (0.995, 301): 2.5922613083701287,
    (0.995, 1000): 2.5807546980659417,
}
_OLD_WILSON: dict[tuple[int, int, float], tuple[float, float]] = {
    (0, 1, 0.95): (0.0, 0.7934506856227626),
    (1, 1, 0.95): (0.20654931437723745, 1.0),
    (0, 10, 0.95): (2.7755575615628914e-17, 0.27753279986288915),
    (3, 10, 0.95): (0.10779126740630104, 0.6032218525388545),
    (10, 10, 0.95): (0.7224672001371109, 1.0),
    (1, 3, 0.9): (0.07826572633372841, 0.7464661317187757),
    (27, 30, 0.99): (0.6807647387170973, 0.9743483427084142),
    (0, 500, 0.95): (4.336808689942018e-19, 0.007624340461552238),
    (250, 500, 0.95): (0.4563412653024843, 0.5436587346975157),
    (499, 500, 0.99): (0.9831912267084774, 0.9997651455056117),
}


@pytest.mark.parametrize(("p", "df"), sorted(_OLD_T_QUANTILES))
def test_student_t_quantile_agrees_with_the_hand_written_one(p: float, df: int) -> None:
    assert student_t_quantile(p, df) == pytest.approx(_OLD_T_QUANTILES[(p, df)], rel=1e-9)


@pytest.mark.parametrize(("successes", "n", "confidence"), sorted(_OLD_WILSON))
def test_wilson_interval_agrees_with_the_hand_written_one(successes: int, n: int, confidence: float) -> None:
    low, high = wilson_interval(successes, n, confidence)
    old_low, old_high = _OLD_WILSON[(successes, n, confidence)]
    assert low == pytest.approx(old_low, abs=1e-9) and high == pytest.approx(old_high, abs=1e-9)
    assert 0.0 <= low <= successes / n <= high <= 1.0


def test_student_t_quantile_edges() -> None:
    assert student_t_quantile(0.5, 7) == 0.0
    with pytest.raises(ValueError):
        student_t_quantile(1.0, 3)
    with pytest.raises(ValueError):
        student_t_quantile(0.9, 0)
    with pytest.raises(ValueError):
        student_t_quantile(0.9, 2.5)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("successes", "n", "low", "high"),
    # Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (Wilson score).
    [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718)],
)
def test_wilson_interval_textbook_values(successes: int, n: int, low: float, high: float) -> None:
    lo, hi = wilson_interval(successes, n)
    assert lo == pytest.approx(low, abs=6e-5)
    assert hi == pytest.approx(high, abs=6e-5)


def test_wilson_interval_edges() -> None:
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    assert wilson_interval(10, 10)[1] == 1.0
    with pytest.raises(ValueError):
        wilson_interval(4, 3)


def test_mean_confidence_interval() -> None:
    est = mean_confidence_interval([1.0, 2.0, 3.0, 4.0, 5.0, math.nan])
    # s = sqrt(2.5), t_{0.975, 4} = 2.7764: 3 +- 2.7764 * 1.5811 / sqrt(5).
    assert est.n == 5 and est.mean == pytest.approx(3.0)
    assert (est.low, est.high) == pytest.approx((1.0368, 4.9632), abs=1e-4)
    one = mean_confidence_interval([2.0])
    assert one.mean == 2.0 and one.n == 1 and math.isnan(one.low)
    assert math.isnan(mean_confidence_interval([math.nan]).mean)


# =============================================================================== aggregation


def _episode(**overrides: Any) -> EpisodeMetrics:
    nan = math.nan
    values: dict[str, Any] = {
        "seed": 0,
        "env_id": "lane-change-v0",
        "steps": 50,
        "control_steps": 50,
        "episode_length": 5.0,
        "episode_return": -10.0,
        "terminated": True,
        "truncated": False,
        "collision": False,
        "reached_end": False,
        "lane_change_started": True,
        "lane_change_completed": True,
        "lane_change_success": True,
        "aborts": 0,
        "lane_change_start_time": 0.5,
        "lane_change_duration": 4.5,
        "lane_change_total_duration": 4.5,
        "time_to_complete": 5.0,
        "peak_lateral_acceleration": 1.1,
        "peak_lateral_jerk": 1.3,
        "peak_longitudinal_deceleration": 0.5,
        "min_ttc": 4.0,
        "min_gap": 20.0,
        "min_centre_distance": 22.0,
        "mean_speed": 25.0,
        "comfort_source": "telemetry",
        "safety_interval": 0.1,
    }
    values.update(overrides)
    for key in ("lane_change_duration", "lane_change_total_duration", "time_to_complete"):
        if not values["lane_change_completed"] and key not in overrides:
            values[key] = nan
    return EpisodeMetrics(**values)


def _three_episodes() -> list[EpisodeMetrics]:
    return [
        _episode(lane_change_duration=4.5, min_ttc=math.inf),
        _episode(lane_change_duration=5.5, min_ttc=1.0, peak_longitudinal_deceleration=4.0),
        _episode(
            lane_change_completed=False,
            lane_change_success=False,
            collision=True,
            min_ttc=0.0,
            min_gap=-0.2,
        ),
    ]


def test_aggregate_with_nans() -> None:
    summary = aggregate(_three_episodes())
    text = json.dumps(summary, allow_nan=False)  # strict JSON
    assert json.loads(text) == summary
    m = summary["metrics"]
    duration = m["lane_change_duration"]
    assert duration["n"] == 2 and duration["over"] == "episodes with a completed lane change"
    assert duration["estimate"] == pytest.approx(5.0)
    half = 12.7062 * math.sqrt(0.5) / math.sqrt(2.0)  # t_{0.975,1} s / sqrt(n), s = sqrt(0.5)
    assert (duration["ci_low"], duration["ci_high"]) == pytest.approx((5.0 - half, 5.0 + half), abs=1e-3)
    collision = m["collision_rate"]
    assert (collision["successes"], collision["n"], collision["method"]) == (1, 3, "wilson")
    assert (collision["ci_low"], collision["ci_high"]) == pytest.approx(wilson_interval(1, 3))
    assert m["lane_change_success_rate"]["estimate"] == pytest.approx(2.0 / 3.0)
    # inf is left out of the TTC mean but counts as "not below" the threshold.
    assert m["min_ttc"]["n"] == 2 and m["min_ttc"]["estimate"] == pytest.approx(0.5)
    assert m["ttc_below_threshold_rate"]["successes"] == 2
    assert m["deceleration_above_iso_rate"]["successes"] == 1
    assert m["min_gap"]["min"] == pytest.approx(-0.2)
    single = aggregate(_three_episodes()[:1])["metrics"]["lane_change_duration"]
    assert single["n"] == 1 and single["ci_low"] is None  # undefined interval -> null


def test_aggregate_hard_braking_rates() -> None:
    episodes = [
        _episode(peak_deceleration_2s=4.0, hard_braking_2s=True, hard_braking_2s_demanded=True),
        _episode(peak_deceleration_2s=4.5, hard_braking_2s=True, hard_braking_2s_demanded=False),
        _episode(peak_deceleration_2s=1.0, peak_longitudinal_jerk=2.0),
        _episode(peak_deceleration_2s=0.0, peak_longitudinal_jerk=4.0),
        _episode(),  # shorter than 2 s: NaN, left out of the rates and means
    ]
    m = aggregate(episodes)["metrics"]
    assert (m["hard_braking_rate"]["successes"], m["hard_braking_rate"]["n"]) == (2, 4)
    undemanded = m["hard_braking_undemanded_rate"]
    assert (undemanded["successes"], undemanded["n"]) == (1, 4)
    assert (undemanded["ci_low"], undemanded["ci_high"]) == pytest.approx(wilson_interval(1, 4))
    assert m["hard_braking_demanded_rate"]["successes"] == 1  # the count of demanded ones
    assert (
        m["peak_deceleration_2s"]["estimate"] == pytest.approx(9.5 / 4)
        and m["peak_deceleration_2s"]["n"] == 4
    )
    assert (
        m["peak_longitudinal_jerk"]["estimate"] == pytest.approx(3.0)
        and m["peak_longitudinal_jerk"]["n"] == 2
    )
    assert {"peak_longitudinal_jerk", "peak_deceleration_2s", "hard_braking_2s_demanded"} <= set(CSV_FIELDS)


def test_markdown_table() -> None:
    table = format_markdown_table(aggregate(_three_episodes()))
    lines = table.strip().splitlines()
    assert lines[0].startswith("| metric | estimate | 95 % CI | n |")
    row = next(line for line in lines if line.startswith("| lane_change_duration |"))
    assert "| 5 |" in row and "| 2 |" in row and "completed lane change" in row
    collision = next(line for line in lines if line.startswith("| collision_rate |"))
    assert "| 33.3 |" in collision and "%" in collision


def test_rows_csv_and_json_safe(tmp_path: Path) -> None:
    episodes = _three_episodes()
    assert list(episodes[0].as_row()) == list(CSV_FIELDS)
    path = write_csv(tmp_path / "episodes.csv", episodes)
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3 and list(rows[0]) == list(CSV_FIELDS)
    assert float(rows[0]["min_ttc"]) == math.inf
    assert math.isnan(float(rows[2]["lane_change_duration"]))
    safe = episodes[0].as_json_dict()
    assert safe["min_ttc"] == "inf" and json.dumps(safe, allow_nan=False)
    assert json_safe({"a": (np.float64(math.nan), np.int64(3))}) == {"a": [None, 3]}


# ====================================================================================== envs


def test_scripted_crash_into_the_leader() -> None:
    env = gym.make("highway_lc_hrl:car-following-v0", config=CRASH)
    m = run_episode(env, _constant(5.0), seed=0)
    assert m.collision and m.terminated and not m.truncated
    assert m.min_gap <= 1e-6 and m.min_ttc < 0.2
    assert m.min_centre_distance <= 5.0 + 1e-6  # one vehicle length, centre to centre
    assert not m.lane_change_started and math.isnan(m.lane_change_duration)
    assert math.isnan(m.time_to_complete) and not m.lane_change_success
    # Full throttle: the only "braking" is highway-env's clipping at MAX_SPEED = 40 m/s.
    assert m.peak_longitudinal_deceleration < 1.0
    assert m.episode_length == pytest.approx(_base(env).time)
    assert m.mean_speed > 37.0
    # The time average over the frames of the telemetry equals the one over the recorder's steps
    # (one frame per control step), with the trapezoidal rule on both.
    env = gym.make("highway_lc_hrl:car-following-v0", config={**CRASH, "record_trajectory": True})
    assert run_episode(env, _constant(5.0), seed=0).mean_speed == pytest.approx(m.mean_speed, rel=1e-12)


def test_the_crash_sample_position_is_not_comfort() -> None:
    # highway-env moves crashed vehicles apart by an "impact" translation: not a motion of the ego.
    env = gym.make("highway_lc_hrl:car-following-v0", config=CRASH)
    recorder = EpisodeRecorder(env)
    obs, info = env.reset(seed=0)
    recorder.reset(obs, info)
    while not recorder.done:
        recorder.step(*env.step(np.array([5.0], dtype=np.float32)))
    recorder.ys[-1] += 0.5  # a sideways impact on the crash sample
    m = recorder.metrics()
    assert m.collision and m.comfort_source == "steps"
    assert m.peak_lateral_acceleration == 0.0 and m.peak_lateral_jerk == 0.0


@pytest.mark.parametrize("record", [True, False])
def test_frames_after_the_crash_are_not_comfort(record: bool) -> None:
    # 4 frames per control step: highway-env brakes the crashed ego at -speed for the rest of it.
    config = {**CRASH, "simulation_frequency": 20, "policy_frequency": 5, "record_trajectory": record}
    env = gym.make("highway_lc_hrl:car-following-v0", config=config)
    m = run_episode(env, _constant(5.0), seed=0)
    assert m.collision
    if record:
        assert m.comfort_source == "telemetry"
        assert float(np.min(_base(env).trajectory.as_arrays()["acceleration"])) < -30.0
    assert m.peak_longitudinal_deceleration < 1.0
    assert m.peak_deceleration_2s < 1.0 and not m.hard_braking_2s  # nor in the 2 s mean
    assert m.safety_interval == pytest.approx(0.2)


def test_real_lane_change_against_the_ego_telemetry() -> None:
    env = gym.make("highway_lc_hrl:gap-adjustment-v0", config={**SAFE_GAP, "record_trajectory": True})
    m = run_episode(env, _constant(0.0), seed=0)
    base = _base(env)
    ego = base.vehicle
    assert m.lane_change_completed and m.lane_change_success and not m.collision and m.aborts == 0
    assert m.lane_change_start_time == pytest.approx(0.1)  # the gap is safe after the first step
    assert m.lane_change_duration == pytest.approx(ego.lane_change_end_time - ego.lane_change_start_time)
    nominal = base.manoeuvre_duration  # the ego's comfort policy: 4.5 s for one lane
    assert nominal == pytest.approx(4.5)
    assert nominal <= m.lane_change_duration <= nominal + 0.3  # plus the settling (4.6 s measured)
    assert m.lane_change_total_duration == m.lane_change_duration
    assert m.time_to_complete == pytest.approx(m.lane_change_start_time + m.lane_change_duration)
    summary = base.trajectory.summary()
    assert m.comfort_source == "telemetry"
    assert m.peak_lateral_acceleration == summary["peak_lateral_acceleration"]
    assert m.peak_lateral_jerk == pytest.approx(summary["peak_lateral_jerk_ma"], rel=1e-9)
    assert 0.9 < m.peak_lateral_acceleration < 1.2  # planned 1.069 m/s^2
    assert m.mean_speed == pytest.approx(25.0, abs=1e-6)  # zero acceleration throughout
    assert m.min_gap > 20.0 and 0.0 < m.min_ttc < math.inf
    # Without telemetry the recorder's own samples give the same peaks (1 frame per control step).
    for per_frame in (False, True):
        env = gym.make("highway_lc_hrl:gap-adjustment-v0", config=SAFE_GAP)
        plain = run_episode(env, _constant(0.0), seed=0, per_frame=per_frame)
        assert plain.comfort_source == ("frames" if per_frame else "steps")
        assert plain.peak_lateral_acceleration == pytest.approx(m.peak_lateral_acceleration, rel=1e-6)
        assert plain.peak_lateral_jerk == pytest.approx(m.peak_lateral_jerk, rel=1e-6)
        assert plain.lane_change_duration == m.lane_change_duration


def test_aborted_then_completed_lane_change() -> None:
    config = {
        "vehicles_count": 3,
        "safety_guard": None,  # the policy rushes at the target leader on purpose
        "jerk_limit": None,
        "initial_gap": "beside",
        "initial_condition": {
            "ego_speed": 10.0,
            "leader_speed": 10.0,
            "leader_distance": 150.0,
            "target_leader_speed": 10.0,
            "target_follower_speed": 10.0,
            "gap_length": 50.0,
            "gap_offset": 0.0,
        },
    }
    env = gym.make("highway_lc_hrl:gap-adjustment-v0", config=config)
    base = _base(env)

    def policy(obs: Any) -> np.ndarray:
        # Rush at the target leader right after the start (the abort rule fires), then drift back.
        if not base.lane_change_started:
            a = 0.0
        elif base.time < 1.0:
            a = 5.0
        elif base.phase in ("aborting", "adjusting"):
            a = -1.0
        else:
            a = 0.0
        return np.array([a], dtype=np.float32)

    m = run_episode(env, policy, seed=0)
    assert m.aborts == 1 and m.lane_change_completed and not m.collision
    assert m.lane_change_start_time == pytest.approx(0.1)
    assert m.lane_change_total_duration > m.lane_change_duration + 1.0
    assert m.time_to_complete == pytest.approx(m.lane_change_start_time + m.lane_change_total_duration)
    assert aggregate([m])["metrics"]["abort_rate"]["successes"] == 1


def test_decision_env_resolution_and_frame_hook() -> None:
    env = gym.make("highway_lc_hrl:lane-change-decision-v0", config={"record_trajectory": True})
    coarse = run_episode(env, lambda obs: 2, seed=0)  # the gap beside
    recorder = EpisodeRecorder(env, per_frame=True, seed=0)
    obs, info = env.reset(seed=0)
    recorder.reset(obs, info)
    rewards = []
    while not recorder.done:
        result = env.step(2)
        rewards.append(float(result[1]))
        recorder.step(*result)
    fine = recorder.metrics()
    assert fine.episode_return == pytest.approx(sum(rewards)) and fine.steps == len(rewards)
    period = _base(env).config["decision_period"] / _base(env).config["policy_frequency"]
    assert coarse.safety_interval == pytest.approx(period)
    assert fine.safety_interval == pytest.approx(1.0 / _base(env).config["simulation_frequency"])
    assert len(recorder.times) == fine.control_steps + 1
    # The frame samples include the macro-step boundaries: their minima can only be lower.
    assert fine.min_gap <= coarse.min_gap and fine.min_ttc <= coarse.min_ttc
    assert fine.min_gap < coarse.min_gap
    # Timings and comfort (telemetry) do not depend on the sampling.
    assert fine.lane_change_completed and coarse.lane_change_completed
    assert fine.lane_change_duration == coarse.lane_change_duration
    assert fine.peak_lateral_acceleration == coarse.peak_lateral_acceleration
    assert fine.steps == coarse.steps < fine.control_steps
    # The frame callback was removed at the end of the episode: later frames are not sampled.
    samples = len(recorder.times)
    env.reset(seed=1)
    env.step(2)
    assert len(recorder.times) == samples


def test_run_episode_prefers_predict() -> None:
    class Model:
        def predict(self, obs: Any, deterministic: bool = False) -> tuple[np.ndarray, None]:
            assert deterministic
            return np.array([0.0], dtype=np.float32), None

        def __call__(self, obs: Any) -> Any:
            raise AssertionError("predict must be preferred")

    env = gym.make("highway_lc_hrl:gap-adjustment-v0", config=SAFE_GAP)
    m = run_episode(env, Model(), seed=3)
    assert dataclasses.replace(m).seed == 3 and m.env_id == "gap-adjustment-v0"


def test_recorder_guards() -> None:
    env = gym.make("highway_lc_hrl:car-following-v0")
    recorder = EpisodeRecorder(env)
    with pytest.raises(RuntimeError, match="reset"):
        recorder.step(None, 0.0, False, False, {})
    obs, info = env.reset(seed=1)
    recorder.reset(obs, info)
    env.reset(seed=2)  # without the recorder
    with pytest.raises(RuntimeError, match="reset"):
        recorder.step(*env.step(np.array([0.0], dtype=np.float32)))
    with pytest.raises(TypeError, match="lane-change env"):
        EpisodeRecorder(gym.make("CartPole-v1"))


#: A free road: the leader 250 m ahead at the ego's speed (the guard leaves the ego alone).
FREE_ROAD = {
    "vehicles_count": 3,
    "initial_condition": {"leader_distance": 250.0, "leader_speed": 30.0, "ego_speed": 30.0},
    "duration": 6.0,
    "jerk_limit": None,  # the test commands steps of acceleration
    "deceleration_limit": None,
}


@pytest.mark.parametrize("record", [True, False])
def test_hard_braking_of_the_policy_is_undemanded(record: bool) -> None:
    env = gym.make("highway_lc_hrl:car-following-v0", config={**FREE_ROAD, "record_trajectory": record})
    base = _base(env)
    recorder = EpisodeRecorder(env)
    obs, info = env.reset(seed=0)
    recorder.reset(obs, info)
    while not recorder.done:  # 4 m/s^2 for 3 s, then nothing
        command = -4.0 if base.control_steps < 30 else 0.0
        recorder.step(*env.step(np.array([command], dtype=np.float32)))
    m = recorder.metrics()
    assert m.comfort_source == ("telemetry" if record else "steps")
    assert recorder.interventions == []
    assert m.peak_deceleration_2s == pytest.approx(4.0, rel=1e-9)
    assert m.hard_braking_2s and not m.hard_braking_2s_demanded
    assert m.peak_longitudinal_jerk == pytest.approx(8.0, rel=1e-9)  # the release: 4 / 0.5 s


@pytest.mark.parametrize("record", [True, False])
def test_hard_braking_by_the_guard_is_demanded(record: bool) -> None:
    # Full throttle at 37 m/s towards a leader at 21 m/s: the guard brakes the ego.
    closing = {**CRASH, "safety_guard": {}, "vehicles_count": 3, "duration": 8.0, "record_trajectory": record}
    env = gym.make("highway_lc_hrl:car-following-v0", config=closing)
    recorder = EpisodeRecorder(env, per_frame=True)
    obs, info = env.reset(seed=0)
    recorder.reset(obs, info)
    while not recorder.done:
        recorder.step(*env.step(np.array([5.0], dtype=np.float32)))
    m = recorder.metrics()
    assert not m.collision and _base(env).guard_interventions > 0
    assert recorder.interventions[0] == pytest.approx((0.0, 0.1))  # from the first control step on
    assert m.peak_deceleration_2s > 3.5 and m.hard_braking_2s and m.hard_braking_2s_demanded
    # The guard's command is the applied acceleration: the per-step samples see it as well.
    plain = run_episode(gym.make("highway_lc_hrl:car-following-v0", config=closing), _constant(5.0), seed=0)
    assert plain.peak_deceleration_2s == pytest.approx(m.peak_deceleration_2s, rel=1e-9)
    assert plain.peak_longitudinal_jerk == pytest.approx(m.peak_longitudinal_jerk, rel=1e-9)
    assert plain.hard_braking_2s_demanded


def test_traffic_collision_is_a_crash_among_the_traffic_without_the_ego() -> None:
    """``traffic_collision``: two traffic cars put on top of each other crash (highway-env stops
    them), the ego drives on: counted; a clean episode and an ego crash are not."""
    env = gym.make("highway_lc_hrl:car-following-v0", config=FREE_ROAD)
    base = _base(env)
    recorder = EpisodeRecorder(env)
    obs, info = env.reset(seed=0)
    recorder.reset(obs, info)
    others = [v for v in base.road.vehicles if v is not base.vehicle]
    assert len(others) >= 2 and not any(v.crashed for v in base.road.vehicles)
    others[1].position = others[0].position + np.array([1.0, 0.0])
    others[1].lane_index, others[1].lane = others[0].lane_index, others[0].lane
    while not recorder.done:
        recorder.step(*env.step(np.array([0.0], dtype=np.float32)))
    m = recorder.metrics()
    assert others[0].crashed and others[1].crashed and not base.vehicle.crashed
    assert m.traffic_collision and not m.collision
    assert not run_episode(
        gym.make("highway_lc_hrl:car-following-v0", config=FREE_ROAD), _constant(0.0), seed=0
    ).traffic_collision
    crash = run_episode(gym.make("highway_lc_hrl:car-following-v0", config=CRASH), _constant(5.0), seed=0)
    assert crash.collision and not crash.traffic_collision
    assert "traffic_collision" in CSV_FIELDS
    assert aggregate([m, crash])["metrics"]["traffic_collision_rate"]["estimate"] == 0.5
