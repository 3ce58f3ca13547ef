"""A highway-env ``Road`` with a per-lane sorted neighbour index and a vectorised collision broad phase.

highway-env's ``Road.neighbour_vehicles`` scans every vehicle for every query (O(N) per query, O(N^2)
per frame) and ``Road.step`` runs the pairwise collision check on all O(N^2) pairs. :class:`FastRoad`
keeps the parent's semantics and answers the same questions faster:

- **Neighbour search.** Once per frame (lazily, after the vehicles moved) every vehicle and object is
  projected on every straight lane in one vectorised pass; those on a lane (highway-env's
  ``on_lane`` rule with its 1 m lateral margin) are kept sorted by longitudinal coordinate. A query
  is then a bisection. Ties in the longitudinal coordinate are resolved exactly as the parent
  resolves them (the later vehicle in ``vehicles + objects`` is the front one, the earlier the
  rear one).
- **Collision broad phase.** All pairwise centre distances are computed at once and compared to the
  parent's own spherical pre-check bound; only the surviving pairs go through the parent's
  ``handle_collisions`` (the exact polygon test), in the parent's order.
- **Closest lane.** :meth:`closest_lane_index` is highway-env's ``get_closest_lane_index`` in floats
  for straight lanes, used by :class:`~highway_lc_hrl.vehicle.LaneKeepingIDMVehicle`.

- **Stock IDM + MOBIL traffic.** highway-env's own ``IDMVehicle`` (and any subclass keeping its
  methods) is acted and stepped by :mod:`highway_lc_hrl.vehicle.idm_twins`, its methods in floats;
  the vehicles stay highway-env's class.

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
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark, RoadObject

from highway_lc_hrl.road.batch_rules import (
    IDM_PARAMETERS,
    STEP_PARAMETERS,
    batch_act_ok,
    batch_step_ok,
    clearly_apart,
    clip_array,
    not_zero_array,
)
from highway_lc_hrl.road.lane_table import LaneIndexEntry, LaneTable, wrap_to_pi
from highway_lc_hrl.vehicle import idm_twins
from highway_lc_hrl.vehicle.laws import (
    bicycle_step_array,
    idm_acceleration_array,
    idm_desired_gap_array,
    stopping_acceleration_array,
)

_TWO_PI = 2.0 * math.pi
#: Below this many lane-keeping IDM vehicles, per-vehicle float math beats numpy's per-call overhead.
BATCH_MIN_VEHICLES = 24
_HALF_LANE_END = AbstractLane.VEHICLE_LENGTH / 2
_STANDARD_VELOCITY = (Vehicle.velocity, RoadObject.velocity)
#: Marker of an ambiguous vectorised neighbour answer (equal longitudinal coordinates).
_TIE = object()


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
            index = table.sorted_on_lanes(positions)
        self._index = index
        self._index_entities = entities
        self._index_key = key
        self._index_lists = (self.vehicles, self.objects)
        self._entity_position = {id(e): k for k, e in enumerate(entities)}
        return index

    def _entity_velocities(self, rows: list[int]) -> np.ndarray:
        """World velocities [m/s] of the indexed entities ``rows``, shape (len(rows), 2)."""
        entities = self._index_entities
        picked = [entities[k] for k in rows]
        speeds = np.array([e.speed for e in picked], dtype=np.float64)
        headings = np.array([e.heading for e in picked], dtype=np.float64)
        velocities = np.stack([speeds * np.cos(headings), speeds * np.sin(headings)], axis=1)
        for r, e in enumerate(picked):
            if type(e).velocity not in _STANDARD_VELOCITY:
                velocities[r] = e.velocity
        return velocities

    # ------------------------------------------------------------------ queries
    def closest_lane_index(self, x: float, y: float, heading: float | None = None) -> LaneIndex:
        """``RoadNetwork.get_closest_lane_index`` in floats [m, m, rad]; the parent's code elsewhere."""
        table = self._lane_table()
        if not table.all_straight:
            return self.network.get_closest_lane_index(np.array([x, y]), heading)
        best = math.inf
        best_k = 0
        for k, (sx, sy, d0, d1, length, lane_heading, _) in enumerate(table.params):
            dx = x - sx
            dy = y - sy
            s = dx * d0 + dy * d1
            r = dx * -d1 + dy * d0
            distance = abs(r) + max(s - length, 0.0) + max(0.0 - s, 0.0)
            if heading is not None:
                distance += 1.0 * abs(((heading - lane_heading + math.pi) % _TWO_PI) - math.pi)
            if distance < best:
                best = distance
                best_k = k
        return table.indexes[best_k]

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
        n = len(s_list)
        order = entry.order
        j = bisect_left(s_list, s)
        # Front: the smallest s_v >= s, excluding the vehicle itself; among equal s_v the parent keeps
        # the last one in iteration order, which is the last one of the sorted run.
        front = None
        i = j
        while i < n and entities[order[i]] is vehicle:
            i += 1
        if i < n:
            s_front = s_list[i]
            last = i
            while last + 1 < n and s_list[last + 1] == s_front:
                last += 1
            while entities[order[last]] is vehicle:
                last -= 1
            front = entities[order[last]]
        # Rear: the largest s_v < s; among equal s_v the parent keeps the first one in iteration order.
        rear = None
        i = j - 1
        while i >= 0 and entities[order[i]] is vehicle:
            i -= 1
        if i >= 0:
            s_rear = s_list[i]
            first = i
            while first - 1 >= 0 and s_list[first - 1] == s_rear:
                first -= 1
            while entities[order[first]] is vehicle:
                first += 1
            rear = entities[order[first]]
        return front, rear

    # ------------------------------------------------------------------ simulation
    def act(self) -> None:
        """Decide the actions of each entity on the road.

        Lane-keeping IDM vehicles on straight lanes are evaluated in one vectorised batch (the same
        formulas as ``IDMVehicle.act``); every other vehicle's own ``act`` is called. Actions only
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
        if len(batch) >= BATCH_MIN_VEHICLES:
            self._act_batch(batch, table)
        else:
            for vehicle in batch:
                vehicle.act()

    def _act_batch(self, batch: list[Any], table: LaneTable) -> None:
        """Vectorised ``IDMVehicle.act`` (lane keeping, straight lanes) for ``batch``."""
        k = len(batch)
        lane_params = np.array([table.params[table.straight_position[v.lane_index]] for v in batch])
        sx, sy, d0, d1, length, lane_heading = (lane_params[:, i] for i in range(6))
        params = np.array([IDM_PARAMETERS(v) for v in batch], dtype=np.float64)
        cam, camin, delta, d_wanted, t_wanted, acc_max, max_steer, kp_lat, kp_head, veh_length, target = (
            params.T
        )
        positions = np.array([v.position for v in batch], dtype=np.float64).reshape(k, 2)
        headings = np.array([v.heading for v in batch], dtype=np.float64)
        speeds = np.array([v.speed for v in batch], dtype=np.float64)
        limits = np.array(
            [math.nan if v.lane.speed_limit is None else v.lane.speed_limit for v in batch], dtype=np.float64
        )
        dx = positions[:, 0] - sx
        dy = positions[:, 1] - sy
        s = dx * d0 + dy * d1
        lat = dx * -d1 + dy * d0

        # Lane end: the parent's follow_road may hand over to a next road; let it.
        at_end = s > length - _HALF_LANE_END
        fronts, front_s = self._fronts(batch, s)
        fallback = at_end | np.array([f is _TIE for f in fronts])

        # Lateral: ControlledVehicle.steering_control on a straight lane.
        nz_speed = not_zero_array(speeds)
        heading_command = np.arcsin(clip_array(-kp_lat * lat / nz_speed, -1, 1))
        heading_ref = lane_heading + clip_array(heading_command, -np.pi / 4, np.pi / 4)
        heading_rate_command = kp_head * wrap_to_pi(heading_ref - headings)
        slip_angle = np.arcsin(clip_array(veh_length / 2 / nz_speed * heading_rate_command, -1, 1))
        steering = clip_array(np.arctan(2 * np.tan(slip_angle)), -max_steer, max_steer)
        steering = clip_array(steering, -max_steer, max_steer)

        # Longitudinal: IDMVehicle.acceleration.
        target = np.where(
            np.isnan(limits), target, clip_array(target, 0, np.where(np.isnan(limits), 0, limits))
        )
        # A free road is gap = inf, s* = 0: the interaction term is exactly 0 there.
        gap = np.full(k, np.inf)
        d_star = np.zeros(k)
        has_front = np.array([f is not None and f is not _TIE for f in fronts])
        if has_front.any():
            rows = np.flatnonzero(has_front)
            front_velocity = self._entity_velocities([self._entity_position[id(fronts[i])] for i in rows])
            cos_h, sin_h = np.cos(headings[rows]), np.sin(headings[rows])
            v = speeds[rows]
            dv = (v * cos_h - front_velocity[:, 0]) * cos_h + (v * sin_h - front_velocity[:, 1]) * sin_h
            d_star[rows] = idm_desired_gap_array(
                v, dv, d_wanted[rows] + v * t_wanted[rows], cam[rows], -camin[rows]
            )
            gap[rows] = not_zero_array(front_s[rows] - s[rows])
        acceleration = idm_acceleration_array(speeds, np.abs(not_zero_array(target)), gap, d_star, cam, delta)
        acceleration = clip_array(acceleration, -acc_max, acc_max)

        steering_list = steering.tolist()
        acceleration_list = acceleration.tolist()
        fallback_list = fallback.tolist()
        for i, vehicle in enumerate(batch):
            if fallback_list[i]:
                vehicle.act()
            else:
                vehicle.action = {"steering": steering_list[i], "acceleration": acceleration_list[i]}

    def _fronts(self, batch: list[Any], s: np.ndarray) -> tuple[list[Any], np.ndarray]:
        """Front vehicle of each batch vehicle on its own lane, and its longitudinal coordinate.

        Returns ``_TIE`` where equal coordinates make the vectorised answer ambiguous (the caller
        then uses the exact scalar path).
        """
        index = self._neighbour_index()
        entities = self._index_entities
        position = self._entity_position
        fronts: list[Any] = [None] * len(batch)
        front_s = np.zeros(len(batch))
        groups: dict[LaneIndex, list[int]] = {}
        for i, vehicle in enumerate(batch):
            groups.setdefault(vehicle.lane_index, []).append(i)
        for lane_index, rows in groups.items():
            entry = index[lane_index]
            n = len(entry.s)
            rows_arr = np.array(rows)
            own = np.array([position[id(batch[i])] for i in rows])
            j = np.searchsorted(entry.s, s[rows_arr], side="left")
            j_clipped = np.minimum(j, max(n - 1, 0))
            found = (j < n) & (entry.order[j_clipped] == own) if n else np.zeros(len(rows), bool)
            f = j + 1
            has = found & (f < n)
            if n:
                s_arr = entry.s
                f_c = np.minimum(f, n - 1)
                f_next = np.minimum(f + 1, n - 1)
                tie = has & ((s_arr[f_c] == s_arr[j_clipped]) | ((f + 1 < n) & (s_arr[f_next] == s_arr[f_c])))
            else:
                tie = np.zeros(len(rows), bool)
            for r in np.flatnonzero(~found | tie).tolist():
                fronts[rows[r]] = _TIE  # ambiguous (or not on its lane's index): the exact scalar path
            ok = np.flatnonzero(has & ~tie)
            if ok.size:
                targets = entry.order[f[ok]].tolist()
                values = entry.s[f[ok]]
                for r, e, value in zip(ok.tolist(), targets, values.tolist(), strict=True):
                    fronts[rows[r]] = entities[e]
                    front_s[rows[r]] = value
        return fronts, front_s

    def step(self, dt: float) -> None:
        """Step every vehicle, then resolve collisions with a vectorised broad phase.

        Lane-keeping IDM vehicles that are not crashed are integrated in one vectorised batch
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
        if len(batch) >= BATCH_MIN_VEHICLES:
            self._step_batch(batch, dt)
        else:
            for vehicle in batch:
                vehicle.step(dt)
        self.invalidate()

    def resolve_collisions(self, dt: float) -> None:
        """The second half of :meth:`step`: highway-env's collision test on every pair that a
        vectorised broad phase cannot rule out, in the parent's order.

        :param dt: the timestep just integrated [s] (the parent's broad phase reaches ``v dt``).
        """
        vehicles = self.vehicles
        n = len(vehicles)
        if n > 1:
            positions = np.array([v.position for v in vehicles], dtype=np.float64).reshape(n, 2)
            diagonals = np.array([v.diagonal for v in vehicles], dtype=np.float64)
            reach = np.array([v.speed for v in vehicles], dtype=np.float64) * dt
            delta = positions[None, :, :] - positions[:, None, :]
            distance = np.sqrt(delta[..., 0] ** 2 + delta[..., 1] ** 2)
            # The parent skips a pair (i < j) when |p_j - p_i| > (D_i + D_j) / 2 + v_i dt; a small
            # tolerance keeps the broad phase conservative, the parent's test then decides exactly.
            bound = (diagonals[:, None] + diagonals[None, :]) / 2 + reach[:, None] + 1e-6
            candidates = np.triu(distance <= bound, k=1)
            rows, cols = np.nonzero(candidates)
            pairs = [
                (i, j)
                for i, j in zip(rows.tolist(), cols.tolist(), strict=True)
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

    def _step_batch(self, batch: list[Any], dt: float) -> None:
        """Vectorised ``IDMVehicle.step`` for ``batch`` (none crashed, no pending impact)."""
        table = self._lane_table()
        k = len(batch)
        params = np.array([STEP_PARAMETERS(v) for v in batch], dtype=np.float64)
        speed, heading, max_speed, min_speed, length, timer = params.T
        actions = [v.action for v in batch]
        steering = np.array([float(a["steering"]) for a in actions], dtype=np.float64)
        acceleration = np.array([float(a["acceleration"]) for a in actions], dtype=np.float64)
        # Vehicle.clip_actions
        acceleration = np.where(
            speed > max_speed,
            np.minimum(acceleration, 1.0 * (max_speed - speed)),
            np.where(speed < min_speed, np.maximum(acceleration, 1.0 * (min_speed - speed)), acceleration),
        )
        # LaneKeepingIDMVehicle.step: with MIN_SPEED >= 0 a braking step stops at 0
        acceleration = stopping_acceleration_array(acceleration, speed, dt, min_speed >= 0.0)
        positions = np.array([v.position for v in batch], dtype=np.float64).reshape(k, 2)
        x, y, new_heading, new_speed = bicycle_step_array(
            positions[:, 0], positions[:, 1], heading, speed, steering, acceleration, length, dt
        )
        new_timer = timer + dt
        lanes = table.closest_lanes(x, y, new_heading)
        rows = zip(
            batch,
            actions,
            steering.tolist(),
            acceleration.tolist(),
            x.tolist(),
            y.tolist(),
            new_heading.tolist(),
            new_speed.tolist(),
            new_timer.tolist(),
            lanes,
            strict=True,
        )
        get_lane = self.network.get_lane
        for vehicle, action, st, acc, xi, yi, hi, vi, ti, lane_index in rows:
            action["steering"] = st
            action["acceleration"] = acc
            position = vehicle.position
            position[0] = xi
            position[1] = yi
            vehicle.heading = hi
            vehicle.speed = vi
            vehicle.timer = ti
            if lane_index is None:
                vehicle.on_state_update()
            elif lane_index != vehicle.lane_index:
                vehicle.lane_index = lane_index
                vehicle.lane = get_lane(lane_index)
