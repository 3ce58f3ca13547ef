"""The Pure-Pursuit ego on an empty straight road with 3.75 m lanes: the execution layer's targets."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from highway_env.road.road import Road
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.control import REST_TO_REST_PEAK_ACCELERATION, QuinticTrajectory, pure_pursuit_steering
from highway_lc_hrl.road.network import straight_road_network
from highway_lc_hrl.vehicle import TELEMETRY_FIELDS, EgoTelemetry, PurePursuitEgo, moving_average_jerk

W = 3.75
SPEEDS = [20.8, 30.0, 37.8]
FREQUENCIES = [10, 15]
# ISO 11270 and the targets.
MAX_LAT_ACC = 3.0
MAX_JERK_MA = 5.0
MAX_RMS = 0.15
MAX_OVERSHOOT = 0.1
FINAL_LAT = 0.05
FINAL_HEADING = 0.01


def lane(i: int) -> tuple[str, str, int]:
    return ("0", "1", i)


def make_ego(
    speed: float, y0: float = 0.0, *, lanes: int = 2, keep: int = 0, **kwargs
) -> tuple[Road, PurePursuitEgo]:
    road = Road(
        network=straight_road_network(lanes_count=lanes, lane_width=W), np_random=np.random.RandomState(0)
    )
    ego = PurePursuitEgo(road, [50.0, y0], 0.0, speed, target_lane_index=lane(keep), telemetry=True, **kwargs)
    road.vehicles.append(ego)
    return road, ego


def drive(
    road: Road,
    ego: PurePursuitEgo,
    seconds: float,
    hz: int,
    acceleration: float = 0.0,
    frames_per_action: int = 2,
):
    """highway-env's loop: ``act(action)`` on the first frame of a control step, then every frame
    ``road.act()`` (``act(None)``) and ``road.step(dt)``."""
    dt = 1.0 / hz
    for frame in range(round(seconds * hz)):
        if frame % frames_per_action == 0:
            ego.act({"acceleration": acceleration})
        road.act()
        road.step(dt)


def manoeuvre_figures(ego: PurePursuitEgo, start: float, end: float) -> dict[str, float]:
    """Comfort and tracking figures over the frames of ``[start, end]`` (end = settle time)."""
    a = ego.telemetry.as_arrays()
    mask = (a["t"] > start + 1e-9) & (a["t"] <= end + 1e-9)
    jerk_ma = moving_average_jerk(a["t"], a["lateral_acceleration"], 0.5)
    return {
        "peak_acc": float(np.nanmax(np.abs(a["lateral_acceleration"]))),
        "peak_jerk_ma": float(np.nanmax(np.abs(jerk_ma))),
        "rms": float(np.sqrt(np.mean(a["tracking_error"][mask] ** 2))),
    }


@pytest.mark.parametrize("hz", FREQUENCIES)
@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize(("origin", "target"), [(0, 1), (1, 0)])
def test_lane_change_quality(speed, hz, origin, target):
    road, ego = make_ego(speed, origin * W, keep=origin)
    drive(road, ego, 0.4, hz)
    reference = ego.start_lane_change(lane(target))
    t0 = ego.time
    assert ego.lane_change_state == "active" and ego.lane_change_active
    assert ego.reference is reference and isinstance(reference, QuinticTrajectory)
    drive(road, ego, reference.duration + 3.0, hz)

    assert ego.lane_change_state == "completed" and ego.lane_change_completed and not ego.lane_change_active
    assert ego.reference is None
    assert ego.target_lane_index == lane(target) and ego.lane_index == lane(target)
    duration = ego.lane_change_end_time - ego.lane_change_start_time
    assert reference.duration - 1e-9 <= duration <= reference.duration + 0.5

    a = ego.telemetry.as_arrays()
    y_target, direction = target * W, math.copysign(1.0, target - origin)
    assert abs(a["y"][-1] - y_target) <= FINAL_LAT
    assert abs(a["heading"][-1]) <= FINAL_HEADING
    assert np.max(direction * (a["y"] - y_target)) <= MAX_OVERSHOOT
    figures = manoeuvre_figures(ego, t0, ego.lane_change_end_time)
    assert figures["peak_acc"] <= MAX_LAT_ACC
    assert figures["peak_jerk_ma"] <= MAX_JERK_MA
    assert figures["rms"] <= MAX_RMS
    # Settled at completion with the documented thresholds.
    i = int(np.argmin(np.abs(a["t"] - ego.lane_change_end_time)))
    assert abs(a["y"][i] - y_target) <= ego.settle_lateral_error
    assert abs(a["heading"][i]) <= ego.settle_heading_error


@pytest.mark.parametrize("hz", FREQUENCIES)
@pytest.mark.parametrize("speed", SPEEDS)
def test_abort_halfway_returns_to_the_original_lane(speed, hz):
    road, ego = make_ego(speed)
    reference = ego.start_lane_change(lane(1))
    t0 = ego.time
    while ego.time < t0 + 0.5 * reference.duration - 1e-9:
        drive(road, ego, 1.0 / hz, hz, frames_per_action=1)
    y_abort = float(ego.position[1])
    assert 0.3 * W < y_abort < 0.7 * W
    back = ego.abort_lane_change()
    assert ego.lane_change_state == "aborting" and ego.lane_change_active
    assert ego.reference is back and ego.target_lane_index == lane(0)
    # Replanned from the current state, lateral velocity included.
    assert back.position(back.t_i)[1] == pytest.approx(y_abort)
    assert back.velocity(back.t_i)[1] == pytest.approx(ego.telemetry.last()["lateral_speed"], rel=0.05)
    assert back.velocity(back.t_i)[1] > 0.5
    drive(road, ego, back.duration + 3.0, hz)

    assert ego.lane_change_state == "aborted" and ego.lane_change_aborted
    assert ego.reference is None and ego.target_lane_index == lane(0)
    a = ego.telemetry.as_arrays()
    assert abs(a["y"][-1]) <= FINAL_LAT
    assert abs(a["heading"][-1]) <= FINAL_HEADING
    assert -np.min(a["y"]) <= MAX_OVERSHOOT  # overshoot past the original lane centre
    assert np.max(a["y"]) < W - 0.5  # turned back before reaching the target lane centre
    figures = manoeuvre_figures(ego, t0, ego.lane_change_end_time)
    assert figures["peak_acc"] <= MAX_LAT_ACC
    assert figures["peak_jerk_ma"] <= MAX_JERK_MA
    assert figures["rms"] <= MAX_RMS
    # A new lane change can follow.
    ego.start_lane_change(lane(1))
    assert ego.lane_change_state == "active"


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("y0", [0.6, -1.0])
def test_lane_keeping_holds_the_centre_from_an_offset(speed, y0):
    road, ego = make_ego(speed, y0)
    drive(road, ego, 6.0, 10)
    a = ego.telemetry.as_arrays()
    assert abs(a["y"][-1]) <= 0.01
    assert abs(a["heading"][-1]) <= 0.005
    assert np.max(-math.copysign(1.0, y0) * a["y"]) <= MAX_OVERSHOOT
    assert ego.lane_change_state == "idle"


def test_lane_keeping_tracks_the_assigned_lane_not_the_closest():
    road, ego = make_ego(30.0, 2.5, keep=0)  # 1.25 m from lane 1's centre, 2.5 m from lane 0's
    assert ego.lane_index == lane(1)
    drive(road, ego, 6.0, 10)
    assert abs(ego.position[1]) <= 0.05
    assert ego.target_lane_index == lane(0)


@pytest.mark.parametrize("speed", SPEEDS)
def test_lane_keeping_on_the_centre_is_exact(speed):
    road, ego = make_ego(speed, W, keep=1)
    drive(road, ego, 3.0, 15)
    a = ego.telemetry.as_arrays()
    assert np.max(np.abs(a["y"] - W)) <= 1e-9
    assert np.max(np.abs(a["steering"])) <= 1e-9


def _eq18_from_state(ego: PurePursuitEgo) -> float:
    """Eq. (18) evaluated independently from the ego's pose and its target point."""
    h = ego.heading
    rx = ego.position[0] - 0.5 * ego.LENGTH * math.cos(h)
    ry = ego.position[1] - 0.5 * ego.LENGTH * math.sin(h)
    tx, ty = ego.target_point
    alpha = math.atan2(ty - ry, tx - rx) - h
    return pure_pursuit_steering(alpha, math.hypot(tx - rx, ty - ry), ego.LENGTH)


def test_act_none_recomputes_steering_every_frame_and_keeps_the_command():
    _, ego = make_ego(30.0)
    ego.act({"acceleration": 1.5})
    ego.start_lane_change(lane(1))
    steerings = []
    for _ in range(20):
        speed_before = ego.speed
        ego.act(None)
        assert ego.action["acceleration"] == 1.5
        assert ego.action["steering"] == pytest.approx(_eq18_from_state(ego), abs=1e-12)
        steerings.append(ego.action["steering"])
        ego.step(0.1)
        assert ego.speed == pytest.approx(speed_before + 0.15)
    assert len(set(steerings)) == len(steerings)
    assert max(steerings) > 1e-3
    # The target point sits on the reference at the look-ahead distance from the rear axle.
    h = ego.heading
    rx = ego.position[0] - 2.5 * math.cos(h)
    ry = ego.position[1] - 2.5 * math.sin(h)
    ego.act(None)
    tx, ty = ego.target_point
    assert math.hypot(tx - rx, ty - ry) == pytest.approx(ego.lookahead(), abs=1e-6)
    assert ty == pytest.approx(ego.reference.y_at_x(tx), abs=1e-12)
    assert ego.lookahead() == pytest.approx(0.5 * ego.speed)


@pytest.mark.parametrize(
    ("action", "match"),
    [
        ({"acceleration": math.nan}, "acceleration"),
        ({"acceleration": math.inf}, "acceleration"),
        ({"acceleration": "fast"}, "acceleration"),
        ({"acceleration": None}, "acceleration"),
        ({"steering": 0.1}, "steering"),
        ({"acceleration": 0.0, "brake": 1.0}, "brake"),
        ("FASTER", "mapping"),
        (1.0, "mapping"),
    ],
)
def test_bad_actions_raise(action, match):
    _, ego = make_ego(30.0)
    ego.act({"acceleration": 0.5})
    with pytest.raises(ValueError, match=match):
        ego.act(action)
    assert ego.acceleration_command == 0.5


def test_acceleration_command_types_and_range():
    _, ego = make_ego(30.0, acceleration_range=(-3.0, 2.0))
    ego.act({"acceleration": np.float32(1.25)})
    assert ego.acceleration_command == 1.25 and isinstance(ego.action["acceleration"], float)
    ego.act({"acceleration": np.array(-5.0)})
    assert ego.acceleration_command == -3.0
    ego.act({"acceleration": 7})
    assert ego.acceleration_command == 2.0
    ego.act({})
    assert ego.acceleration_command == 2.0


def test_step_is_highway_envs_bicycle_model():
    road, ego = make_ego(25.0)
    stock = Vehicle(road, [50.0, 0.0], 0.0, 25.0)
    ego.telemetry = None
    rng = np.random.default_rng(3)
    for _ in range(60):
        action = {"steering": float(rng.uniform(-0.2, 0.2)), "acceleration": float(rng.uniform(-3, 3))}
        ego.action = dict(action)
        stock.act(dict(action))
        ego.step(0.1)
        stock.step(0.1)
        np.testing.assert_allclose(ego.position, stock.position, rtol=0, atol=1e-9)
        assert ego.heading == pytest.approx(stock.heading, abs=1e-12)
        assert ego.speed == pytest.approx(stock.speed, abs=1e-12)
        assert ego.lane_index == stock.lane_index


def test_a_braking_ego_stops_at_zero_within_the_frame():
    """highway-env's ``clip_actions`` lets a braking vehicle dip below 0 m/s for one frame before it
    corrects (the stock ``Vehicle`` below); the ego stops at 0, and its telemetry records the
    braking actually applied."""
    road, ego = make_ego(1.0)
    stock = Vehicle(road, [50.0, 20.0], 0.0, 1.0)
    stock.MIN_SPEED = 0.0
    stock_speeds = []
    for _ in range(15):
        stock.act({"steering": 0.0, "acceleration": -5.0})
        stock.step(1.0 / 15)
        stock_speeds.append(stock.speed)
    assert min(stock_speeds) < -0.1  # the stock class reverses for a frame
    drive(road, ego, 1.0, 15, acceleration=-5.0)
    record = ego.telemetry.as_arrays()
    assert record["speed"].min() == 0.0 and ego.speed == 0.0
    assert record["acceleration"][0] == -5.0 and record["acceleration"].min() >= -5.0


def test_state_machine_and_errors():
    road, ego = make_ego(30.0, W, lanes=3, keep=1)
    assert ego.lane_change_state == "idle" and ego.reference is None
    with pytest.raises(RuntimeError):
        ego.abort_lane_change()
    with pytest.raises(ValueError, match="already"):
        ego.start_lane_change(lane(1))
    with pytest.raises(ValueError, match="no lane"):
        ego.start_lane_change(lane(7))
    with pytest.raises(ValueError, match="no lane"):
        ego.start_lane_change(("0", "9", 0))
    planned = ego.planned_lane_change_duration(lane(2))
    reference = ego.start_lane_change(lane(2))
    assert reference.duration == pytest.approx(planned) == pytest.approx(4.5)
    assert ego.origin_lane_index == lane(1) and ego.requested_lane_index == lane(2)
    with pytest.raises(RuntimeError):
        ego.start_lane_change(lane(0))
    drive(road, ego, 6.0, 10)
    assert ego.lane_change_state == "completed"
    with pytest.raises(RuntimeError):
        ego.abort_lane_change()
    # Two lanes at once: longer, still comfortable.
    reference = ego.start_lane_change(lane(0))
    assert reference.duration > 5.0
    drive(road, ego, reference.duration + 2.0, 10)
    assert ego.lane_change_state == "completed" and abs(ego.position[1]) <= FINAL_LAT


def test_too_slow_for_a_lane_change():
    _, ego = make_ego(0.5)
    with pytest.raises(ValueError, match="speed"):
        ego.start_lane_change(lane(1))
    assert ego.lane_change_state == "idle"


def test_fixed_duration_policy():
    road, ego = make_ego(30.0, lane_change_duration=6.0)
    assert ego.start_lane_change(lane(1)).duration == pytest.approx(6.0)
    drive(road, ego, 3.0, 10)
    assert ego.abort_lane_change().duration == pytest.approx(6.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"lookahead_min": 2.5},
        {"lookahead_min": 10.0, "lookahead_max": 5.0},
        {"settle_lateral_error": 0.0},
        {"settle_heading_error": math.nan},
        {"max_steering_angle": 2.0},
        {"lane_change_duration": -1.0},
        {"acceleration_range": (2.0, -2.0)},
        {"min_lane_change_duration": 12.0},
    ],
)
def test_constructor_validation(kwargs):
    road = Road(network=straight_road_network(), np_random=np.random.RandomState(0))
    with pytest.raises(ValueError):
        PurePursuitEgo(road, [0.0, 0.0], 0.0, 20.0, **kwargs)


def test_vehicle_compatibility():
    road = Road(network=straight_road_network(), np_random=np.random.RandomState(0))
    ego = PurePursuitEgo(road, [10.0, W], 0.0, 20.0)
    assert PurePursuitEgo.LENGTH == 5.0 and PurePursuitEgo.WIDTH == 2.0
    assert ego.target_lane_index == lane(1) and ego.telemetry is None
    clone = PurePursuitEgo.create_from(ego)
    assert isinstance(clone, PurePursuitEgo)
    np.testing.assert_allclose(clone.position, ego.position)
    copy.deepcopy(ego).step(0.1)


@pytest.mark.parametrize("retime", [None, 0.05])
@pytest.mark.parametrize("acceleration", [-1.5, 2.0])
def test_speed_changes_during_the_lane_change_keep_the_path(acceleration, retime):
    """The target point is selected on the path y(x): the adjustment module's acceleration changes the
    pace along the path (re-timed or not), not the lateral tracking."""
    road, ego = make_ego(25.0, retime_tolerance=retime)
    ego.act({"acceleration": acceleration})
    ego.start_lane_change(lane(1))
    t0 = ego.time
    drive(road, ego, 8.0, 10, acceleration=acceleration)
    assert ego.lane_change_state == "completed"
    figures = manoeuvre_figures(ego, t0, ego.lane_change_end_time)
    assert figures["rms"] <= MAX_RMS
    assert figures["peak_acc"] <= MAX_LAT_ACC
    assert figures["peak_jerk_ma"] <= MAX_JERK_MA


@pytest.mark.parametrize("hz", FREQUENCIES)
def test_telemetry_fields_and_consistency(hz):
    road, ego = make_ego(30.0)
    reference = ego.start_lane_change(lane(1))
    drive(road, ego, 7.0, hz)
    a = ego.telemetry.as_arrays()
    frames = round(7.0 * hz)
    assert set(TELEMETRY_FIELDS) | {"state"} == set(a)
    assert all(len(v) == frames for v in a.values()) and len(ego.telemetry) == frames
    dt = 1.0 / hz
    np.testing.assert_allclose(np.diff(a["t"]), dt, atol=1e-9)
    # Kinematic consistency of the log with the integration.
    np.testing.assert_allclose(np.diff(a["heading"]), a["yaw_rate"][1:] * dt, atol=1e-12)
    np.testing.assert_allclose(np.diff(a["y"]), a["lateral_speed"][1:] * dt, atol=1e-12)
    np.testing.assert_allclose(np.diff(a["x"]), a["longitudinal_speed"][1:] * dt, atol=1e-12)
    np.testing.assert_allclose(np.diff(a["yaw_rate"]) / dt, a["yaw_acceleration"][1:], atol=1e-9)
    np.testing.assert_allclose(np.diff(a["lateral_acceleration"][1:]) / dt, a["lateral_jerk"][2:], atol=1e-6)
    assert math.isnan(a["lateral_acceleration"][0]) and math.isnan(a["lateral_jerk"][1])
    np.testing.assert_allclose(a["tracking_error"], a["y"] - a["ref_y"], atol=1e-15)
    np.testing.assert_allclose(a["ref_x"], a["x"])
    # At constant speed, vehicle-frame lateral acceleration ~ v * yaw rate (no sideslip dynamics).
    np.testing.assert_allclose(a["lateral_acceleration"][1:], 30.0 * a["yaw_rate"][1:], atol=0.08)
    # The measured peak is the quintic's analytical one, 10/sqrt(3) W / T^2, to within 10 %.
    analytic = REST_TO_REST_PEAK_ACCELERATION * W / reference.duration**2
    assert reference.peak_abs("y", 2) == pytest.approx(analytic, rel=1e-9)
    assert np.nanmax(np.abs(a["lateral_acceleration"])) == pytest.approx(analytic, rel=0.1)
    # Reference point on the quintic while active, on the lane centre afterwards.
    active = a["state"] == "active"
    assert active.sum() > 0.5 * reference.duration * hz
    for k in np.flatnonzero(active)[::5]:
        assert a["ref_y"][k] == pytest.approx(reference.y_at_x(a["x"][k]), abs=1e-12)
    assert np.all(a["ref_y"][a["state"] == "completed"] == W)
    assert list(a["state"][-1:]) == ["completed"]
    summary = ego.telemetry.summary()
    assert summary["peak_lateral_acceleration"] == pytest.approx(np.nanmax(np.abs(a["lateral_acceleration"])))
    assert summary["rms_tracking_error"] <= MAX_RMS
    assert ego.telemetry.last()["t"] == pytest.approx(ego.time)


def test_moving_average_jerk_definition():
    t = np.arange(0.0, 3.0, 0.1)
    a = np.where(t < 1.0, 0.0, 2.0 * (t - 1.0))  # a ramp of 2 m/s^3 from t = 1 s
    ma = moving_average_jerk(t, a, 0.5)
    assert np.all(np.isnan(ma[:5]))
    assert ma[-1] == pytest.approx(2.0)
    assert ma[12] == pytest.approx((a[12] - a[7]) / 0.5)
    recorder = EgoTelemetry(max_frames=3)
    for k in range(5):
        recorder.record(
            t=0.1 * k,
            x=0.0,
            y=0.0,
            heading=0.0,
            speed=1.0,
            frame_heading=0.0,
            vx=1.0,
            vy=0.1 * k * k,
            steering=0.0,
            acceleration=0.0,
            yaw_rate=0.0,
            dt=0.1,
            ref_x=0.0,
            ref_y=0.0,
            target_x=0.0,
            target_y=0.0,
            state="idle",
        )
    assert len(recorder) == 3
    assert recorder.columns["lateral_acceleration"][-1] == pytest.approx((1.6 - 0.9) / 0.1)
    recorder.clear()
    assert len(recorder) == 0 and recorder.summary() == {}


def _accelerating_lane_change(retime, acceleration, speed=15.0):
    road, ego = make_ego(speed, retime_tolerance=retime)
    ego.act({"acceleration": acceleration})
    reference = ego.start_lane_change(lane(1))
    durations = []
    for _ in range(100):
        drive(road, ego, 0.1, 10, acceleration=acceleration, frames_per_action=1)
        durations.append(ego.manoeuvre_duration)
        if not ego.lane_change_active:
            break
    assert ego.lane_change_state == "completed"
    figures = manoeuvre_figures(ego, reference.t_i, ego.lane_change_end_time)
    return ego, reference, figures, durations


def test_retiming_keeps_the_planned_lateral_acceleration_when_the_ego_speeds_up():
    """15 -> 24 m/s during a 4.5 s lane change: on the path planned at 15 m/s the lateral
    acceleration grows with (v / v_p)^2; re-timed, it stays the planned one (in time), the
    manoeuvre ends sooner (it covers the path faster) and ``manoeuvre_duration`` stays the planned
    duration."""
    kept, reference, kept_figures, _ = _accelerating_lane_change(None, 2.0)
    planned = reference.peak_abs("y", 2)
    assert kept.retimes == 0
    assert kept_figures["peak_acc"] > 1.5 * planned
    retimed, reference, figures, durations = _accelerating_lane_change(0.02, 2.0)
    assert retimed.retimes >= 3
    assert figures["peak_acc"] <= 1.15 * planned
    assert figures["rms"] <= MAX_RMS
    assert retimed.lane_change_end_time <= reference.t_t + 0.5
    assert all(d == pytest.approx(reference.duration) for d in durations[:-1])
    assert retimed.manoeuvre_duration is None  # settled


def test_retiming_leaves_a_constant_speed_lane_change_alone():
    kept, _, _, _ = _accelerating_lane_change(None, 0.0)
    retimed, _, _, _ = _accelerating_lane_change(0.02, 0.0)
    assert retimed.retimes == 0
    np.testing.assert_array_equal(kept.telemetry.as_arrays()["y"], retimed.telemetry.as_arrays()["y"])


@pytest.mark.parametrize("value", [0.0, -0.1, math.nan])
def test_retime_tolerance_validation(value):
    road = Road(network=straight_road_network(), np_random=np.random.RandomState(0))
    with pytest.raises(ValueError, match="retime_tolerance"):
        PurePursuitEgo(road, [0.0, 0.0], 0.0, 20.0, retime_tolerance=value)


@pytest.mark.parametrize("road_class", ["stock", "fast"])
def test_lane_updates_match_highway_envs_search_on_any_road(road_class: str) -> None:
    """The ego's ``on_state_update`` (the road's float closest-lane search on a ``FastRoad``,
    highway-env's own elsewhere) gives highway-env's lane at every frame of a lane change and back,
    and its trajectory does not depend on the road class."""
    from highway_lc_hrl.road import FastRoad

    trajectories = {}
    for cls_name in ("stock", road_class):
        cls = FastRoad if cls_name == "fast" else Road
        road = cls(
            network=straight_road_network(lanes_count=3, lane_width=W), np_random=np.random.RandomState(0)
        )
        ego = PurePursuitEgo(road, [50.0, 0.3], 0.01, 25.0, target_lane_index=lane(0))
        road.vehicles.append(ego)
        rows, lanes_seen = [], set()
        for frame in range(150):
            if frame == 5:
                ego.start_lane_change(lane(1))
            if frame == 90:
                ego.start_lane_change(lane(2))
            ego.act({"acceleration": 0.5})
            road.act()
            road.step(0.1)
            assert ego.lane_index == road.network.get_closest_lane_index(ego.position, ego.heading)
            lanes_seen.add(ego.lane_index[2])
            rows.append([*ego.position, ego.heading, ego.speed])
        assert lanes_seen == {0, 1, 2}
        trajectories[cls_name] = np.array(rows)
    np.testing.assert_array_equal(trajectories["stock"], trajectories[road_class])
