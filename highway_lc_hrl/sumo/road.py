"""highway-env's road with its traffic driven by SUMO: the co-simulation's two halves meet here.

Every simulation frame of :class:`SumoRoad` (highway-env's ``road.act()`` then ``road.step(dt)``):

1. ``act``: the ego computes its Pure Pursuit steering and applies its command, as on any road;
   a :class:`SumoVehicle` does nothing (SUMO decides for it);
2. ``step``: the ego integrates its kinematic bicycle over ``dt`` (highway-env); its new pose is
   sent to SUMO (``moveToXY``: SUMO's traffic sees it where it is, on the lane nearest to it);
   the stress events' imposed speeds are sent; SUMO advances one step of ``dt`` with its own
   car-following and lane-change models; every :class:`SumoVehicle` takes SUMO's new state;
3. collisions: highway-env's footprint test between the ego and every other vehicle and object
   (our own check), and SUMO's own detection (``simulation.getCollisions``); either crashes the
   ego. Collisions among SUMO's vehicles are SUMO's to detect: they are reported, not simulated
   by highway-env.

Everything the executor, the observation of eq. (1), the safety rules, the stress events and the
metrics read is a highway-env vehicle's attribute, so they run unchanged on SUMO's traffic.
"""

from __future__ import annotations

from typing import Any

from highway_env.road.road import LaneIndex
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.road import FastRoad
from highway_lc_hrl.sumo.bridge import SumoCollision, SumoSession, VehicleState
from highway_lc_hrl.sumo.network import FrameMap
from highway_lc_hrl.sumo.traffic import LENGTH, WIDTH

#: How long [s] a lane change requested by a stress event holds the vehicle in its new lane.
REQUEST_HOLD = 3600.0
#: The braking [m/s^2] of its own model beyond which a positive override yields (highway-env's
#: ``IDMVehicle.LANE_CHANGE_MAX_BRAKING_IMPOSED``).
LANE_CHANGE_MAX_BRAKING_IMPOSED = float(IDMVehicle.LANE_CHANGE_MAX_BRAKING_IMPOSED)


class SumoVehicle(Vehicle):
    """A highway-env vehicle whose state is SUMO's (see the module docstring).

    It answers the stress events' scripting (:class:`~highway_lc_hrl.vehicle.traffic.ScriptableTraffic`)
    by SUMO commands: ``acceleration_override`` imposes the speed ``v + a dt`` every step (never
    above the safe speed of its car-following model, and never below 0; ``None`` gives it back to
    its model), ``TIME_WANTED`` sets its model's ``tau``, ``target_lane_index`` asks SUMO for a
    lane change.

    :param road: the :class:`SumoRoad`.
    :param position: centre [m] (our frame).
    :param heading: heading [rad].
    :param speed: speed [m/s].
    :param vehicle_id: SUMO's id.
    """

    LENGTH: float = LENGTH
    WIDTH: float = WIDTH
    road: SumoRoad

    def __init__(self, road: SumoRoad, position: Any, heading: float, speed: float, vehicle_id: str) -> None:
        super().__init__(road, position, heading=heading, speed=speed)
        self.vehicle_id = vehicle_id
        self._override: float | None = None
        self._requested_lane: LaneIndex | None = None
        self._time_wanted: float | None = None

    # ------------------------------------------------------------------ scripting (stress events)
    @property
    def acceleration_override(self) -> float | None:
        """The imposed acceleration [m/s^2], or ``None`` (SUMO's model drives)."""
        return self._override

    @acceleration_override.setter
    def acceleration_override(self, value: float | None) -> None:
        self._override = None if value is None else float(value)
        if value is None:
            self.road.session.impose_speed(self.vehicle_id, None)

    @property
    def TIME_WANTED(self) -> float:
        """The car-following model's desired time headway [s] (SUMO's ``tau``)."""
        if self._time_wanted is None:
            self._time_wanted = self.road.session.time_headway(self.vehicle_id)
        return self._time_wanted

    @TIME_WANTED.setter
    def TIME_WANTED(self, value: float) -> None:
        self._time_wanted = float(value)
        self.road.session.set_time_headway(self.vehicle_id, float(value))

    @property
    def target_lane_index(self) -> LaneIndex:
        """The lane a stress event asked it to move into, until it is there; else its lane."""
        if self._requested_lane is not None and self._requested_lane != self.lane_index:
            return self._requested_lane
        return self.lane_index

    @target_lane_index.setter
    def target_lane_index(self, value: LaneIndex) -> None:
        lane = tuple(value)
        if lane == tuple(self.lane_index) and self._requested_lane is None:
            return
        self._requested_lane = (str(lane[0]), str(lane[1]), int(lane[2]))
        self.road.session.change_lane(self.vehicle_id, self.road.frame.sumo_lane(int(lane[2])), REQUEST_HOLD)

    # ------------------------------------------------------------------ simulation
    def act(self, action: dict | str | None = None) -> None:
        """Nothing: SUMO decides (the ``act`` of highway-env's loop)."""

    def step(self, dt: float) -> None:
        """Nothing: :class:`SumoRoad` sets the state SUMO computed (an impact from highway-env's
        collision test is dropped: SUMO moves this vehicle)."""
        self.impact = None

    def imposed_speed(self, dt: float) -> float | None:
        """The speed [m/s] to impose for the next step of ``dt`` [s], or ``None`` (no override).

        The override combines with the car-following model's own acceleration ``a_m`` behind its
        leader as :class:`~highway_lc_hrl.vehicle.traffic.LaneKeepingIDMVehicle`'s does with its
        IDM: a brake gives ``min(override, a_m)``; a positive override is applied unless the model
        brakes harder than ``LANE_CHANGE_MAX_BRAKING_IMPOSED`` (2 m/s^2); never below standstill.
        """
        override = self._override
        if override is None:
            return None
        model = self.road.session.model_acceleration(self.vehicle_id, dt)
        if override < 0:
            acceleration = min(override, model)
        else:
            acceleration = override if model >= -LANE_CHANGE_MAX_BRAKING_IMPOSED else model
        return max(0.0, float(self.speed) + acceleration * dt)

    def sync(self, state: VehicleState) -> None:
        """Take SUMO's state (centre, heading, speed, lane; the acceleration as ``action``)."""
        road = self.road
        x, y, heading = road.frame.from_sumo(state.front_x, state.front_y, state.angle, self.LENGTH)
        self.position[0] = x
        self.position[1] = y
        self.heading = heading
        self.speed = state.speed
        self.action = {"steering": 0.0, "acceleration": state.acceleration}
        self.impact = None
        self.lane_index = road.closest_lane_index(x, y, heading)
        self.lane = road.network.get_lane(self.lane_index)
        if road.record_history:
            self.history.appendleft(self.create_from(self))


class SumoRoad(FastRoad):
    """:class:`~highway_lc_hrl.road.FastRoad` whose :class:`SumoVehicle` traffic SUMO drives (see
    the module docstring). Vehicles of other classes (the ego) are integrated by highway-env and
    mirrored into SUMO.

    :param session: the process's SUMO session.
    :param frame: the frame map.
    :param kwargs: highway-env ``Road``'s arguments.
    """

    def __init__(self, session: SumoSession, frame: FrameMap, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.session = session
        self.frame = frame
        #: highway-env vehicles mirrored into SUMO: vehicle -> SUMO id (the ego).
        self.mirrored: dict[Any, str] = {}
        #: The collisions SUMO detected in the last step.
        self.last_sumo_collisions: list[SumoCollision] = []

    def proxies(self) -> list[SumoVehicle]:
        """The SUMO-driven vehicles."""
        return [v for v in self.vehicles if isinstance(v, SumoVehicle)]

    def mirror(self, vehicle: Any, vehicle_id: str) -> None:
        """Send ``vehicle``'s pose to SUMO (as ``vehicle_id``) after each of its steps."""
        self.mirrored[vehicle] = vehicle_id

    def sync(self, proxies: list[SumoVehicle] | None = None) -> None:
        """Every :class:`SumoVehicle` takes SUMO's current state.

        :param proxies: the road's :meth:`proxies`, when the caller has them already.
        """
        states = self.session.states
        for vehicle in self.proxies() if proxies is None else proxies:
            state = states.get(vehicle.vehicle_id)
            if state is None:
                raise RuntimeError(f"SUMO lost vehicle {vehicle.vehicle_id!r}")
            vehicle.sync(state)
        self.invalidate()

    def step_vehicles(self, dt: float) -> None:
        """highway-env integrates its own vehicles, SUMO its own (see the module docstring).

        :param dt: timestep [s], SUMO's step length.
        """
        super().step_vehicles(dt)  # the ego; a SumoVehicle's step does nothing
        session = self.session
        for vehicle, vehicle_id in self.mirrored.items():
            x, y = (float(c) for c in vehicle.position)
            session.move(vehicle_id, *self.frame.to_sumo(x, y, float(vehicle.heading), float(vehicle.LENGTH)))
        proxies = self.proxies()
        for proxy in proxies:
            speed = proxy.imposed_speed(dt)
            if speed is not None:
                session.impose_speed(proxy.vehicle_id, speed)
        self.last_sumo_collisions = session.step()
        self.sync(proxies)
        if not self.last_sumo_collisions:
            return
        by_id: dict[str, Any] = {v.vehicle_id: v for v in proxies}
        by_id.update({vehicle_id: vehicle for vehicle, vehicle_id in self.mirrored.items()})
        for collision in self.last_sumo_collisions:
            pair = [by_id.get(collision.collider), by_id.get(collision.victim)]
            if any(v in self.mirrored for v in pair):
                for v in pair:
                    if v is not None:
                        v.crashed = True

    def resolve_collisions(self, dt: float) -> None:
        """highway-env's footprint test between every mirrored vehicle (the ego) and every other
        vehicle and object; SUMO's vehicles among themselves are SUMO's to detect.

        :param dt: the timestep just integrated [s].
        """
        others = [*self.vehicles, *self.objects]
        for vehicle in self.mirrored:
            for other in others:
                if other is not vehicle:
                    vehicle.handle_collisions(other, dt)


__all__ = ["SumoRoad", "SumoVehicle"]
