"""Fault attribution of a collision, at the step it happens: a pure function of two tracked states.

The rule (written in ``docs/paper-mapping.md``, "Fault attribution"), in order:

1. **stopped ego**: the ego drove slower than ``stopped_speed`` (0.5 m/s): not at fault
   (nuPlan's ``STOPPED_EGO_COLLISION``).
   **wreck**: the other vehicle had crashed into a third one less than ``response_window`` before
   (a crashed highway-env vehicle stops within about a second, far harder than the
   ``max_braking`` RSS lets a leader brake, so the ego's safe distance did not cover it): not at
   fault. Later than that the wreck is a stopped obstacle like any other and the rules below apply.
2. **who entered the shared lane last**: the *contact lane* is the lane both vehicles claim
   (:mod:`~highway_lc_hrl.safety.corridor`: in it, or moving into it); if several, the one nearest
   to the midpoint of the two centres; if none, the lane nearest to that midpoint. The vehicle
   whose claim on it is the more recent entered it last and is at fault; a vehicle that does not
   claim the contact lane counts as entering it now.
3. **same claim time** (both in the lane all along, or entering at the same control step): the
   rear vehicle is at fault (it must keep its distance): the ego is not at fault when hit from
   behind, at fault when it hits a vehicle ahead or side by side.
4. **time to respond**: rule 2 is reversed when the contact comes more than ``response_window``
   (3 s) after the later vehicle entered the lane and the earlier one is the rear vehicle: it had
   time to respond (RSS: a cut-in at a safe distance leaves the rear car responsible). So an ego
   that hits a vehicle ahead long after it cut in is at fault, and an ego rear-ended long after it
   changed lane is not.

The kind of contact follows nuPlan's categories: ``front`` (the other is ahead of the ego),
``rear`` (behind), ``lateral`` (side by side: the footprints overlap more along the lane than
across it), and ``stopped_ego``.

:func:`classify_collision` is the rule on two tracked states; :func:`classify_ego_collision` finds
the ego's partner among an executor's tracked vehicles and applies it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from highway_lc_hrl.safety.corridor import Corridor, TrackedVehicle, update_claims
from highway_lc_hrl.safety.rss import lateral_gap, longitudinal_gap

if TYPE_CHECKING:
    from highway_lc_hrl.safety.executor import LaneChangeExecutor

#: Speed [m/s] below which the ego counts as stopped.
STOPPED_SPEED = 0.5
#: Time [s] after another vehicle entered the ego's lane from which a rear-end is the ego's fault.
RESPONSE_WINDOW = 3.0


@dataclass(frozen=True, slots=True)
class Collision:
    """One classified collision of the ego.

    :param role: the other vehicle's role (``leader``, ``target_leader``, ``target_follower``,
        ``cut_in``, ..., or ``other``).
    :param kind: ``front``, ``rear``, ``lateral`` or ``stopped_ego``.
    :param at_fault: whether the ego is at fault.
    :param reason: the rule that decided, in words.
    :param time: the episode time [s].
    :param lane: the contact lane's number in the corridor's lanes.
    """

    role: str
    kind: str
    at_fault: bool
    reason: str
    time: float
    lane: int

    def as_dict(self) -> dict[str, object]:
        """A JSON-ready dict."""
        return {
            "role": self.role,
            "kind": self.kind,
            "at_fault": self.at_fault,
            "reason": self.reason,
            "time": self.time,
            "lane": self.lane,
        }


def contact_kind(ego: TrackedVehicle, other: TrackedVehicle) -> str:
    """``front``, ``rear`` or ``lateral``: where ``other`` touches the ego (see the module docstring)."""
    lon_overlap = 0.5 * (ego.length + other.length) - abs(other.s - ego.s)
    lat_overlap = 0.5 * (ego.width + other.width) - abs(other.y - ego.y)
    if lon_overlap > lat_overlap:
        return "lateral"
    return "front" if other.s >= ego.s else "rear"


def classify_collision(
    ego: TrackedVehicle,
    other: TrackedVehicle,
    ego_claims: Mapping[int, float],
    other_claims: Mapping[int, float],
    corridor: Corridor,
    time: float,
    role: str = "other",
    stopped_speed: float = STOPPED_SPEED,
    response_window: float = RESPONSE_WINDOW,
    other_crashed_at: float | None = None,
) -> Collision:
    """Classify a collision between the ego and ``other`` (see the module docstring).

    :param ego: the ego's tracked state at the collision.
    :param other: the other vehicle's tracked state.
    :param ego_claims: lane number -> time [s] since which the ego claims it.
    :param other_claims: the same for the other vehicle.
    :param corridor: the lane frame both states are in.
    :param time: the episode time [s].
    :param role: the other vehicle's role.
    :param stopped_speed: [m/s].
    :param response_window: [s].
    :param other_crashed_at: the time [s] ``other`` was first seen crashed (into a third vehicle)
        before this collision, or None.
    """
    mid = 0.5 * (ego.y + other.y)
    shared = set(ego_claims) & set(other_claims)
    if shared:
        lane = min(shared, key=lambda k: abs(corridor.centres[k] - mid))
    else:
        lane = corridor.nearest_lane(mid)
    kind = contact_kind(ego, other)
    if abs(ego.v_lon) < stopped_speed:
        return Collision(role, "stopped_ego", False, "the ego was stopped", time, lane)
    if (
        other_crashed_at is not None
        and other_crashed_at < time
        and time - other_crashed_at <= response_window
    ):
        return Collision(
            role,
            kind,
            False,
            f"the other vehicle had crashed into a third one {time - other_crashed_at:.1f} s before",
            time,
            lane,
        )
    t_ego = ego_claims.get(lane, time)
    t_other = other_claims.get(lane, time)
    if t_other > t_ego:
        if kind == "front" and time - t_other > response_window:
            return Collision(
                role, kind, True, "the ego hit a vehicle that had entered its lane long before", time, lane
            )
        return Collision(role, kind, False, "the other vehicle entered the ego's lane last", time, lane)
    if t_ego > t_other:
        if kind == "rear" and time - t_ego > response_window:
            return Collision(
                role, kind, False, "the vehicle behind hit the ego long after it entered the lane", time, lane
            )
        return Collision(role, kind, True, "the ego entered the other vehicle's lane last", time, lane)
    if kind == "rear":
        return Collision(role, kind, False, "the ego was hit from behind in its lane", time, lane)
    return Collision(
        role, kind, True, f"the ego hit a vehicle {'ahead' if kind == 'front' else 'beside it'}", time, lane
    )


def footprint_separation(a: TrackedVehicle, b: TrackedVehicle) -> float:
    """The larger of the longitudinal and lateral gaps between two footprints [m]: <= 0 when they
    overlap (the more negative, the deeper), > 0 apart."""
    return max(longitudinal_gap(a.s, a.length, b.s, b.length), lateral_gap(a.y, a.width, b.y, b.width))


def classify_ego_collision(executor: LaneChangeExecutor, roles: Mapping[str, Any], time: float) -> Collision:
    """Classify the ego's collision of this control step from the executor's tracking.

    The partner is the crashed vehicle whose footprint is nearest to (deepest in) contact with the
    ego's: others may be wrecks of an earlier collision nearby. A collision with nothing the road
    lists is the ego's doing.

    :param executor: the episode's executor, refreshed after the step.
    :param roles: role name -> vehicle (the scenario's roles).
    :param time: the episode time [s].
    """
    ego = executor.ego_state
    crashed = [t for t in executor.tracked if getattr(t.vehicle, "crashed", False)]
    if not crashed:
        return Collision("other", "front", True, "no other vehicle found", time, executor.origin_number)
    other = min(crashed, key=lambda t: footprint_separation(ego, t))
    by_id = {id(v): role for role, v in roles.items()}
    return classify_collision(
        ego,
        other,
        executor.claim_times(ego.vehicle),
        executor.claim_times(other.vehicle),
        executor.corridor,
        time,
        role=by_id.get(id(other.vehicle), "other"),
        other_crashed_at=executor.crash_time(other.vehicle),
    )


class CollisionWitness:
    """The fault rule for an ego no executor tracks (highway-env's own egos, any road): every
    vehicle's lane claims in one lane frame, updated at each :meth:`observe`, and the ego's first
    collision classified by :func:`classify_collision` as :func:`classify_ego_collision` does for an
    executor's ego (same partner choice, claim times and wreck rule).

    :param road: the road.
    :param ego: the ego vehicle.
    :param horizon: the lateral prediction horizon of the lane claims [s] (the executor's default).
    """

    def __init__(self, road: Any, ego: Any, horizon: float = 2.0) -> None:
        self.corridor = Corridor(road, ego.lane_index, horizon)
        self.ego = ego
        #: vehicle id -> lane number -> time [s] since which it claims that lane.
        self.claims: dict[int, dict[int, float]] = {}
        #: vehicle id -> the first time [s] it was seen crashed.
        self.crash_times: dict[int, float] = {}
        #: The ego's first collision, once it happened.
        self.collision: Collision | None = None

    def observe(self, time: float) -> None:
        """Track every vehicle after a simulation frame; classify the ego's collision when it first
        crashes.

        :param time: the episode time [s].
        """
        tracked = self.corridor.snapshot()
        update_claims(self.claims, tracked, time)
        for t in tracked:
            if getattr(t.vehicle, "crashed", False):
                self.crash_times.setdefault(id(t.vehicle), time)
        if self.collision is not None or not self.ego.crashed:
            return
        ego = next(t for t in tracked if t.vehicle is self.ego)
        others = [t for t in tracked if t.vehicle is not self.ego and getattr(t.vehicle, "crashed", False)]
        if not others:
            lane = self.corridor.nearest_lane(ego.y)
            self.collision = Collision("other", "front", True, "no other vehicle found", time, lane)
            return
        other = min(others, key=lambda t: footprint_separation(ego, t))
        self.collision = classify_collision(
            ego,
            other,
            self.claims[id(self.ego)],
            self.claims[id(other.vehicle)],
            self.corridor,
            time,
            other_crashed_at=self.crash_times.get(id(other.vehicle)),
        )
