"""Who can enter the ego's path: every vehicle's lanes over a short prediction, in one lane frame.

The ego's *corridor* is its lane of origin and its target lane. A vehicle is in the corridor when
its predicted footprint overlaps one of those lanes within the prediction horizon, whatever its
``lane_index`` says: a vehicle changing lane counts in the lane it moves into from the moment it
starts. The prediction:

- longitudinal: constant speed (only the present longitudinal position is used by the rules; the
  rules themselves predict gaps at constant speed);
- lateral: constant lateral speed for the horizon ``H`` [s], stopped at the centre of the
  vehicle's target lane when it has one (highway-env's ``target_lane_index`` differing from its
  ``lane_index``); a lateral speed below ``lateral_speed_threshold`` [m/s] is lane keeping;
- the lanes *claimed* by a vehicle are the lanes its footprint (length x width, axis-aligned in
  the lane frame) overlaps now, the lanes its footprint sweeps over the horizon, and its target
  lane.

Positions are expressed in the frame of one reference lane (the ego's lane of origin): ``s``
along it, ``y`` across it (highway-env's ``y`` points to the right). The lanes are the reference
lane's side lanes (``RoadNetwork.all_side_lanes``), each with its centre offset and width taken at
construction: exact for the straight, parallel lanes of this project's road and of highway-env's
highway; for curved roads the frame is the local one at the reference point.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, NamedTuple

from highway_env.road.lane import AbstractLane, SineLane, StraightLane
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.objects import Landmark

#: Lateral speed [m/s] below which a vehicle is lane keeping (not moving towards another lane).
LATERAL_SPEED_THRESHOLD = 0.3


class TrackedVehicle(NamedTuple):
    """One vehicle in the reference lane frame (immutable; a ``NamedTuple``, which is built five
    times faster than a frozen dataclass: the executor tracks every vehicle at every control step).

    :param vehicle: the highway-env vehicle.
    :param s: longitudinal centre [m].
    :param y: lateral centre [m] (positive to the right).
    :param v_lon: longitudinal speed [m/s].
    :param v_lat: lateral speed [m/s] (positive to the right).
    :param length: [m].
    :param width: [m].
    :param lanes: lane numbers (positions in :attr:`Corridor.lanes`) it claims over the horizon.
    :param changing: whether it is changing lane (a target lane other than its lane, or a lateral
        speed above the threshold).
    """

    vehicle: Any
    s: float
    y: float
    v_lon: float
    v_lat: float
    length: float
    width: float
    lanes: frozenset[int]
    changing: bool


class Corridor:
    """The lanes beside a reference lane and the lane claims of every vehicle on the road.

    :param road: the road.
    :param reference: the reference lane's index (the ego's lane of origin).
    :param horizon: prediction horizon H [s], >= 0.
    :param lateral_speed_threshold: [m/s], >= 0.
    :raises ValueError: for a lane index that is not on the road, or a bad horizon.
    """

    def __init__(
        self,
        road: Road,
        reference: LaneIndex,
        horizon: float = 2.0,
        lateral_speed_threshold: float = LATERAL_SPEED_THRESHOLD,
    ) -> None:
        if not (math.isfinite(horizon) and horizon >= 0.0):
            raise ValueError(f"horizon must be finite and >= 0 s, got {horizon!r}")
        if not (math.isfinite(lateral_speed_threshold) and lateral_speed_threshold >= 0.0):
            raise ValueError(f"lateral_speed_threshold must be >= 0 m/s, got {lateral_speed_threshold!r}")
        self.road = road
        self.horizon = float(horizon)
        self.lateral_speed_threshold = float(lateral_speed_threshold)
        try:
            self.reference_lane: AbstractLane = road.network.get_lane(reference)
        except (KeyError, IndexError, TypeError) as exc:
            raise ValueError(f"no lane {reference!r} on the road") from exc
        self.reference = tuple(reference)
        lane = self.reference_lane
        self._straight = isinstance(lane, StraightLane) and not isinstance(lane, SineLane)
        if self._straight:
            assert isinstance(lane, StraightLane)
            self._origin = (float(lane.start[0]), float(lane.start[1]))
            self._direction = (float(lane.direction[0]), float(lane.direction[1]))
            self._heading = float(lane.heading)
        #: Lane indices of the side lanes, ordered by lateral offset.
        side = [tuple(i) for i in road.network.all_side_lanes(self.reference)] + [self.reference]
        offsets = sorted((self._lane_offset(i), i) for i in set(side))
        self.lanes: tuple[LaneIndex, ...] = tuple(i for _, i in offsets)
        self.centres: tuple[float, ...] = tuple(y for y, _ in offsets)
        self.widths: tuple[float, ...] = tuple(
            float(road.network.get_lane(i).width_at(0.0)) for i in self.lanes
        )
        # Lookups of the per-vehicle hot path: a side lane's number by index, each lane's extent.
        self._numbers: dict[LaneIndex, int] = {lane: k for k, lane in enumerate(self.lanes)}
        self._extents: tuple[tuple[int, float, float], ...] = tuple(
            (k, c + 0.5 * w, c - 0.5 * w)
            for k, (c, w) in enumerate(zip(self.centres, self.widths, strict=True))
        )

    # ------------------------------------------------------------------ geometry
    def frame(self, x: float, y: float) -> tuple[float, float]:
        """(s, y) [m] of a world point in the reference lane frame."""
        if self._straight:
            dx, dy = x - self._origin[0], y - self._origin[1]
            d0, d1 = self._direction
            return dx * d0 + dy * d1, -dx * d1 + dy * d0
        s, r = self.reference_lane.local_coordinates((x, y))
        return float(s), float(r)

    def _lane_offset(self, index: LaneIndex) -> float:
        lane = self.road.network.get_lane(index)
        point = lane.position(0.0, 0.0)
        ref_s, _ = self.frame(float(point[0]), float(point[1]))
        centre = lane.position(lane.local_coordinates(self.reference_lane.position(ref_s, 0.0))[0], 0.0)
        return self.frame(float(centre[0]), float(centre[1]))[1]

    def lane_number(self, index: LaneIndex | None) -> int | None:
        """Position of a lane index in :attr:`lanes`, or ``None`` when it is not a side lane."""
        if index is None:
            return None
        if type(index) is not tuple:
            index = tuple(index)
        number = self._numbers.get(index)
        if number is not None:
            return number
        # a lane of another edge: the side lane whose centre is nearest to it, if any is near
        try:
            lane_obj = self.road.network.get_lane(index)
        except (KeyError, IndexError, TypeError):
            return None
        point = lane_obj.position(0.0, 0.0)
        _, y = self.frame(float(point[0]), float(point[1]))
        k = self.nearest_lane(y)
        return k if abs(self.centres[k] - y) <= 0.5 * self.widths[k] else None

    def nearest_lane(self, y: float) -> int:
        """The lane number whose centre is nearest to the lateral position ``y`` [m]."""
        return min(range(len(self.centres)), key=lambda k: abs(self.centres[k] - y))

    def lanes_overlapped(self, y_low: float, y_high: float) -> frozenset[int]:
        """Lane numbers whose extent ``centre +- width / 2`` overlaps ``[y_low, y_high]`` [m]."""
        return frozenset([k for k, high, low in self._extents if y_low < high and y_high > low])

    # ------------------------------------------------------------------ vehicles
    def track(self, vehicle: Any) -> TrackedVehicle:
        """The vehicle in the reference frame, with its lane claims (see the module docstring)."""
        position = vehicle.position
        x, y_world = float(position[0]), float(position[1])
        speed, heading = float(vehicle.speed), float(vehicle.heading)
        if self._straight:  # frame() written out: this runs for every vehicle at every step
            dx, dy = x - self._origin[0], y_world - self._origin[1]
            d0, d1 = self._direction
            s, y = dx * d0 + dy * d1, -dx * d1 + dy * d0
            relative = heading - self._heading
        else:
            s, y = self.frame(x, y_world)
            relative = heading - float(self.reference_lane.heading_at(s))
        v_lon, v_lat = speed * math.cos(relative), speed * math.sin(relative)
        length, width = float(vehicle.LENGTH), float(vehicle.WIDTH)
        half = 0.5 * width
        numbers = self._numbers
        index = getattr(vehicle, "lane_index", None)
        lane_number = numbers.get(index) if type(index) is tuple else None
        if lane_number is None:
            lane_number = self.lane_number(index)
        index = getattr(vehicle, "target_lane_index", None)
        target_number = numbers.get(index) if type(index) is tuple else None
        if target_number is None:
            target_number = self.lane_number(index)
        changing_target = target_number is not None and target_number != lane_number
        moving = abs(v_lat) > self.lateral_speed_threshold
        y_end = y + v_lat * self.horizon if moving else y
        if changing_target:
            assert target_number is not None
            centre = self.centres[target_number]
            # moving towards its target lane: it gets there, but not beyond its centre
            if (centre - y) * (y_end - y) > 0 and abs(y_end - y) > abs(centre - y):
                y_end = centre
        lanes = self.lanes_overlapped(min(y, y_end) - half, max(y, y_end) + half)
        if changing_target:
            assert target_number is not None
            lanes = lanes | {target_number}
        return TrackedVehicle(
            vehicle, s, y, v_lon, v_lat, length, width, lanes, bool(changing_target or moving)
        )

    def snapshot(self, exclude: Any = None) -> list[TrackedVehicle]:
        """Every road vehicle and object (landmarks aside) except ``exclude``, tracked (see
        :meth:`track`): the same population as highway-env's ``Road.neighbour_vehicles``."""
        return [
            self.track(v)
            for v in (*self.road.vehicles, *self.road.objects)
            if v is not exclude and not isinstance(v, Landmark)
        ]


def nearest_in_lane(
    tracked: list[TrackedVehicle], lane: int, s: float
) -> tuple[TrackedVehicle | None, TrackedVehicle | None]:
    """The nearest vehicles ahead of and behind ``s`` [m] among those claiming lane ``lane``.

    A vehicle exactly at ``s`` counts as ahead (as highway-env's ``neighbour_vehicles``).
    """
    front: TrackedVehicle | None = None
    rear: TrackedVehicle | None = None
    for t in tracked:
        if lane not in t.lanes:
            continue
        if t.s >= s:
            if front is None or t.s < front.s:
                front = t
        elif rear is None or t.s > rear.s:
            rear = t
    return front, rear


def update_claims(
    claims: dict[int, dict[int, float]], tracked: Iterable[TrackedVehicle], time: float
) -> None:
    """Bring the lane claims up to date, in place: for each tracked vehicle (by ``id``), the time
    [s] since which it claims each of its lanes; a lane it claims anew counts from ``time``, one it
    no longer claims is forgotten.

    :param claims: vehicle id -> lane number -> time [s] since which it claims that lane.
    :param tracked: this frame's tracked vehicles.
    :param time: this frame's time [s].
    """
    for t in tracked:
        key = id(t.vehicle)
        previous = claims.get(key)
        if previous is None:
            claims[key] = dict.fromkeys(t.lanes, time)
        elif previous.keys() != t.lanes:
            claims[key] = {k: previous.get(k, time) for k in t.lanes}
