"""Stress events: scripted behaviours of the surrounding traffic, one config key each (None: off).

Each event is drawn from the env's generator at reset and acts from the control step after it is
due. The presets of :mod:`highway_lc_hrl.envs.scenarios` combine them.

- ``leader_brake`` ``{deceleration, time_range, duration}``: the leader brakes at ``deceleration``
  [m/s^2] from a time drawn in ``time_range`` [s] for up to ``duration`` [s] (or until below 1 m/s).
- ``execution_brake`` ``{deceleration, duration, delay_range}``: the same, starting a delay drawn in
  ``delay_range`` [s] after the ego starts executing its (first) lane change.
- ``gap_closing`` ``{acceleration}``: the target follower accelerates at ``acceleration`` [m/s^2]
  (capped by its IDM) while the ego executes.
- ``aggressive_follower`` ``{acceleration, time_headway}``: from the first step the ego adjusts to
  the gap, the target follower of that moment accelerates at ``acceleration`` [m/s^2] (capped by
  its IDM) and keeps an IDM time headway of ``time_headway`` [s], for the rest of the episode: it
  denies the gap, with no politeness.
- ``cut_in`` ``{time_range, offset_range}``: the vehicle beside the gap in the lane beyond the
  target lane (placed by the scenario sampler) moves into the target lane at a time drawn in
  ``time_range`` [s], or the first time after it that its merge is clear of the target lane's
  other vehicles (:func:`merge_gap_is_clear`; the ego is not one of them: the cut-in is meant for
  it). It used to move at that time whatever was beside it and, faster than the target lane,
  crashed into a target-lane car in 5.5 % of the report's ``cut-in`` episodes (2026-12-25).
- ``cut_in_front`` ``{time_range, distance_range}``: from a time drawn in ``time_range`` [s], the
  first time a target-lane vehicle is ahead of the ego by a centre distance within
  ``distance_range`` [m] while the ego keeps its lane of origin, and its merge is clear (no other
  vehicle of the ego's lane in between, a short but safe bumper gap to the one ahead,
  :func:`merge_is_clear`), that vehicle moves into the ego's lane just ahead of it.
- ``stalled_vehicle`` ``{distance_range}``: the ego's leader is a stopped car (a highway-env
  ``Obstacle`` of car size) at a distance drawn in ``distance_range`` [m] (placed by the sampler).

``stress_mix`` ``{count_range}`` draws, at every reset, how many of the configured events are
active (uniformly in ``count_range``) and which (uniformly without replacement); the others are off
for that episode.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from highway_lc_hrl.envs.scenario import CUT_IN
from highway_lc_hrl.safety.corridor import TrackedVehicle
from highway_lc_hrl.safety.rss import longitudinal_gap
from highway_lc_hrl.vehicle.traffic import ScriptableTraffic

if TYPE_CHECKING:
    from highway_lc_hrl.envs.base import LaneChangeBaseEnv

#: The stress-event config keys.
STRESS_EVENTS: tuple[str, ...] = (
    "leader_brake",
    "execution_brake",
    "gap_closing",
    "aggressive_follower",
    "cut_in",
    "cut_in_front",
    "stalled_vehicle",
)
#: Events that script a vehicle's ``acceleration_override``
#: (:class:`~highway_lc_hrl.vehicle.traffic.ScriptableTraffic`).
SCRIPTED_EVENTS: tuple[str, ...] = ("leader_brake", "execution_brake", "gap_closing", "aggressive_follower")


def active_events(config: Mapping[str, Any], rng: Any) -> dict[str, Any]:
    """The events of this episode: name -> parameters (see ``stress_mix`` in the module docstring).

    Draws from ``rng`` only when ``stress_mix`` is set.
    """
    configured = [name for name in STRESS_EVENTS if config[name] is not None]
    mix = config["stress_mix"]
    if mix is None or not configured:
        return {name: config[name] for name in configured}
    low, high = (int(v) for v in mix["count_range"])
    count = int(rng.integers(low, min(high, len(configured)) + 1))
    chosen = rng.choice(len(configured), size=count, replace=False)
    return {configured[int(k)]: config[configured[int(k)]] for k in sorted(chosen)}


class StressEvents:
    """The active events of one episode and their state.

    :param env: the env (its time, phase, vehicles and executor are read; traffic is scripted).
    :param events: the episode's events (:func:`active_events`).
    """

    def __init__(self, env: LaneChangeBaseEnv, events: Mapping[str, Any]) -> None:
        self.env = env
        self.config = dict(events)
        rng = env.np_random
        #: name -> mutable state (``state`` one of ``pending``, ``active``, ``done``; times [s]).
        self.state: dict[str, dict[str, Any]] = {}
        for name in STRESS_EVENTS:  # a fixed order: the same draws for the same seed
            cfg = self.config.get(name)
            if cfg is None:
                continue
            entry: dict[str, Any] = {"state": "pending"}
            if "time_range" in cfg:
                entry["time"] = float(rng.uniform(*cfg["time_range"]))
            if "delay_range" in cfg:
                entry["delay"] = float(rng.uniform(*cfg["delay_range"]))
            self.state[name] = entry
        if "stalled_vehicle" in self.state:
            self.state["stalled_vehicle"]["state"] = "active"

    def __bool__(self) -> bool:
        return bool(self.state)

    def summary(self) -> dict[str, str]:
        """name -> state, for ``info["events"]``."""
        return {name: entry["state"] for name, entry in self.state.items()}

    def process(self) -> None:
        """Start or stop the behaviours due now (after reset and after each control step)."""
        env = self.env
        t = env.time
        leader = env.leader
        if "leader_brake" in self.state and isinstance(leader, ScriptableTraffic):
            entry, cfg = self.state["leader_brake"], self.config["leader_brake"]
            self._brake(entry, cfg, leader, t, due=t >= entry["time"])
        if "execution_brake" in self.state and isinstance(leader, ScriptableTraffic):
            entry, cfg = self.state["execution_brake"], self.config["execution_brake"]
            start = env.lane_change_start_step
            if start is not None and "time" not in entry:
                entry["time"] = start / float(env.config["policy_frequency"]) + entry["delay"]
            self._brake(entry, cfg, leader, t, due="time" in entry and t >= entry["time"])
        if "cut_in" in self.state:
            entry = self.state["cut_in"]
            if entry["state"] == "pending" and t >= entry["time"] and self._cut_in_is_clear():
                env.roles[CUT_IN].target_lane_index = env.target_lane_index
                entry["state"] = "done"
        if "cut_in_front" in self.state:
            self._cut_in_front(t)
        if "gap_closing" in self.state:
            entry = self.state["gap_closing"]
            if entry["state"] == "pending" and env.phase == "executing" and env.gap_rear is not None:
                vehicle = env.gap_rear
                if isinstance(vehicle, ScriptableTraffic):
                    vehicle.acceleration_override = float(self.config["gap_closing"]["acceleration"])
                    entry.update(state="active", vehicle=vehicle)
            elif entry["state"] == "active" and env.phase not in ("executing", "aborting"):
                entry["vehicle"].acceleration_override = None
                entry["state"] = "done"
        if "aggressive_follower" in self.state:
            entry = self.state["aggressive_follower"]
            vehicle = env.gap_rear
            if (
                entry["state"] == "pending"
                and env.phase in ("adjusting", "executing")  # a gap decision given (the start may be at once)
                and isinstance(vehicle, ScriptableTraffic)
            ):
                cfg = self.config["aggressive_follower"]
                vehicle.acceleration_override = float(cfg["acceleration"])
                vehicle.TIME_WANTED = float(cfg["time_headway"])  # this vehicle only
                entry.update(state="active", vehicle=vehicle)

    @staticmethod
    def _brake(entry: dict[str, Any], cfg: Mapping[str, Any], leader: Any, t: float, due: bool) -> None:
        if entry["state"] == "pending" and due:
            leader.acceleration_override = -float(cfg["deceleration"])
            entry["state"] = "active"
        elif entry["state"] == "active" and (
            t >= entry["time"] + float(cfg["duration"]) or float(leader.speed) < 1.0
        ):
            leader.acceleration_override = None
            entry["state"] = "done"

    def _cut_in_is_clear(self) -> bool:
        """Whether the ``cut_in`` vehicle's merge into the target lane is clear of that lane's other
        vehicles (the ego aside), in the executor's lane frame."""
        env = self.env
        executor = env.executor
        assert executor is not None
        vehicle = env.roles[CUT_IN]
        candidate = executor.corridor.track(vehicle)
        lane = [v for v in executor.tracked if executor.target_number in v.lanes and v.vehicle is not vehicle]
        return merge_gap_is_clear(candidate, lane)

    def _cut_in_front(self, t: float) -> None:
        env = self.env
        entry = self.state["cut_in_front"]
        if entry["state"] != "pending" or t < entry["time"]:
            return
        if env.phase not in ("following", "adjusting"):
            return
        executor = env.executor
        assert executor is not None
        low, high = (float(v) for v in self.config["cut_in_front"]["distance_range"])
        ego_s = executor.ego_state.s
        origin = [v for v in executor.tracked if executor.origin_number in v.lanes]
        candidates = [
            v
            for v in executor.tracked
            if not v.changing
            and v.lanes == frozenset({executor.target_number})
            and low <= v.s - ego_s <= high
            and hasattr(v.vehicle, "target_lane_index")
            and merge_is_clear(v, origin, ego_s)
        ]
        if not candidates:
            return
        vehicle = min(candidates, key=lambda v: v.s).vehicle
        vehicle.target_lane_index = env.ego_lane_index
        env.roles.setdefault("cut_in_front", vehicle)
        entry.update(state="done", vehicle=vehicle)


#: Time headway [s] a ``cut_in_front`` vehicle keeps at least to the ego-lane vehicle it merges behind.
CUT_IN_FRONT_HEADWAY = 0.5
#: Time [s] over which its closing speed on that vehicle counts: a highway-env vehicle follows the
#: vehicles of its new lane only once its ``lane_index`` switches, about half-way through its lane change.
CUT_IN_FRONT_CLOSING_TIME = 2.0


def merge_is_clear(candidate: TrackedVehicle, origin: list[TrackedVehicle], ego_s: float) -> bool:
    """Whether ``candidate`` can merge into the ego's lane just ahead of the ego without hitting
    another vehicle of that lane: no vehicle of the lane is between the ego and the candidate, and
    the first one ahead of the candidate (if any) is ahead by a bumper gap of at least
    ``CUT_IN_FRONT_HEADWAY * v + CUT_IN_FRONT_CLOSING_TIME * max(v - v_ahead, 0)`` (a short headway,
    not a forced crash; its IDM takes over once it is in the lane).

    :param candidate: the target-lane vehicle, in the executor's lane frame.
    :param origin: the vehicles claiming the ego's lane (the ego excluded).
    :param ego_s: the ego's longitudinal centre [m].
    """
    ahead = None
    for other in origin:
        if other.vehicle is candidate.vehicle:
            continue
        if ego_s <= other.s <= candidate.s:
            return False
        if other.s > candidate.s and (ahead is None or other.s < ahead.s):
            ahead = other
    return ahead is None or keeps_merge_headway(candidate, ahead)


def keeps_merge_headway(rear: TrackedVehicle, front: TrackedVehicle) -> bool:
    """Whether ``rear`` is behind ``front`` by a bumper gap of at least
    ``CUT_IN_FRONT_HEADWAY * v_rear + CUT_IN_FRONT_CLOSING_TIME * max(v_rear - v_front, 0)``: the
    short but safe gap a scripted merge leaves to the vehicles of the lane it enters."""
    gap = longitudinal_gap(rear.s, rear.length, front.s, front.length)
    speed = max(rear.v_lon, 0.0)
    closing = max(speed - front.v_lon, 0.0)
    return gap >= CUT_IN_FRONT_HEADWAY * speed + CUT_IN_FRONT_CLOSING_TIME * closing


def merge_gap_is_clear(candidate: TrackedVehicle, lane: list[TrackedVehicle]) -> bool:
    """Whether ``candidate`` can merge into a lane between its vehicles ``lane`` without hitting
    one: it keeps :func:`keeps_merge_headway` to the nearest one ahead of it, and the nearest one
    behind it (at or behind its centre) keeps it to the candidate.

    :param candidate: the merging vehicle, in the executor's lane frame.
    :param lane: the vehicles claiming the lane it enters (itself excluded).
    """
    ahead = min((v for v in lane if v.s > candidate.s), key=lambda v: v.s, default=None)
    behind = max((v for v in lane if v.s <= candidate.s), key=lambda v: v.s, default=None)
    if ahead is not None and not keeps_merge_headway(candidate, ahead):
        return False
    return behind is None or keeps_merge_headway(behind, candidate)
