"""A highway-env ``Road`` with a per-lane sorted neighbour index, lane-keeping traffic in floats and a
sweep-line collision broad phase.

highway-env's ``Road.neighbour_vehicles`` scans every vehicle for every query (O(N) per query, O(N^2)
per frame), ``Road.step`` runs the pairwise collision check on all O(N^2) pairs, and its vehicles
compute their laws with numpy on scalars. :class:`FastRoad` keeps the parent's semantics and
answers the same questions faster:

- **Neighbour search.** Once per frame (lazily, after the vehicles moved) every vehicle and object is
  projected on every straight lane; those on a lane (highway-env's ``on_lane`` rule with its 1 m
  lateral margin) are kept sorted by longitudinal coordinate. A query is then a bisection. Ties in
  the longitudinal coordinate are resolved exactly as the parent resolves them (the later vehicle in
  ``vehicles + objects`` is the front one, the earlier the rear one).
- **Lane-keeping traffic.** :class:`~highway_lc_hrl.vehicle.LaneKeepingIDMVehicle` on straight
  lanes is acted and stepped by the road in one loop (its own laws, the lane's numbers from the
  road's lane table, the leader from the index), bit for bit its own ``act`` and ``step``.
- **Collision broad phase.** A sweep along x keeps only the pairs within the parent's own spherical
  pre-check bound; they go through the parent's ``handle_collisions`` (the exact polygon test), in
  the parent's order.
- **Closest lane.** :meth:`closest_lane_index` is highway-env's ``get_closest_lane_index`` in floats
  for straight lanes.
- **Stock IDM + MOBIL traffic.** highway-env's own ``IDMVehicle`` (and any subclass keeping its
  methods) is acted and stepped by :mod:`highway_lc_hrl.vehicle.idm_twins`, its methods in floats;
  the vehicles stay highway-env's class.

The scene has tens of vehicles: at that size Python floats beat numpy's per-call overhead (a
vectorised traffic path, removed on 2026-12-24, was slower up to 60 vehicles and 7 % faster at 100:
README, Speed).

Fallbacks: a lane that is not a ``StraightLane``, or ``neighbour_vehicles_connected_lanes=True``, is
answered by the parent's code; so are the ``act``/``step`` of vehicle classes other than
:class:`~highway_lc_hrl.vehicle.LaneKeepingIDMVehicle` and stock ``IDMVehicle`` (each vehicle's own
methods run). The index is
rebuilt after every :meth:`step`, whenever the number of vehicles or objects changes or
``road.vehicles`` / ``road.objects`` is replaced by another list (highway-env's interval predictors
do this), when the queried vehicle is in ``road.vehicles`` but not in the index (it was put there by
hand), and on :meth:`invalidate` (call it after moving vehicles by hand between steps).

Queries about a vehicle that is not on the road (not in ``road.vehicles``) are answered like the
parent's: its position is projected on the lane and the road's vehicles around it are returned,
``(None, None)`` when there are none (an empty road, for instance).
"""

from __future__ import annotations

import math
from bisect import bisect_left
from typing import Any

import numpy as np
from highway_env.road.lane import AbstractLane
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.objects import Landmark

from highway_lc_hrl.road.batch_rules import batch_act_ok, batch_step_ok, clearly_apart
from highway_lc_hrl.road.lane_table import LaneIndexEntry, LaneTable
from highway_lc_hrl.vehicle import idm_twins
from highway_lc_hrl.vehicle.idm_twins import clip, straight_steering
from highway_lc_hrl.vehicle.laws import bicycle_step, stopping_acceleration

_TWO_PI = 2.0 * math.pi
_HALF_LANE_END = AbstractLane.VEHICLE_LENGTH / 2


class FastRoad(Road):
    """highway-env ``Road`` with the same behaviour and faster neighbour and collision queries.

    Accepts the parent's constructor arguments unchanged.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._table: LaneTable | None = None
        self._index: dict[LaneIndex, LaneIndexEntry] | None = None
        self._index_entities: list[Any] = []
        self._index_key: tuple[int, int] = (-1, -1)
        self._index_lists: tuple[Any, Any] = (None, None)
        self._entity_position: dict[int, int] = {}

    # ------------------------------------------------------------------ bookkeeping
    def invalidate(self, network: bool = False) -> None:
        """Forget the neighbour index; the next query rebuilds it.

        :param network: also forget the lane geometry; pass ``True`` after adding lanes to the
            network in place (replacing ``road.network`` is detected by itself).
        """
        self._index = None
        if network:
            self._table = None

    def _lane_table(self) -> LaneTable:
        table = self._table
        if table is None or table.network is not self.network:
            table = self._table = LaneTable(self.network)
            self._index = None
        return table

    def _neighbour_index(self) -> dict[LaneIndex, LaneIndexEntry]:
        table = self._lane_table()
        key = (len(self.vehicles), len(self.objects))
        lists = self._index_lists
        if (
            self._index is not None
            and key == self._index_key
            and lists[0] is self.vehicles
            and lists[1] is self.objects
        ):
            return self._index
        entities = [v for v in self.vehicles + self.objects if not isinstance(v, Landmark)]
        index: dict[LaneIndex, LaneIndexEntry] = {}
        if entities and table.straight_position:
            positions = np.array([e.position for e in entities], dtype=np.float64).reshape(-1, 2)
            index = table.sorted_on_lanes(positions.tolist())
        self._index = index
        self._index_entities = entities
        self._index_key = key
        self._index_lists = (self.vehicles, self.objects)
        self._entity_position = {id(e): k for k, e in enumerate(entities)}
        return index

    # ------------------------------------------------------------------ queries
    def closest_lane_index(self, x: float, y: float, heading: float | None = None) -> LaneIndex:
        """``RoadNetwork.get_closest_lane_index`` in floats [m, m, rad]; the parent's code elsewhere."""
        table = self._lane_table()
        if not table.all_straight:
            return self.network.get_closest_lane_index(np.array([x, y]), heading)
        return table.indexes[_closest_straight_lane(table, x, y, heading)]

    def neighbour_vehicles(self, vehicle: Any, lane_index: LaneIndex | None = None) -> tuple[Any, Any]:
        """The preceding and following vehicles of ``vehicle`` on ``lane_index`` (parent's semantics).

        :param vehicle: the vehicle whose neighbours are wanted.
        :param lane_index: the lane to search, by default the vehicle's own; the vehicle is projected
            on it.
        :return: (front, rear), each ``None`` when absent.
        """
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        if self.neighbour_vehicles_connected_lanes:
            return super().neighbour_vehicles(vehicle, lane_index)
        table = self._lane_table()
        k = table.straight_position.get(lane_index)
        if k is None:
            return super().neighbour_vehicles(vehicle, lane_index)
        index = self._neighbour_index()
        if id(vehicle) not in self._entity_position and any(v is vehicle for v in self.vehicles):
            # On the road but not in the index: the list was edited in place; rebuild.
            self.invalidate()
            index = self._neighbour_index()
        entry = index.get(lane_index)
        if entry is None:  # no entity on the road at all
            return None, None
        entities = self._index_entities
        sx, sy, d0, d1 = table.params[k][:4]
        x, y = vehicle.position.tolist()
        s = (x - sx) * d0 + (y - sy) * d1
        s_list = entry.s_list
        j = bisect_left(s_list, s)
        return _front_in(entry, entities, vehicle, j), _rear_in(entry, entities, vehicle, j)

    # ------------------------------------------------------------------ simulation
    def act(self) -> None:
        """Decide the actions of each entity on the road.

        Lane-keeping IDM vehicles on straight lanes are evaluated by :meth:`_act_lane_keeping` (their
        own ``act``, bit for bit), stock ``IDMVehicle`` by :func:`idm_twins.act`; every other
        vehicle's own ``act`` is called. Actions only
        read positions and velocities, which no ``act`` changes, so the order does not matter.
        """
        self.invalidate()
        table = self._lane_table()
        batch: list[Any] = []
        ok_by_type: dict[type, bool] = {}
        twin_by_type: dict[type, bool] = {}
        for vehicle in self.vehicles:
            cls = type(vehicle)
            ok = ok_by_type.get(cls)
            if ok is None:
                ok = ok_by_type[cls] = batch_act_ok(cls)
                twin_by_type[cls] = idm_twins.fast_path_ok(cls)
            if twin_by_type[cls]:
                idm_twins.act(vehicle)
            elif (
                ok
                and not vehicle.crashed
                and vehicle.acceleration_override is None
                and vehicle.lane_index == vehicle.target_lane_index
                and vehicle.lane_index in table.straight_position
            ):
                batch.append(vehicle)
            else:
                vehicle.act()
        self._act_lane_keeping(batch, table)

    def _act_lane_keeping(self, batch: list[Any], table: LaneTable) -> None:
        """``LaneKeepingIDMVehicle.act`` of each vehicle of ``batch``, bit for bit, with the lane's
        numbers from the lane table and the leader from this frame's neighbour index (the vehicle's
        own ``act`` reads them from the lane object and asks :meth:`neighbour_vehicles` each time).

        A vehicle whose lane object is not its lane index's, that is near its lane's end (the
        parent's ``follow_road`` may hand over), or whose class overrides its geometry
        (``OWN_LANE_IDM``), runs its own ``act``; so does every vehicle when the parent's neighbour
        search is asked for (``neighbour_vehicles_connected_lanes``).
        """
        if self.neighbour_vehicles_connected_lanes:
            for vehicle in batch:
                vehicle.act()
            return
        index = self._neighbour_index()
        entities = self._index_entities
        params = table.params
        lanes = table.lanes
        straight_position = table.straight_position
        for vehicle in batch:
            k = straight_position[vehicle.lane_index]
            lane = lanes[k]
            sx, sy, d0, d1, length, lane_heading, _ = params[k]
            x, y = vehicle.position.tolist()
            dx = x - sx
            dy = y - sy
            s = dx * d0 + dy * d1
            if (
                not vehicle.OWN_LANE_IDM
                or vehicle.lane is not lane
                or vehicle.road is not self
                or s > length - _HALF_LANE_END
            ):
                vehicle.act()
                continue
            limit = vehicle.MAX_STEERING_ANGLE
            steering = clip(straight_steering(vehicle, lane_heading, dx * -d1 + dy * d0), -limit, limit)
            entry = index.get(vehicle.lane_index)
            front = None
            if entry is not None:
                front = _front_in(entry, entities, vehicle, bisect_left(entry.s_list, s))
            if not front:
                command = vehicle.own_lane_idm(lane.speed_limit, s, None, 0.0)
            else:
                fx, fy = front.position.tolist()
                command = vehicle.own_lane_idm(lane.speed_limit, s, front, (fx - sx) * d0 + (fy - sy) * d1)
            acc_max = vehicle.ACC_MAX
            vehicle.action = {"steering": steering, "acceleration": clip(command, -acc_max, acc_max)}

    def step(self, dt: float) -> None:
        """Step every vehicle, then resolve collisions after a sweep-line broad phase.

        Lane-keeping IDM vehicles that are not crashed are integrated by :meth:`_step_lane_keeping`
        (``IDMVehicle.step``: timer, ``clip_actions``, kinematic bicycle, lane update); every other
        vehicle's own ``step`` is called.

        :param dt: timestep [s]
        """
        self.step_vehicles(dt)
        self.resolve_collisions(dt)

    def step_vehicles(self, dt: float) -> None:
        """The first half of :meth:`step`: integrate every vehicle over ``dt`` [s], no collisions.

        A subclass whose vehicles move by other means (a co-simulation) extends this hook.
        """
        vehicles = self.vehicles
        batch: list[Any] = []
        ok_by_type: dict[type, bool] = {}
        twin_by_type: dict[type, bool] = {}
        for vehicle in vehicles:
            cls = type(vehicle)
            ok = ok_by_type.get(cls)
            if ok is None:
                ok = ok_by_type[cls] = batch_step_ok(cls)
                twin_by_type[cls] = idm_twins.fast_path_ok(cls)
            if twin_by_type[cls]:
                idm_twins.step(vehicle, dt)
            elif (
                ok
                and not vehicle.crashed
                and vehicle.impact is None
                and not self.record_history
                and getattr(vehicle, "acceleration_override", None) is None  # its own step stops it at 0
            ):
                batch.append(vehicle)
            else:
                vehicle.step(dt)
        self._step_lane_keeping(batch, dt)
        self.invalidate()

    def _step_lane_keeping(self, batch: list[Any], dt: float) -> None:
        """``LaneKeepingIDMVehicle.step`` of each vehicle of ``batch`` (none crashed, no impact, no
        override, no history recorded), bit for bit, its lane update through the lane table.

        :param dt: timestep [s]
        """
        table = self._lane_table()
        lanes = table.lanes
        all_straight = table.all_straight
        for vehicle in batch:
            if vehicle.road is not self:
                vehicle.step(dt)
                continue
            vehicle.timer += dt
            # Vehicle.clip_actions, not crashed
            action = vehicle.action
            steering = action["steering"] = float(action["steering"])
            command = action["acceleration"] = float(action["acceleration"])
            speed = vehicle.speed
            if speed > vehicle.MAX_SPEED:
                command = action["acceleration"] = min(command, 1.0 * (vehicle.MAX_SPEED - speed))
            elif speed < vehicle.MIN_SPEED:
                command = action["acceleration"] = max(command, 1.0 * (vehicle.MIN_SPEED - speed))
            speed = float(speed)
            if vehicle.MIN_SPEED >= 0.0:
                command = action["acceleration"] = stopping_acceleration(command, speed, dt)
            position = vehicle.position
            x, y = position.tolist()
            x, y, heading, speed, _, _, _ = bicycle_step(
                x, y, float(vehicle.heading), speed, steering, command, vehicle.LENGTH, dt
            )
            position[0] = x
            position[1] = y
            vehicle.heading = heading
            vehicle.speed = speed
            if all_straight:
                k = _closest_straight_lane(table, x, y, heading)
                vehicle.lane_index = table.indexes[k]
                vehicle.lane = lanes[k]
            else:
                vehicle.on_state_update()

    def resolve_collisions(self, dt: float) -> None:
        """The second half of :meth:`step`: highway-env's collision test on every pair that a
        broad phase (:func:`_broad_phase`) cannot rule out, in the parent's order.

        :param dt: the timestep just integrated [s] (the parent's broad phase reaches ``v dt``).
        """
        vehicles = self.vehicles
        n = len(vehicles)
        if n > 1:
            pairs = [
                (i, j)
                for i, j in _broad_phase(vehicles, dt)
                if not clearly_apart(vehicles[i], vehicles[j], dt)
            ]
        else:
            pairs = []
        objects = self.objects
        if not objects:
            for i, j in pairs:
                vehicles[i].handle_collisions(vehicles[j], dt)
            return
        # With road objects, keep the parent's interleaving: vehicle i's pairs, then its objects.
        p = 0
        for i, vehicle in enumerate(vehicles):
            while p < len(pairs) and pairs[p][0] == i:
                vehicle.handle_collisions(vehicles[pairs[p][1]], dt)
                p += 1
            for other in objects:
                vehicle.handle_collisions(other, dt)


def _front_in(entry: LaneIndexEntry, entities: list[Any], vehicle: Any, j: int) -> Any:
    """The parent's front vehicle of ``vehicle`` at ``s`` [m] on a lane: the smallest ``s_v >= s``,
    excluding the vehicle itself; among equal ``s_v`` the parent keeps the last one in iteration
    order, which is the last one of the sorted run. ``j`` is ``bisect_left(entry.s_list, s)``."""
    s_list = entry.s_list
    order = entry.order_list
    n = len(s_list)
    i = j
    while i < n and entities[order[i]] is vehicle:
        i += 1
    if i >= n:
        return None
    s_front = s_list[i]
    last = i
    while last + 1 < n and s_list[last + 1] == s_front:
        last += 1
    while entities[order[last]] is vehicle:
        last -= 1
    return entities[order[last]]


def _rear_in(entry: LaneIndexEntry, entities: list[Any], vehicle: Any, j: int) -> Any:
    """The parent's rear vehicle: the largest ``s_v < s``; among equal ``s_v`` the first one in
    iteration order. ``j`` is ``bisect_left(entry.s_list, s)``."""
    s_list = entry.s_list
    order = entry.order_list
    i = j - 1
    while i >= 0 and entities[order[i]] is vehicle:
        i -= 1
    if i < 0:
        return None
    s_rear = s_list[i]
    first = i
    while first - 1 >= 0 and s_list[first - 1] == s_rear:
        first -= 1
    while entities[order[first]] is vehicle:
        first += 1
    return entities[order[first]]


def _closest_straight_lane(table: LaneTable, x: float, y: float, heading: float | None) -> int:
    """The position in ``table`` of highway-env's ``get_closest_lane_index`` of the point (x, y) [m]
    with heading [rad] (or none), every lane of the network being straight."""
    best = math.inf
    best_k = 0
    for k, (sx, sy, d0, d1, length, lane_heading, _) in enumerate(table.params):
        dx = x - sx
        dy = y - sy
        s = dx * d0 + dy * d1
        r = dx * -d1 + dy * d0
        beyond = s - length
        before = 0.0 - s
        # max(a, 0.0) written out: 0.0 only when a < 0.0 (as max keeps its first argument on ties)
        distance = abs(r) + (0.0 if beyond < 0.0 else beyond) + (0.0 if before < 0.0 else before)
        if heading is not None:
            distance += 1.0 * abs(((heading - lane_heading + math.pi) % _TWO_PI) - math.pi)
        if distance < best:
            best = distance
            best_k = k
    return best_k


def _broad_phase(vehicles: list[Any], dt: float) -> list[tuple[int, int]]:
    """The pairs ``(i, j)``, ``i < j`` in list order, that highway-env's spherical pre-check of
    ``handle_collisions`` may not skip: ``|p_j - p_i| <= (D_i + D_j) / 2 + v_i dt`` (diagonals D
    [m], speed v [m/s], dt [s]), with a 1e-6 m tolerance that keeps it conservative; the exact test
    decides. A sweep along x over the vehicles sorted by x: only pairs closer in x than the largest
    bound are measured (tens of vehicles: Python floats beat numpy's per-call overhead).
    """
    n = len(vehicles)
    xy = np.array([v.position for v in vehicles], dtype=np.float64).reshape(n, 2).tolist()
    diagonals = [float(v.diagonal) for v in vehicles]
    reach = [float(v.speed) * dt for v in vehicles]
    # the largest bound any pair can have, with a margin for rounding
    widest = max(diagonals) + max(max(reach), 0.0) + 1e-6
    widest += 1e-9 * abs(widest) + 1e-9
    by_x = sorted(range(n), key=lambda k: xy[k][0])
    pairs: list[tuple[int, int]] = []
    for a, i in enumerate(by_x):
        xi, yi = xy[i]
        for b in range(a + 1, n):
            j = by_x[b]
            xj, yj = xy[j]
            if xj - xi > widest:
                break
            first, second = (i, j) if i < j else (j, i)
            dx = xj - xi
            dy = yj - yi
            bound = (diagonals[first] + diagonals[second]) / 2 + reach[first] + 1e-6
            if math.sqrt(dx * dx + dy * dy) <= bound:
                pairs.append((first, second))
    pairs.sort()
    return pairs
