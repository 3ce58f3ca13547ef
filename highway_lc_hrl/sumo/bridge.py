"""The process's SUMO simulation through libsumo: start or reload, step, read states, send commands.

libsumo runs SUMO inside this process, with no socket (about 0.04 s per 1,000 steps of a 21-vehicle
scene here), and so only **one simulation per process**. The session that loaded an episode last
owns it: another env's reset takes it over (as the env checkers do, with a second env), and the
session it was taken from raises a clear error at its next step until it is reset again. Run
SUMO envs side by side in separate processes (``gym.make_vec``'s ``async`` mode,
``python -m evaluate``'s workers).

Options every episode runs with: SUMO's collision detection on, with collisions reported and the
vehicles left in place (``--collision.action warn``, ``--collision.mingap-factor 0``: physical
overlap only), no teleporting of stuck vehicles (``--time-to-teleport -1``), the given step
length, seed and lane-change duration.
"""

from __future__ import annotations

import contextlib
import io
import math
import weakref
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: libsumo's subscription variables (traci.constants): speed, position, angle, lane index, acceleration.
VAR_SPEED, VAR_POSITION, VAR_ANGLE, VAR_LANE_INDEX, VAR_ACCELERATION = 0x40, 0x42, 0x43, 0x52, 0x72
_VARIABLES = (VAR_POSITION, VAR_ANGLE, VAR_SPEED, VAR_LANE_INDEX, VAR_ACCELERATION)
#: ``speedMode`` while a speed is imposed: none of SUMO's checks (the caller applies the model's
#: bound itself, :meth:`SumoSession.model_acceleration`).
IMPOSED_SPEED_MODE = 0
#: SUMO's default ``speedMode``.
DEFAULT_SPEED_MODE = 31


def load_libsumo() -> Any:
    """Import libsumo (its import prints a pyarrow version notice on stdout, which is swallowed).

    :raises RuntimeError: when libsumo is not installed, with the command that installs it.
    """
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import libsumo
    except ImportError as exc:
        raise RuntimeError(
            "SUMO is not installed: pip install 'highway-lc-hrl[sumo]' (eclipse-sumo, libsumo, sumolib)"
        ) from exc
    return libsumo


def sumo_available() -> bool:
    """Whether libsumo and SUMO's ``netconvert`` are installed."""
    try:
        load_libsumo()
        from highway_lc_hrl.sumo.network import netconvert_binary

        return Path(netconvert_binary()).exists()
    except (RuntimeError, OSError):
        return False


@dataclass(frozen=True, slots=True)
class VehicleState:
    """One SUMO vehicle after a step, in SUMO's frame.

    :param front_x: front bumper x [m].
    :param front_y: front bumper y [m].
    :param angle: compass angle [deg].
    :param speed: speed [m/s].
    :param lane: SUMO lane index (counted from the right), or a negative number off the road.
    :param acceleration: the acceleration of the last step [m/s^2].
    """

    front_x: float
    front_y: float
    angle: float
    speed: float
    lane: int
    acceleration: float


@dataclass(frozen=True, slots=True)
class SumoCollision:
    """A collision SUMO detected.

    :param collider: the rear (or lane-changing) vehicle's id.
    :param victim: the other's id.
    :param kind: SUMO's collision type (``collision``, ``frontal``, ...).
    :param time: SUMO time [s].
    """

    collider: str
    victim: str
    kind: str
    time: float

    def as_dict(self) -> dict[str, Any]:
        return {"collider": self.collider, "victim": self.victim, "kind": self.kind, "time": self.time}


class _Process:
    """libsumo's one simulation in this process: whether it runs, and the session that loaded its
    episode (a weak reference)."""

    started = False
    owner: weakref.ref[SumoSession] | None = None

    @classmethod
    def current_owner(cls) -> SumoSession | None:
        return None if cls.owner is None else cls.owner()


class SumoSession:
    """The libsumo simulation of one owner (an env) in this process.

    :param owner: what drives it (named in errors).
    :raises RuntimeError: when SUMO is not installed.
    """

    def __init__(self, owner: object) -> None:
        self._sumo = load_libsumo()
        self.owner_name = type(owner).__name__
        self.collisions: list[SumoCollision] = []
        self.states: dict[str, VehicleState] = {}
        #: The speed [m/s] imposed on each vehicle for the next step (``None``: its model drives).
        self.imposed: dict[str, float] = {}

    @property
    def live(self) -> bool:
        """Whether this session owns the process's simulation (it loaded the running episode)."""
        return _Process.started and _Process.current_owner() is self

    @property
    def sumo(self) -> Any:
        """libsumo, while this session owns the process's simulation.

        :raises RuntimeError: when another session's reset took it over, or none was loaded.
        """
        self.ensure_live()
        return self._sumo

    def ensure_live(self) -> None:
        """Check that this session owns the process's simulation.

        :raises RuntimeError: when another session's reset took it over, or none was loaded.
        """
        if not self.live:
            raise RuntimeError(
                f"this {self.owner_name}'s SUMO episode is gone: libsumo runs one SUMO simulation per "
                "process, and another SUMO env's reset (or this env's close) replaced it; reset this "
                "env to continue, or run SUMO envs in separate processes"
            )

    def load(
        self,
        network: Path,
        routes: Path,
        step_length: float,
        seed: int,
        lane_change_duration: float,
        lane_change_modes: dict[str, int],
    ) -> None:
        """Start (first call) or reload SUMO with an episode, insert its vehicles and read them.

        Every vehicle of the route file departs at t = 0: one SUMO step inserts them where they
        are placed, without moving them (SUMO time is then one step length).

        :param network: the ``.net.xml``.
        :param routes: the episode's ``.rou.xml``.
        :param step_length: SUMO's step [s] (the env's simulation frame).
        :param seed: SUMO's random seed (Krauss's dawdling, LC2013's draws).
        :param lane_change_duration: ``--lanechange.duration`` [s].
        :param lane_change_modes: vehicle id -> ``laneChangeMode`` to set after insertion.
        :raises RuntimeError: when a vehicle of the route file was not inserted.
        """
        options = [
            "--net-file",
            str(network),
            "--route-files",
            str(routes),
            "--step-length",
            repr(float(step_length)),
            "--seed",
            str(int(seed)),
            "--begin",
            "0",
            "--collision.action",
            "warn",
            "--collision.mingap-factor",
            "0",
            "--time-to-teleport",
            "-1",
            "--lanechange.duration",
            repr(float(lane_change_duration)),
            "--no-step-log",
            "true",
            "--no-warnings",
            "true",
            "--xml-validation",
            "never",
            "--duration-log.disable",
            "true",
        ]
        if _Process.started:
            self._sumo.load(options)
        else:
            self._sumo.start(["sumo", *options])
            _Process.started = True
        _Process.owner = weakref.ref(self)
        self.collisions = []
        self.imposed = {}
        self.sumo.simulationStep()
        expected = set(lane_change_modes)
        inserted = set(self.sumo.vehicle.getIDList())
        if not expected <= inserted:
            raise RuntimeError(f"SUMO did not insert the vehicles {sorted(expected - inserted)}")
        for vehicle_id in sorted(inserted):
            self.sumo.vehicle.subscribe(vehicle_id, _VARIABLES)
        for vehicle_id, mode in lane_change_modes.items():
            self.sumo.vehicle.setLaneChangeMode(vehicle_id, int(mode))
        self._read()

    @property
    def time(self) -> float:
        """SUMO's time [s]."""
        return float(self.sumo.simulation.getTime())

    def _read(self) -> None:
        results = self.sumo.vehicle.getAllSubscriptionResults()
        self.states = {
            vehicle_id: VehicleState(
                float(r[VAR_POSITION][0]),
                float(r[VAR_POSITION][1]),
                float(r[VAR_ANGLE]),
                float(r[VAR_SPEED]),
                int(r[VAR_LANE_INDEX]),
                float(r[VAR_ACCELERATION]),
            )
            for vehicle_id, r in results.items()
        }

    def step(self) -> list[SumoCollision]:
        """Advance one step with the imposed speeds; read every vehicle.

        :return: the collisions SUMO detected in this step.
        """
        for vehicle_id, speed in self.imposed.items():
            self.sumo.vehicle.setSpeed(vehicle_id, max(0.0, speed))
        self.sumo.simulationStep()
        self._read()
        time = self.time
        found = [
            SumoCollision(str(c.collider), str(c.victim), str(c.type), time)
            for c in self.sumo.simulation.getCollisions()
        ]
        self.collisions.extend(found)
        return found

    # ------------------------------------------------------------------ commands
    def move(self, vehicle_id: str, front_x: float, front_y: float, angle: float) -> None:
        """Place a vehicle for the next step (``moveToXY``, any lateral position; SUMO infers its
        speed from the distance moved).

        :param vehicle_id: the vehicle.
        :param front_x: front bumper x [m] (SUMO's frame).
        :param front_y: front bumper y [m].
        :param angle: compass angle [deg].
        """
        self.sumo.vehicle.moveToXY(vehicle_id, "", -1, front_x, front_y, angle=angle, keepRoute=2)

    def impose_speed(self, vehicle_id: str, speed: float | None) -> None:
        """Impose a speed [m/s] for the next step and after (``None``: give the vehicle back to its
        model), with none of SUMO's checks (:data:`IMPOSED_SPEED_MODE`)."""
        if speed is None:
            if self.imposed.pop(vehicle_id, None) is not None:
                self.sumo.vehicle.setSpeed(vehicle_id, -1.0)
                self.sumo.vehicle.setSpeedMode(vehicle_id, DEFAULT_SPEED_MODE)
            return
        if not math.isfinite(speed):
            raise ValueError(f"imposed speed must be finite, got {speed!r}")
        if vehicle_id not in self.imposed:
            self.sumo.vehicle.setSpeedMode(vehicle_id, IMPOSED_SPEED_MODE)
        self.imposed[vehicle_id] = float(speed)

    def model_acceleration(self, vehicle_id: str, dt: float) -> float:
        """The acceleration [m/s^2] its car-following model would choose over the next step of
        ``dt`` [s] behind its leader (``getFollowSpeed``); ``inf`` with no leader within 500 m."""
        leader = self.sumo.vehicle.getLeader(vehicle_id, 500.0)
        if not leader or not leader[0]:
            return math.inf
        leader_id, gap = leader
        speed = self.states[vehicle_id].speed
        leader_speed = self.states[leader_id].speed if leader_id in self.states else 0.0
        follow = self.sumo.vehicle.getFollowSpeed(
            vehicle_id, speed, float(gap), leader_speed, float(self.sumo.vehicle.getDecel(leader_id))
        )
        return (float(follow) - speed) / dt

    def hold(self, vehicle_id: str) -> None:
        """Keep a vehicle at rest where it is (the stalled car): speed 0, no safety checks."""
        self.sumo.vehicle.setSpeedMode(vehicle_id, 0)
        self.sumo.vehicle.setSpeed(vehicle_id, 0.0)
        self.sumo.vehicle.setLaneChangeMode(vehicle_id, 0)

    def set_time_headway(self, vehicle_id: str, tau: float) -> None:
        """The car-following model's desired time headway [s] of one vehicle."""
        self.sumo.vehicle.setTau(vehicle_id, float(tau))

    def time_headway(self, vehicle_id: str) -> float:
        """The car-following model's desired time headway [s] of one vehicle."""
        return float(self.sumo.vehicle.getTau(vehicle_id))

    def change_lane(self, vehicle_id: str, sumo_lane: int, duration: float) -> None:
        """Ask a vehicle to change to a lane now and to stay there for ``duration`` [s], whatever
        its lane-change model wants (its ``laneChangeMode`` is set to 0 first)."""
        self.sumo.vehicle.setLaneChangeMode(vehicle_id, 0)
        self.sumo.vehicle.changeLane(vehicle_id, int(sumo_lane), float(duration))

    def vehicle_ids(self) -> Iterable[str]:
        """Every vehicle in the simulation."""
        return self.states.keys()

    def close(self) -> None:
        """End the simulation if this session owns it (else another env's runs on)."""
        if not self.live:
            return  # another session owns the simulation now: leave it running
        with contextlib.suppress(Exception):  # libsumo raises if SUMO already ended
            self._sumo.close()
        _Process.started = False
        _Process.owner = None
