"""FastRoad and LaneKeepingIDMVehicle keep their parents' contracts, on our road and on highway-env's."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from highway_env.envs.highway_env import HighwayEnv
from highway_env.road.lane import CircularLane, LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Obstacle

from highway_lc_hrl.envs import CarFollowingEnv, LaneChangeEnv
from highway_lc_hrl.road import FastRoad, straight_road_network
from highway_lc_hrl.vehicle import LaneKeepingIDMVehicle

STOCK = {"fast_simulation": False, "other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle"}
#: A crowded road: more vehicles than any scenario ships with.
CROWDED = 53


def _states(road: Road) -> list[list[float]]:
    return [[*v.position, v.heading, v.speed, float(v.crashed)] for v in road.vehicles]


def _drive(road: Road, steps: int, dt: float = 0.1) -> np.ndarray:
    """``steps`` times ``road.act(); road.step(dt)``: the states after each, (steps, vehicles, 5)."""
    trajectory = []
    for _ in range(steps):
        road.act()
        road.step(dt)
        trajectory.append(_states(road))
    return np.array(trajectory)


def _run_env(env_class: type, config: dict, seed: int, steps: int, accelerations: np.ndarray) -> np.ndarray:
    env = env_class(config=config)
    env.reset(seed=seed)
    trajectory = []
    for i in range(steps):
        a = np.array([accelerations[i]], dtype=np.float32)
        action = a if env_class is CarFollowingEnv else {"decision": int(i >= 20), "acceleration": a}
        env.step(action)
        trajectory.append(_states(env.road))
    return np.array(trajectory)


@pytest.mark.slow
@pytest.mark.parametrize("vehicles_count", [10, CROWDED])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("env_class", [CarFollowingEnv, LaneChangeEnv])
def test_fast_classes_reproduce_stock_trajectories(env_class: type, seed: int, vehicles_count: int) -> None:
    """Same seed, 100 steps: FastRoad + LaneKeepingIDMVehicle vs Road + IDMVehicle(lane change off)."""
    accelerations = 2.0 * np.sin(0.1 * np.arange(100))
    config = {"vehicles_count": vehicles_count}
    fast = _run_env(env_class, config, seed, 100, accelerations)
    stock = _run_env(env_class, {**config, **STOCK}, seed, 100, accelerations)
    assert fast.shape == stock.shape
    np.testing.assert_allclose(fast, stock, rtol=0, atol=1e-9)


@pytest.mark.parametrize("vehicles_count", [10, CROWDED])
def test_collisions_reproduce_stock(vehicles_count: int) -> None:
    """A rear-end crash and its aftermath (impacts, crashed vehicles) match the stock simulation."""
    config = {
        "vehicles_count": vehicles_count,
        "initial_condition": {"ego_speed": 37.0, "leader_speed": 21.0, "leader_distance": 60.0},
        "safety_guard": None,
    }
    accelerations = np.full(80, 3.0)
    fast = _run_env(CarFollowingEnv, config, 0, 80, accelerations)
    stock = _run_env(CarFollowingEnv, {**config, **STOCK}, 0, 80, accelerations)
    assert fast[-1, :, 4].sum() >= 2, "the scenario must produce a crash"
    np.testing.assert_allclose(fast, stock, rtol=0, atol=1e-9)


def _highway_env(road_class: type) -> HighwayEnv:
    class Env(HighwayEnv):
        def _create_road(self) -> None:
            self.road = road_class(
                network=RoadNetwork.straight_road_network(self.config["lanes_count"], speed_limit=30),
                np_random=self.np_random,
                record_history=self.config["show_trajectories"],
            )

    return Env(
        config={"vehicles_count": 30, "lanes_count": 3, "simulation_frequency": 10, "policy_frequency": 2}
    )


@pytest.mark.slow
def test_fast_road_swapped_into_highway_env_behaves_the_same() -> None:
    """highway-v0 with MOBIL lane-changing IDM traffic: FastRoad in place of Road changes nothing."""
    results = []
    for road_class in (Road, FastRoad):
        env = _highway_env(road_class)
        env.reset(seed=3)
        trajectory = []
        for i in range(40):
            env.step(i % 5)
            trajectory.append(_states(env.road) + [[float(v.lane_index[2])] * 5 for v in env.road.vehicles])
        results.append(np.array(trajectory))
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-9)


def _circle_network() -> RoadNetwork:
    net = RoadNetwork()
    for lane in range(2):
        net.add_lane(
            "a",
            "b",
            CircularLane(
                [0.0, 0.0],
                60.0 + 4.0 * lane,
                0.0,
                2 * np.pi - 1e-3,
                clockwise=True,
                line_types=(LineType.STRIPED, LineType.STRIPED),
                speed_limit=20.0,
            ),
        )
    net.add_lane("b", "c", StraightLane([0.0, 0.0], [100.0, 0.0], speed_limit=20.0))
    return net


def test_fast_road_falls_back_to_parent_on_curved_lanes() -> None:
    """On circular lanes (not straight) FastRoad and the traffic class use the parent code paths."""
    results = []
    for road_class in (Road, FastRoad):
        road = road_class(network=_circle_network(), np_random=np.random.RandomState(0))
        for lane in range(2):
            for k in range(6):
                lane_index = ("a", "b", lane)
                lane_obj = road.network.get_lane(lane_index)
                s = 30.0 * k + 7.0 * lane
                road.vehicles.append(
                    LaneKeepingIDMVehicle(
                        road,
                        lane_obj.position(s, 0),
                        lane_obj.heading_at(s),
                        12.0 + k,
                        target_lane_index=lane_index,
                    )
                )
        results.append(_drive(road, 60))
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-9)


def _random_road(road_class: type, seed: int, count: int = 40) -> Road:
    rng = np.random.default_rng(seed)
    road = road_class(network=straight_road_network(3, 3.75, 600.0), np_random=np.random.RandomState(seed))
    for _ in range(count):
        lane = int(rng.integers(3))
        x = float(rng.uniform(0.0, 600.0))
        y = lane * 3.75 + float(rng.normal(0.0, 0.6))
        road.vehicles.append(LaneKeepingIDMVehicle(road, [x, y], 0.0, 25.0))
    # Exact ties in longitudinal position, and an obstacle.
    road.vehicles.append(LaneKeepingIDMVehicle(road, [road.vehicles[0].position[0], 3.75], 0.0, 20.0))
    road.vehicles.append(LaneKeepingIDMVehicle(road, [road.vehicles[0].position[0], 3.75], 0.0, 21.0))
    road.objects.append(Obstacle(road, [300.0, 0.0]))
    return road


@pytest.mark.parametrize("seed", [0, 1])
def test_neighbour_vehicles_match_stock_for_every_vehicle_and_lane(seed: int) -> None:
    fast = _random_road(FastRoad, seed)
    stock = Road(network=fast.network, vehicles=fast.vehicles, road_objects=fast.objects)
    lanes = [("0", "1", i) for i in range(3)]
    for vehicle in fast.vehicles:
        for lane_index in [None, *lanes]:
            assert fast.neighbour_vehicles(vehicle, lane_index) == stock.neighbour_vehicles(
                vehicle, lane_index
            )


def test_closest_lane_index_matches_network() -> None:
    road = _random_road(FastRoad, 5)
    rng = np.random.default_rng(0)
    for _ in range(200):
        x, y, h = float(rng.uniform(-50, 700)), float(rng.uniform(-3, 11)), float(rng.uniform(-3.2, 3.2))
        for heading in (h, None):
            expected = road.network.get_closest_lane_index(np.array([x, y]), heading)
            assert road.closest_lane_index(x, y, heading) == expected


def test_connected_lanes_option_uses_parent_search() -> None:
    fast = _random_road(FastRoad, 2)
    fast.neighbour_vehicles_connected_lanes = True
    stock = Road(network=fast.network, vehicles=fast.vehicles, road_objects=fast.objects)
    stock.neighbour_vehicles_connected_lanes = True
    for vehicle in fast.vehicles[:10]:
        assert fast.neighbour_vehicles(vehicle) == stock.neighbour_vehicles(vehicle)


def test_index_follows_vehicle_list_changes_and_invalidate() -> None:
    road = _random_road(FastRoad, 1, count=10)
    ego = road.vehicles[5]
    front, _ = road.neighbour_vehicles(ego)
    blocker = LaneKeepingIDMVehicle(road, ego.position + np.array([1e-3, 0.0]), 0.0, 10.0)
    road.vehicles.append(blocker)
    assert road.neighbour_vehicles(ego)[0] is blocker
    blocker.position[0] += 1000.0  # moved by hand: stale until invalidate()
    road.invalidate()
    assert road.neighbour_vehicles(ego)[0] is front


def test_lane_keeping_vehicle_matches_idm_without_lane_change_on_stock_road() -> None:
    """The traffic subclass on highway-env's own Road and network behaves as its parent."""
    results = []
    for cls in (IDMVehicle, LaneKeepingIDMVehicle):
        road = Road(
            network=RoadNetwork.straight_road_network(3, speed_limit=30), np_random=np.random.RandomState(0)
        )
        for k in range(12):
            lane = road.network.get_lane(("0", "1", k % 3))
            x = 20.0 * k
            kwargs = {"enable_lane_change": False} if cls is IDMVehicle else {}
            road.vehicles.append(
                cls(
                    road, lane.position(x, 0.4 * (k % 2)), 0.01 * (k % 3), 18.0 + k, **kwargs
                )  # off-centre starts
            )
        trajectory = []
        for _ in range(80):
            road.act()
            road.step(1 / 15)
            trajectory.append(_states(road))
        results.append(np.array(trajectory))
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-9)


def test_lane_keeping_vehicle_refuses_lane_changes() -> None:
    road = Road(network=straight_road_network(), np_random=np.random.RandomState(0))
    with pytest.raises(ValueError, match="never changes lane"):
        LaneKeepingIDMVehicle(road, [0.0, 0.0], enable_lane_change=True)


def test_subclass_overriding_idm_uses_its_override() -> None:
    class Timid(LaneKeepingIDMVehicle):
        def acceleration(self, ego_vehicle, front_vehicle=None, rear_vehicle=None):  # type: ignore[no-untyped-def]
            return -1.0

    assert Timid.FAST_PATH is False
    road = FastRoad(network=straight_road_network(), np_random=np.random.RandomState(0))
    road.vehicles = [Timid(road, [float(10 * k), 0.0], 0.0, 20.0) for k in range(CROWDED)]
    road.act()
    assert all(v.action["acceleration"] == -1.0 for v in road.vehicles)


def test_own_lane_idm_is_the_generic_twin_bit_for_bit() -> None:
    """The traffic's own-lane IDM shortcut gives exactly ``idm_twins.acceleration``: free road, a
    leader closing in or pulling away, a leader that is a road object, a speed limit below the
    desired speed, and headings off the lane's."""
    from highway_env.vehicle.objects import Obstacle

    from highway_lc_hrl.vehicle import idm_twins

    road = FastRoad(network=straight_road_network(), np_random=np.random.RandomState(0))
    rng = np.random.default_rng(3)
    road.vehicles = [
        LaneKeepingIDMVehicle(
            road,
            [float(12 * k + rng.uniform(0, 5)), 4.0 * (k % 2) + rng.uniform(-0.5, 0.5)],
            heading=float(rng.uniform(-0.05, 0.05)),
            speed=float(rng.uniform(0, 40)),
            target_speed=float(rng.uniform(5, 45)),
        )
        for k in range(16)
    ]
    road.objects = [Obstacle(road, [400.0, 0.0])]
    checked = 0
    for vehicle in road.vehicles:
        front, _ = road.neighbour_vehicles(vehicle, vehicle.lane_index)
        x, y = vehicle.position.tolist()
        s, _ = idm_twins.straight_coordinates(vehicle.lane, x, y)
        expected = idm_twins.acceleration(vehicle, vehicle, front)
        assert vehicle._own_lane_acceleration(vehicle.lane, s, front) == expected
        checked += front is not None
    assert checked >= 10

    class OwnVelocity(LaneKeepingIDMVehicle):
        @property
        def velocity(self) -> np.ndarray:
            return 0.5 * self.speed * self.direction

    assert OwnVelocity.OWN_LANE_IDM is False and OwnVelocity.FAST_PATH is True
    assert LaneKeepingIDMVehicle.OWN_LANE_IDM is True


def test_traffic_never_leaves_its_lane() -> None:
    env = CarFollowingEnv(config={"vehicles_count": 30, "duration": 20.0})
    env.reset(seed=4)
    lanes = {id(v): v.lane_index for v in env.road.vehicles if v is not env.vehicle}
    ys = {id(v): float(v.position[1]) for v in env.road.vehicles if v is not env.vehicle}
    for _ in range(200):
        _, _, terminated, truncated, _ = env.step(np.array([0.0], dtype=np.float32))
        for v in env.road.vehicles:
            if v is not env.vehicle:
                assert v.lane_index == lanes[id(v)]
                assert float(v.position[1]) == ys[id(v)]
        if terminated or truncated:
            break


def test_deepcopy_of_fast_road_env_keeps_working() -> None:
    env = CarFollowingEnv()
    env.reset(seed=0)
    clone = copy.deepcopy(env)
    a = np.array([0.5], dtype=np.float32)
    for _ in range(5):
        o1 = env.step(a)[0]
        o2 = clone.step(a)[0]
    np.testing.assert_array_equal(o1, o2)


def _stock_twin(fast: FastRoad) -> Road:
    """highway-env's Road over the same network, vehicles and objects (the same lists)."""
    return Road(network=fast.network, vehicles=fast.vehicles, road_objects=fast.objects)


def _assert_same_neighbours(fast: FastRoad, vehicles: list) -> None:  # type: ignore[type-arg]
    stock = _stock_twin(fast)
    for vehicle in vehicles:
        for lane_index in [None, *[("0", "1", i) for i in range(3)]]:
            got = fast.neighbour_vehicles(vehicle, lane_index)
            want = stock.neighbour_vehicles(vehicle, lane_index)
            assert got[0] is want[0] and got[1] is want[1], (vehicle, lane_index, got, want)


def test_neighbours_of_a_vehicle_on_an_empty_road_are_none() -> None:
    """Stock Road returns (None, None) when no vehicle is on the road; FastRoad raised KeyError."""
    road = FastRoad(network=straight_road_network(3, 3.75, 600.0))
    outsider = LaneKeepingIDMVehicle(road, [100.0, 3.75], 0.0, 25.0)
    assert road.neighbour_vehicles(outsider) == (None, None)
    _assert_same_neighbours(road, [outsider])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_neighbours_of_vehicles_not_on_the_road_match_stock(seed: int) -> None:
    road = _random_road(FastRoad, seed, count=15)
    rng = np.random.default_rng(seed)
    outsiders = [
        cls(road, [float(rng.uniform(-20.0, 620.0)), float(rng.uniform(-2.0, 9.5))], 0.0, 20.0)
        for cls in (LaneKeepingIDMVehicle, IDMVehicle, Vehicle)
        for _ in range(10)
    ]
    outsiders.append(Vehicle(road, road.vehicles[3].position.copy(), 0.0, 20.0))  # on top of one
    _assert_same_neighbours(road, outsiders)


def test_replaced_vehicle_list_is_reindexed() -> None:
    """highway-env's interval predictors swap a vehicle for a copy in a new list of the same length."""
    road = _random_road(FastRoad, 3, count=12)
    _assert_same_neighbours(road, road.vehicles)  # builds the index
    original = road.vehicles[4]
    copy_ = LaneKeepingIDMVehicle(road, original.position + np.array([40.0, 0.0]), 0.0, 20.0)
    road.vehicles = [v if v is not original else copy_ for v in road.vehicles]
    _assert_same_neighbours(road, [*road.vehicles, original])


def test_vehicle_put_in_place_into_the_list_is_reindexed() -> None:
    road = _random_road(FastRoad, 4, count=12)
    _assert_same_neighbours(road, road.vehicles)
    newcomer = IDMVehicle(road, road.vehicles[2].position + np.array([25.0, 0.0]), 0.0, 22.0)
    road.vehicles[2] = newcomer
    stock = _stock_twin(road)
    assert road.neighbour_vehicles(newcomer) == stock.neighbour_vehicles(newcomer)


class _SlowLaneKeeper(LaneKeepingIDMVehicle):
    """Our class with its own ``act``: FastRoad must not batch it."""

    def act(self, action: dict | str | None = None) -> None:  # type: ignore[type-arg]
        super().act(action)
        self.action["acceleration"] = min(self.action["acceleration"], 0.5)


@pytest.mark.parametrize("count", [12, CROWDED])
def test_other_vehicle_classes_on_a_fast_road_step_as_on_a_stock_road(count: int) -> None:
    """A mix of our traffic, highway-env's IDM (lane changes on), plain Vehicles, an overriding subclass."""
    classes = [LaneKeepingIDMVehicle, IDMVehicle, Vehicle, _SlowLaneKeeper]
    roads = []
    for road_class in (FastRoad, Road):
        rng = np.random.default_rng(7)
        road = road_class(network=straight_road_network(3, 3.75, 2000.0), np_random=np.random.RandomState(7))
        for k in range(count):
            x, lane = 12.0 * k + float(rng.uniform(0, 3)), int(rng.integers(3))
            cls = classes[k % len(classes)]
            road.vehicles.append(cls(road, [x, 3.75 * lane], 0.0, float(rng.uniform(18.0, 30.0))))
        road.objects.append(Obstacle(road, [400.0, 3.75]))
        roads.append(road)
    trajectories = []
    for road in roads:
        states = []
        for _ in range(60):
            road.act()
            road.step(0.1)
            states.append(_states(road))
        trajectories.append(np.array(states))
    np.testing.assert_allclose(trajectories[0], trajectories[1], rtol=0, atol=1e-9)


class _ReversingLaneKeeper(LaneKeepingIDMVehicle):
    """highway-env's reversing IDM back, through the documented class constant."""

    MIN_SPEED = -40.0


def _stopped_queue(road_class: type, cls: type, count: int) -> Road:
    """``count`` cars per lane, each stopped 6 m (centre to centre) behind the next: IDM brakes."""
    road = road_class(network=straight_road_network(3, 3.75, 2000.0), np_random=np.random.RandomState(0))
    for lane in range(3):
        for k in range(count):
            kwargs = {"enable_lane_change": False} if cls is IDMVehicle else {}
            road.vehicles.append(cls(road, [100.0 + 6.0 * k, 3.75 * lane], 0.0, 0.5 * (k % 2), **kwargs))
    return road


@pytest.mark.parametrize("road_class", [FastRoad, Road])
def test_lane_keeping_traffic_stops_at_zero_instead_of_reversing(road_class: type) -> None:
    """Stopped too close behind a stopped car, highway-env's IDM brakes on and drives backwards;
    ours stops at 0 m/s (MIN_SPEED), on the fast road's own step of its traffic and on a stock
    road (the vehicle's own step) alike; a subclass setting MIN_SPEED negative reverses again,
    exactly as the stock class."""
    speeds: dict[type, np.ndarray] = {}
    for cls in (LaneKeepingIDMVehicle, IDMVehicle, _ReversingLaneKeeper):
        speeds[cls] = _drive(_stopped_queue(road_class, cls, 10), 30)[:, :, 3]
    assert speeds[IDMVehicle].min() < -0.5  # the stock IDM reverses
    assert speeds[LaneKeepingIDMVehicle].min() == 0.0  # ours stops exactly
    assert (speeds[LaneKeepingIDMVehicle][-1] == 0.0).sum() >= 20  # and stays stopped
    np.testing.assert_allclose(speeds[_ReversingLaneKeeper], speeds[IDMVehicle], rtol=0, atol=1e-9)


def test_stopping_traffic_fast_road_and_own_steps_agree_bit_for_bit() -> None:
    """The fast road's step of lane-keeping traffic applies the same stop-at-0 limit as the
    vehicle's own step (on a stock road), to the bit."""
    fast, stock = (_drive(_stopped_queue(c, LaneKeepingIDMVehicle, 10), 30) for c in (FastRoad, Road))
    np.testing.assert_array_equal(fast, stock)


@pytest.mark.parametrize("vehicles_count", [16, CROWDED])
@pytest.mark.parametrize("seed", [0, 1])
def test_fast_road_drives_lane_keeping_traffic_as_its_own_methods_bit_for_bit(
    seed: int, vehicles_count: int
) -> None:
    """FastRoad acts and steps LaneKeepingIDMVehicle itself (lane numbers from its table, leaders
    from its index); a stock Road calls each vehicle's own act and step. Dense traffic, short
    headways, the ego braking and accelerating through a lane change: the same states to the bit."""
    accelerations = 2.0 * np.sin(0.1 * np.arange(120))
    config = {"vehicles_count": vehicles_count, "traffic_headway_range": [0.7, 1.6]}
    fast = _run_env(LaneChangeEnv, config, seed, 120, accelerations)
    own = _run_env(LaneChangeEnv, {**config, "fast_simulation": False}, seed, 120, accelerations)
    assert fast.shape == own.shape and fast.shape[1] == vehicles_count + 1
    np.testing.assert_array_equal(fast, own)
