"""The safety rules of one ego's lane change: the tracked scene around it, when a lane change may
start, continue or return, and the guard on its acceleration command.

:class:`SafetyRules` tracks every vehicle that can enter the ego's corridor
(:mod:`highway_lc_hrl.safety.corridor`) and answers the rules below for the phase it is told;
:class:`~highway_lc_hrl.safety.executor.LaneChangeExecutor` builds on it with the decisions, the
chosen gap and the phase machine.

The rules, with O the lane of origin, T the target lane, and "the T-front / T-rear" the nearest
vehicles ahead of / behind the ego among those *claiming* T (in T, or moving into it):

- **start** (:meth:`SafetyRules.gap_is_safe`): the paper's eq. (5)-(6) clearance rule
  towards the T-front, the T-rear and the leader, and, with ``rss`` set, the RSS longitudinal safe
  distance towards the T-front and the T-rear (:func:`~highway_lc_hrl.safety.rss.longitudinal_safe_distance`);
  with ``start_braking_jerk`` set, an ego that brakes now is predicted as braking on until its
  command can have risen back to 0 (:meth:`SafetyRules.ego_travel`) in the T-rear's clearance;
- **continue or abort** (:meth:`SafetyRules.continue_is_safe`,
  :meth:`SafetyRules.return_is_safe`): while executing, continuing is unsafe when the
  clearance to the T-front or T-rear is predicted below ``d_0`` over the remaining manoeuvre (the
  paper-side abort rule, before the ego's centre crosses into T), or when a vehicle *entering* T
  violates the RSS longitudinal distance (at any time). An unsafe continuation is aborted only if
  returning is safe (RSS towards the O-front and O-rear); if neither is safe the ego keeps its
  manoeuvre and brakes by the proper response;
- **guard** (:meth:`SafetyRules.guard_bound`): an upper bound on the commanded
  acceleration: the IDM law towards the front vehicle of each lane the ego's footprint claims and
  of the lane a running manoeuvre heads for (T while executing, O while aborting), claimers
  included (but not a claimer of the lane the ego is leaving that it is already laterally safe
  from, :meth:`SafetyRules.passed_beside`), and the RSS proper response ``-b_min`` while the
  situation with any claimer ahead in those lanes is dangerous (RSS Definition 8: longitudinal and
  lateral distances both below their safe values) or while neither continuing nor returning is safe; with
  ``lateral_acceleration_limit`` set, while a manoeuvre runs, also the bound that keeps the speed
  at most the one at which the rest of the path reaches that lateral acceleration
  (:func:`~highway_lc_hrl.control.quintic.path_speed_limit`: the path ``y(x)`` is tracked whatever
  the speed, so a lane change started slowly and driven faster would corner harder than planned);
  with ``stationary_queue_gap`` set, while no manoeuvre runs, the even braking that comes to rest
  that far behind a stopped car in O (:meth:`SafetyRules.queue_bound`); with ``braking_onset``
  set, the IDM bound's eased group also holds the command where braking at ``guard_jerk_limit``
  still keeps the RSS distance to the car ahead (:meth:`SafetyRules.braking_onset_bound`).
"""

from __future__ import annotations

import math
from typing import Any

from highway_env.road.road import LaneIndex, Road

from highway_lc_hrl.control.quintic import path_speed_limit, rest_to_rest_progress_time
from highway_lc_hrl.safety import rss
from highway_lc_hrl.safety.corridor import Corridor, TrackedVehicle, nearest_in_lane, update_claims
from highway_lc_hrl.safety.settings import (
    BRAKING_ONSET_MARGIN,
    ENVELOPE_JERK,
    PULL_OUT_LATERAL_MARGIN,
    PULL_OUT_SPEED_GAIN,
    QUEUE_CREEP_GAIN,
    QUEUE_RELEASE_SPEED,
    QUEUE_STOPPED_SPEED,
    ExecutorSettings,
    Phase,
)
from highway_lc_hrl.vehicle.laws import (
    even_stopping_acceleration,
    idm_acceleration,
    idm_desired_gap,
    recovery_travel,
)


def commanded_acceleration(vehicle: Any) -> float:
    """The acceleration [m/s^2] a vehicle commands on this step: highway-env's ``action`` dict's
    ``"acceleration"``, 0 for a vehicle without one (what the guard predicts a car ahead keeps)."""
    action = getattr(vehicle, "action", None)
    return float(action.get("acceleration", 0.0)) if isinstance(action, dict) else 0.0


def _clearance_holds(
    rear: TrackedVehicle,
    front: TrackedVehicle,
    horizon: float,
    required: float,
    front_travel: float | None = None,
) -> bool:
    """Whether the bumper-to-bumper clearance of a rear-front pair, now and predicted ``horizon``
    [s] ahead, is at least ``required`` [m] (the eq. (5) clearance test). The rear car is predicted
    at constant speed; the front car too, or over ``front_travel`` [m] when given (a braking ego,
    :func:`~highway_lc_hrl.vehicle.laws.recovery_travel`: the clearance is then concave in time, so
    its two ends bound it)."""
    c = front.s - rear.s - 0.5 * (rear.length + front.length)
    travel = front.v_lon * horizon if front_travel is None else front_travel
    return min(c, c + travel - rear.v_lon * horizon) >= required


#: What :meth:`SafetyRules.start_refusal` can name, in the order the start rule tests them.
START_REFUSALS = (
    "front-alongside",
    "front-clearance",
    "front-rss",
    "rear-alongside",
    "rear-clearance",
    "rear-rss",
    "leader",
    "far-lane",
    "stopped-car",
)


class SafetyRules:
    """The tracked scene and the safety rules of one ego's lane change from ``origin`` to ``target``
    (see the module docstring); :attr:`phase` says which rules apply.

    Call :meth:`refresh` after every simulation advance and :meth:`command` with the acceleration
    command (it returns the guarded one).

    :param road: the road.
    :param ego: a vehicle with :class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo`'s manoeuvre API
        (``start_lane_change``, ``abort_lane_change``, ``lane_change_state``, ``reference``,
        ``planned_lane_change_duration``, ``longitudinal_speed``, ``min_lane_change_speed``, ``time``;
        with ``pull_out_gap`` also ``start_lane_change``'s ``path_length``, ``path_fixed``,
        ``fixed_path_speed`` and ``timing``; with ``start_braking_jerk`` also
        ``acceleration_command``).
    :param origin: the ego's lane of origin.
    :param target: the target lane.
    :param settings: the rules' parameters.
    :param phase: the phase the rules start in.
    """

    def __init__(
        self,
        road: Road,
        ego: Any,
        origin: LaneIndex,
        target: LaneIndex,
        settings: ExecutorSettings | None = None,
        phase: Phase = Phase.FOLLOWING,
    ) -> None:
        self.road = road
        self.ego = ego
        self.settings = settings or ExecutorSettings()
        self.origin: LaneIndex = (str(origin[0]), str(origin[1]), int(origin[2]))
        self.target: LaneIndex = (str(target[0]), str(target[1]), int(target[2]))
        self.corridor = Corridor(road, self.origin, horizon=self.settings.prediction_horizon)
        origin_number = self.corridor.lane_number(self.origin)
        target_number = self.corridor.lane_number(self.target)
        if origin_number is None or target_number is None or origin_number == target_number:
            raise ValueError(f"origin {origin!r} and target {target!r} must be two side lanes of one road")
        self.origin_number: int = origin_number
        self.target_number: int = target_number
        far = 2 * target_number - origin_number
        #: The lane beyond the target lane (its cars may merge into the target lane too), if any.
        self.far_number: int | None = far if 0 <= far < len(self.corridor.lanes) else None
        self.phase: Phase = phase
        #: Lane whose front vehicle is "the leader": the lane of origin, the target lane once changed.
        self.leader_lane: LaneIndex = self.origin
        self.guard_active = False
        self.guard_interventions = 0
        #: Whether the RSS proper response brakes the ego now, and on how many control steps it did.
        self.proper_response = False
        self.proper_responses = 0
        #: The nearest claimer ahead that holds the ego back in each lane the guard watches, at the
        #: last :meth:`guard_bounds` (none a stopped car the ego pulls out past).
        self.guarded_fronts: list[TrackedVehicle] = []
        #: Guard evaluations that engaged the emergency brake.
        self.emergency_brakes = 0
        self.time = 0.0
        #: For each vehicle (by ``id``), the time [s] since which it claims each lane number.
        self.claims: dict[int, dict[int, float]] = {}
        #: For each vehicle (by ``id``) seen crashed, the first refresh time [s] it was.
        self.crash_times: dict[int, float] = {}
        self._nominal_duration = float(ego.planned_lane_change_duration(self.target))
        self.tracked: list[TrackedVehicle] = []
        self.ego_state: TrackedVehicle
        self.refresh(0.0)

    # ------------------------------------------------------------------ perception
    def refresh(self, time: float) -> None:
        """Track every vehicle again (after the simulation advanced) and update the lane claims.

        :param time: the episode time [s].
        """
        self.time = float(time)
        self.tracked = self.corridor.snapshot(exclude=self.ego)
        ego = self.corridor.track(self.ego)
        #: The lanes the ego's own footprint claims (now and over the prediction), without the
        #: manoeuvre's two lanes that :attr:`ego_state` adds for the other vehicles' sake.
        self.ego_footprint_lanes: frozenset[int] = ego.lanes
        lanes = set(ego.lanes)
        if self.phase in (Phase.EXECUTING, Phase.ABORTING):
            lanes |= {self.origin_number, self.target_number}
        self.ego_state = TrackedVehicle(
            ego.vehicle,
            ego.s,
            ego.y,
            ego.v_lon,
            ego.v_lat,
            ego.length,
            ego.width,
            frozenset(lanes),
            ego.changing,
        )
        update_claims(self.claims, (*self.tracked, self.ego_state), self.time)
        for t in (*self.tracked, self.ego_state):
            if getattr(t.vehicle, "crashed", False):
                self.crash_times.setdefault(id(t.vehicle), self.time)

    def neighbours(self, lane: LaneIndex) -> tuple[TrackedVehicle | None, TrackedVehicle | None]:
        """The nearest claimers of ``lane`` ahead of and behind the ego (front, rear)."""
        number = self.corridor.lane_number(lane)
        if number is None:
            return None, None
        return nearest_in_lane(self.tracked, number, self.ego_state.s)

    def _perceived(self, t: TrackedVehicle | None) -> TrackedVehicle | None:
        if t is None or abs(t.s - self.ego_state.s) > self.settings.perception_distance:
            return None
        return t

    # ------------------------------------------------------------------ manoeuvre geometry
    @property
    def manoeuvre_duration(self) -> float:
        """t of eq. (5) [s]: the running manoeuvre's duration, else the nominal one (planned from
        rest at the lane centre at construction)."""
        reference = getattr(self.ego, "reference", None)
        if reference is not None:
            # as planned at the start: a re-timed reference covers only the rest of the manoeuvre
            return float(getattr(self.ego, "manoeuvre_duration", None) or reference.duration)
        return self._nominal_duration

    def can_plan(self) -> bool:
        """Whether the ego drives fast enough for its executor to plan a lane change or an abort."""
        ego = self.ego
        return float(ego.longitudinal_speed) >= float(ego.min_lane_change_speed)

    def crossed_into_target_lane(self) -> bool:
        """Whether the ego's centre is within the target lane."""
        k = self.target_number
        return abs(self.ego_state.y - self.corridor.centres[k]) <= 0.5 * self.corridor.widths[k]

    def _remaining(self) -> float:
        reference = getattr(self.ego, "reference", None)
        if reference is None:
            return 0.0
        return max(0.0, float(reference.t_t) - float(self.ego.time))

    # ------------------------------------------------------------------ RSS
    def _lon(self, rear: TrackedVehicle, front: TrackedVehicle) -> tuple[float, float]:
        """(gap, RSS safe distance) [m] of a rear-front pair."""
        gap = rss.longitudinal_gap(rear.s, rear.length, front.s, front.length)
        assert self.settings.rss is not None
        return gap, rss.longitudinal_safe_distance(rear.v_lon, front.v_lon, self.settings.rss)

    def start_clearance(self, v_rear: float) -> float:
        """The start rule's bumper-to-bumper clearance [m] of a pair whose rear car drives at
        ``v_rear`` [m/s]: ``d_0 + tau_g v_rear``."""
        return self.settings.minimum_distance + self.settings.lane_change_time_gap * v_rear

    def lon_safe(self, other: TrackedVehicle) -> bool:
        """Whether the ego and ``other`` are at least the RSS longitudinal distance apart (True
        without ``rss``)."""
        if self.settings.rss is None:
            return True
        ego = self.ego_state
        gap, d = self._lon(ego, other) if other.s >= ego.s else self._lon(other, ego)
        return gap >= d

    def dangerous(self, other: TrackedVehicle) -> bool:
        """RSS Definition 8 between the ego and ``other`` (False without ``rss``)."""
        p = self.settings.rss
        if p is None:
            return False
        ego = self.ego_state
        if other.s >= ego.s:
            lon_gap, d_lon = self._lon(ego, other)
        else:
            lon_gap, d_lon = self._lon(other, ego)
        if lon_gap >= d_lon:
            return False  # longitudinally safe: not dangerous, whatever the lateral distances
        return rss.is_dangerous(lon_gap, d_lon, *self._lateral(other.y, other.width, other.v_lat))

    def _lateral(self, y: float, width: float, v_lat: float) -> tuple[float, float]:
        """(side gap, RSS safe lateral distance) [m] between the ego and a car of that lateral
        centre, width and lateral speed (frame units; needs ``rss``)."""
        p = self.settings.rss
        assert p is not None
        ego = self.ego_state
        gap = rss.lateral_gap(ego.y, ego.width, y, width)
        # car 1 is the one on the negative (left) side; speeds positive from car 1 towards car 2
        if ego.y <= y:
            return gap, rss.lateral_safe_distance(ego.v_lat, v_lat, p)
        return gap, rss.lateral_safe_distance(v_lat, ego.v_lat, p)

    # ------------------------------------------------------------------ the rules
    def gap_is_safe(self) -> bool:
        """The start rule (eq. (5)-(6), plus RSS): whether the target gap admits the lane change now.

        For each pair that shares a lane during the manoeuvre (ego behind the T-front, T-rear
        behind the ego) the clearance c (bumper to bumper) and its constant-speed prediction over
        the manoeuvre duration t must both be at least ``d_0 + tau_g v_rear``; towards the leader
        in the lane being left only ``d_0``, over the first half of t. With ``rss``, the T-front and
        the T-rear must also be at the RSS longitudinal safe distance. Absent (or unperceived)
        vehicles impose nothing. :meth:`start_refusal` says which part refuses.
        """
        return self.start_refusal() is None

    def start_refusal(self) -> str | None:
        """Which part of the start rule (:meth:`gap_is_safe`) refuses the lane change now, in the
        order the rule tests them, or ``None`` when it admits it: one of :data:`START_REFUSALS`.

        ``front-*`` concern the T-front (:meth:`front_refusal`); ``rear-alongside``: the T-rear is
        not behind the ego's centre; ``rear-clearance``: its clearance to the ego, now or predicted
        over the manoeuvre, is below ``d_0 + tau_g v_rear`` (with ``start_braking_jerk``, the ego
        predicted as still braking, :meth:`ego_travel`); ``rear-rss``: it is not at the RSS
        longitudinal distance; ``leader``: the clearance to the leader in the lane being left,
        over half the manoeuvre, is below ``d_0``; ``far-lane``: a car claiming the lane beyond the
        target lane is not at the RSS distance (``far_lane_caution``); ``stopped-car``: the path
        that clears a stopped car ahead (:meth:`pull_out_path_length`, ``pull_out_gap``) has no room
        or is too short for the ego's speed (``fixed_path_speed``); the ego slows down first.
        """
        s = self.settings
        ego = self.ego_state
        t = self.manoeuvre_duration
        front, rear = (self._perceived(v) for v in self.neighbours(self.target))
        leader = self._perceived(self.neighbours(self.leader_lane)[0])
        if front is not None:
            refusal = self.front_refusal(front)
            if refusal is not None:
                return refusal
        if rear is not None:
            if ego.s - rear.s <= 0:
                return "rear-alongside"
            if not _clearance_holds(rear, ego, t, self.start_clearance(rear.v_lon), self.ego_travel(t)):
                return "rear-clearance"
            if not self.lon_safe(rear):
                return "rear-rss"
        if leader is not None and not _clearance_holds(ego, leader, t / 2, s.minimum_distance):
            return "leader"
        if s.rss is not None and s.far_lane_caution and self.far_number is not None:
            for other in self.tracked:
                if self.far_number in other.lanes and not self.lon_safe(other):
                    return "far-lane"
        length = self.pull_out_path_length()
        if length is not None and (
            length <= 0.0 or ego.v_lon > self.ego.fixed_path_speed(self.target, length)
        ):
            return "stopped-car"
        return None

    def ego_travel(self, horizon: float) -> float | None:
        """The start rule's prediction of the ego's travel [m] over ``horizon`` [s] with
        ``start_braking_jerk`` J set: its applied command now (``acceleration_command``), when
        braking, rising back to 0 no faster than J (the actuator's rate limit,
        :func:`~highway_lc_hrl.vehicle.laws.recovery_travel`), so that a car behind in the target
        lane is judged against an ego that is still slowing down; ``None`` (constant speed) when
        J is unset."""
        jerk = self.settings.start_braking_jerk
        if jerk is None:
            return None
        applied = float(self.ego.acceleration_command)
        return recovery_travel(self.ego_state.v_lon, applied, jerk, horizon)

    def front_is_clear(self, front: TrackedVehicle) -> bool:
        """The start rule's half towards the T-front ``front`` (see :meth:`gap_is_safe`): ahead of the
        ego, its clearance and the constant-speed prediction of it over the manoeuvre duration at
        least ``d_0 + tau_g v_ego``, and (with ``rss``) at the RSS longitudinal safe distance."""
        return self.front_refusal(front) is None

    def front_refusal(self, front: TrackedVehicle) -> str | None:
        """Which part of :meth:`front_is_clear` fails for ``front``, or ``None``: ``front-alongside``
        (not ahead of the ego's centre), ``front-clearance`` (clearance now or predicted below
        ``d_0 + tau_g v_ego``) or ``front-rss`` (not at the RSS longitudinal distance)."""
        ego = self.ego_state
        if front.s - ego.s <= 0:
            return "front-alongside"
        if not _clearance_holds(ego, front, self.manoeuvre_duration, self.start_clearance(ego.v_lon)):
            return "front-clearance"
        if not self.lon_safe(front):
            return "front-rss"
        return None

    def gap_became_unsafe(self) -> bool:
        """The paper-side abort rule: before the ego's centre crosses into the target lane, the
        predicted clearance to the T-front or the T-rear over the remaining manoeuvre time drops
        below ``d_0``."""
        if self.crossed_into_target_lane():
            return False  # committed: already in the target lane
        remaining = self._remaining()
        ego = self.ego_state
        d0 = self.settings.minimum_distance
        front, rear = (self._perceived(v) for v in self.neighbours(self.target))
        if rear is not None and not _clearance_holds(rear, ego, remaining, d0):
            return True
        return front is not None and not _clearance_holds(ego, front, remaining, d0)

    def intruders(self, lane_number: int) -> list[TrackedVehicle]:
        """Vehicles moving into lane ``lane_number`` (claiming it while changing lane) that are not
        at the RSS longitudinal distance from the ego."""
        return [t for t in self.tracked if t.changing and lane_number in t.lanes and not self.lon_safe(t)]

    def continue_is_safe(self) -> bool:
        """Whether continuing the running lane change is safe (see the module docstring)."""
        if self.gap_became_unsafe():
            return False
        return not self.intruders(self.target_number)

    def return_is_safe(self) -> bool:
        """Whether returning to the lane of origin is safe: the nearest claimers of the lane of
        origin ahead and behind are at the RSS longitudinal distance and none of them is entering
        the lane within it."""
        front, rear = self.neighbours(self.origin)
        for t in (front, rear):
            if t is not None and not self.lon_safe(t):
                return False
        return not self.intruders(self.origin_number)

    # ------------------------------------------------------------------ the guard
    def guarded_lanes(self) -> frozenset[int]:
        """The lanes whose nearest claimer ahead bounds the ego's acceleration: those its footprint
        claims (now and over the prediction horizon) and, while a manoeuvre runs, the lane it heads
        for (the target lane while executing, the lane of origin while aborting). A lane the ego
        has left does not hold it back: a stopped car in the lane of origin does not stop an ego
        that is already beside it in the target lane.
        """
        lanes = set(self.ego_footprint_lanes)
        if self.phase == Phase.EXECUTING:
            lanes.add(self.target_number)
        elif self.phase == Phase.ABORTING:
            lanes.add(self.origin_number)
        return frozenset(lanes)

    def passed_beside(self, lane: int, front: TrackedVehicle) -> bool:
        """Whether ``front``, the nearest claimer ahead in ``lane``, no longer holds the ego back
        because the ego is leaving that lane beside it: a manoeuvre runs, ``lane`` is the lane it
        leaves (O while executing, T while aborting; not the lane it heads for, nor a lane beyond
        it that the ego's predicted footprint sweeps into), and the two are laterally safe by RSS
        Definition 7 (:func:`~highway_lc_hrl.safety.rss.lateral_safe_distance`, ``mu`` and the
        lateral speeds included; footprints axis-aligned in the lane frame, as everywhere in the
        corridor), ``front``'s swept over the prediction horizon by its lateral speed.

        Without it an ego whose corner still overlaps the lane of origin by centimetres is braked to
        a standstill behind a stopped car it is already beside, and a stopped ego does not move on
        its path ``y(x)``: the lane change never completes. False without ``rss``.
        """
        if self.settings.rss is None or self.phase not in (Phase.EXECUTING, Phase.ABORTING):
            return False
        leaving = self.origin_number if self.phase == Phase.EXECUTING else self.target_number
        if lane != leaving:
            return False
        sweep = front.v_lat * self.settings.prediction_horizon
        y_low, y_high = min(front.y, front.y + sweep), max(front.y, front.y + sweep)
        gap, safe = self._lateral(0.5 * (y_low + y_high), front.width + (y_high - y_low), front.v_lat)
        return gap >= safe

    def holding_back(self, lane: int) -> list[TrackedVehicle]:
        """The claimers of ``lane`` ahead of the ego that hold it back, nearest first: every one but
        those it is leaving the lane beside (:meth:`passed_beside`). The guard's IDM bound follows the
        first; its RSS responses check them all, since a claimer that overlaps ``lane`` by a corner
        (a wreck astride the lane line, laterally clear of the ego) can hide the car squarely ahead.

        :param lane: a lane number of the corridor.
        """
        s = self.ego_state.s
        ahead = sorted((t for t in self.tracked if lane in t.lanes and t.s >= s), key=lambda t: t.s)
        return [t for t in ahead if not self.passed_beside(lane, t)]

    def guard_bound(self) -> float:
        """Upper bound [m/s^2] the guard puts on the ego's acceleration command: the smaller of
        :meth:`guard_bounds`' two (see there).
        """
        idm, rest = self.guard_bounds()
        return min(idm, rest)

    def guard_bounds(self) -> tuple[float, float]:
        """The guard's two upper bounds [m/s^2] on the ego's acceleration command, (IDM, the rest).

        The first is the IDM bound (below); the second the smallest of the lateral envelope, the
        queue bound, the RSS proper response and the emergency brake (the box's upper bound when
        none acts). Only the IDM bound is rate limited by ``guard_jerk_limit`` (:meth:`command`):
        the envelope and the queue bound are smooth by their own design (an envelope at
        :data:`ENVELOPE_JERK`, an even deceleration from where the stopped car is seen) and must
        hold where they are computed, the RSS responses must act at once.

        The IDM acceleration with an unbounded desired speed, ``a_max (1 - (s*/s)^2)``,
        ``s* = s_0 + max(0, v T + v dv / (2 sqrt(a_max b)))`` (``s`` the bumper-to-bumper gap, ``dv``
        the closing speed, ``a_max`` the action box's upper bound) towards the nearest claimer ahead
        in each lane the ego occupies (both lanes while a manoeuvre runs) that holds it back
        (:meth:`holding_back`: not one it is leaving the lane beside, :meth:`passed_beside`); with
        ``rss``, at most the proper response ``-b_min`` while any claimer ahead that holds it back
        (not only the nearest) is in a dangerous situation with the ego or
        while :attr:`proper_response` is set, and the emergency brake ``-emergency_deceleration``
        (below the action box's lower bound) while braking at ``b_min`` would not avoid a dangerous
        vehicle ahead that keeps its present deceleration
        (:func:`~highway_lc_hrl.safety.rss.required_deceleration`); with
        ``lateral_acceleration_limit``, at most :meth:`lateral_envelope_bound`; with
        ``stationary_queue_gap``, at most :meth:`queue_bound`. Otherwise never below
        the action box's lower bound; the box's upper bound when nothing constrains it.
        """
        low, high = self.settings.acceleration_range
        guard = self.settings.guard
        p = self.settings.rss if guard is not None else None
        ego = self.ego_state
        bound = high
        emergency = False
        v = ego.v_lon
        fronts: list[TrackedVehicle] = []
        for lane in sorted(self.guarded_lanes()):
            ahead = self.holding_back(lane)
            if not ahead:
                continue
            front = ahead[0]
            pulls_out = self._pulls_out_from(lane, front)
            if not pulls_out:
                fronts.append(front)
            if guard is not None:
                gap = front.s - ego.s - 0.5 * (ego.length + front.length)
                # the IDM law with an unbounded desired speed, s* floored at s_0 (Treiber)
                dynamic_gap = idm_desired_gap(
                    v, v - front.v_lon, v * guard.time_headway, high, guard.comfort_deceleration
                )
                s_star = guard.minimum_gap + max(0.0, dynamic_gap)
                a = low if gap <= 0 else idm_acceleration(v, None, gap, s_star, high, delta=0.0)
                if pulls_out:
                    a = self.pull_out_bound(gap)
                bound = min(bound, max(a, low))
            if p is None:
                continue
            for other in ahead:  # not only the nearest: a car beside the lane line can hide one
                if not self.dangerous(other):
                    continue
                self.proper_response = True
                gap = other.s - ego.s - 0.5 * (ego.length + other.length)
                a_front = commanded_acceleration(other.vehicle)
                if rss.required_deceleration(gap, v, other.v_lon, -a_front) > p.min_braking:
                    emergency = True
        self.guarded_fronts = fronts
        rest = high
        if p is not None and self.proper_response:
            rest = rss.proper_response_acceleration(p, low)
        if guard is not None and self.settings.lateral_acceleration_limit is not None:
            rest = min(rest, self.lateral_envelope_bound())
        if guard is not None and self.settings.stationary_queue_gap is not None:
            rest = min(rest, self.queue_bound())
        if emergency:
            assert guard is not None
            rest = min(rest, -guard.emergency_deceleration)
            self.emergency_brakes += 1
        return bound, rest

    def _pulls_out_from(self, lane: int, front: TrackedVehicle) -> bool:
        """Whether ``pull_out_gap`` applies to ``front``, the nearest claimer ahead in ``lane`` that
        holds the ego back: a lane change executes, ``lane`` is the lane of origin and ``front`` is
        stopped (slower than :data:`QUEUE_STOPPED_SPEED`)."""
        return (
            self.settings.pull_out_gap is not None
            and self.phase == Phase.EXECUTING
            and lane == self.origin_number
            and front.v_lon < QUEUE_STOPPED_SPEED
        )

    def pull_out_bound(self, gap: float) -> float:
        """The guard's bound [m/s^2] towards a stopped car in the lane the ego leaves while its lane
        change executes, with ``pull_out_gap`` ``g`` set, in place of the IDM bound.

        IDM holds the ego at its comfortable gap ``s_0 + v T + ...`` and brakes it to rest early, and
        an ego at rest does not move along its path: a lane change started slowly behind a stopped
        car then stays half out of its lane, braked by that car, until the episode ends (traced in
        ``docs/paper-mapping.md``, "Stopped cars"). This bound only keeps the ego able to stop ``g``
        behind it at the guard's comfortable deceleration ``b``: with ``room = gap - g``,
        ``v_max = sqrt(2 b room)``; below ``v_max`` the bound is :data:`PULL_OUT_SPEED_GAIN`
        ``(v_max - v)`` (so the ego may move on, and set off from rest), above it ``-v^2 / (2 room)``
        (the even deceleration that stops at ``g``); the action box's lower bound once ``room <= 0``;
        never above the box's upper bound. The RSS checks, the emergency brake and the other lanes'
        bounds still apply.

        :param gap: the bumper-to-bumper gap [m] to the stopped car.
        """
        low, high = self.settings.acceleration_range
        guard = self.settings.guard
        assert guard is not None and self.settings.pull_out_gap is not None
        room = gap - self.settings.pull_out_gap
        if room <= 0.0:
            return low
        v = self.ego_state.v_lon
        v_max = math.sqrt(2.0 * guard.comfort_deceleration * room)
        if v <= v_max:
            return min(high, PULL_OUT_SPEED_GAIN * (v_max - v))
        return max(low, even_stopping_acceleration(v, room))

    def stopped_ahead(self) -> TrackedVehicle | None:
        """The nearest perceived claimer ahead in the lane of origin that holds the ego back
        (:meth:`holding_back`) and is slower than :data:`QUEUE_STOPPED_SPEED`, or ``None``.

        It need not be the nearest claimer: a moving car astride the lane line, passing a stopped
        one, would otherwise hide it until it has gone, as a wreck astride the line once hid a
        stopped car from the RSS check.
        """
        front = next(
            (t for t in self.holding_back(self.origin_number) if t.v_lon < QUEUE_STOPPED_SPEED), None
        )
        return self._perceived(front)

    def pull_out_path_length(self) -> float | None:
        """The length [m] in x of a lane-change path that clears the stopped car ahead
        (:meth:`stopped_ahead`) with ``pull_out_gap`` ``g`` set, or ``None`` (no key, no stopped car,
        the ego already laterally clear of it, or a car no lane change can clear).

        The path is the rest-to-rest quintic (eq. (16)) fixed in x
        (``PurePursuitEgo.start_lane_change(..., path_length)``): the ego's centre has moved the
        lateral distance ``d = (w_ego + w_car) / 2 +`` :data:`PULL_OUT_LATERAL_MARGIN` ``- sep``
        (``sep`` how far it already is beside the car) out of the lane width ``W`` at the point
        ``tau_d L`` (``rest_to_rest_progress_time(d / W)``), which must come before the bumper gap
        less ``g``: ``L = (gap - g) / tau_d``, at most the path the comfort policy plans at this
        speed or ``design_speed``'s length floor (``LaneChangeTiming.floor_length``), whichever is
        longer. On the path :meth:`~highway_lc_hrl.safety.executor.LaneChangeExecutor.pull_out_floor`
        keeps the ego creeping on towards that point, where the guard lets go of the car.
        A path re-timed in time instead
        reaches the car before clearing it when the ego speeds up on it (traced in
        ``docs/paper-mapping.md``, "Stopped cars"). ``0`` when the gap is within ``g``.
        """
        g = self.settings.pull_out_gap
        if g is None:
            return None
        front = self.stopped_ahead()
        if front is None:
            return None
        ego = self.ego_state
        target_y = self.corridor.centres[self.target_number]
        width = abs(target_y - ego.y)
        side = 1.0 if target_y > ego.y else -1.0
        needed = 0.5 * (ego.width + front.width) + PULL_OUT_LATERAL_MARGIN - side * (ego.y - front.y)
        if needed <= 0.0 or needed >= width:
            return None
        room = rss.longitudinal_gap(ego.s, ego.length, front.s, front.length) - g
        if room <= 0.0:
            return 0.0
        clear = room / rest_to_rest_progress_time(needed / width)
        floor = float(self.ego.timing.floor_length(width))
        if clear <= floor:
            return clear  # min(clear, max(floor, the comfort plan)) without planning the comfort plan
        planned = float(self.ego.planned_lane_change_duration(self.target)) * max(ego.v_lon, 0.0)
        return min(clear, max(floor, planned))

    def fixed_path_limit(self) -> float:
        """The lateral acceleration [m/s^2] the lateral envelope keeps on a path fixed in x (pulling
        out past a stopped car): ``lateral_acceleration_limit``, at most the ego's
        ``design_lateral_acceleration`` (the ego's alone without the key)."""
        design = float(self.ego.timing.design_lateral_acceleration)
        limit = self.settings.lateral_acceleration_limit
        return design if limit is None else min(limit, design)

    def queue_bound(self) -> float:
        """Upper bound [m/s^2] that brings the ego to rest ``stationary_queue_gap`` ``g_q`` behind a
        stopped vehicle ahead in its lane while no manoeuvre runs (``following``, ``adjusting``).

        The IDM bound alone lets the ego pull up to ``s_0`` behind a stopped car; a pending lane
        change then has neither the room to steer out nor the run-up to reach the target lane's
        speed, and a stopped ego cannot plan one. With ``s`` the bumper gap to the nearest claimer
        ahead in the lane of origin that is slower than :data:`QUEUE_STOPPED_SPEED`, and ``v`` the ego's
        speed: the constant deceleration that stops at ``g_q``, ``-v^2 / (2 (s - g_q))`` (the box's
        lower bound once ``s <= g_q``), never below the action box's lower bound; it lets go below
        :data:`QUEUE_RELEASE_SPEED` (the IDM bound and the modules take the ego the rest of the way,
        so it can still pull up or set off). The box's upper bound otherwise. The stopped claimer
        is :meth:`stopped_ahead`'s.

        With ``queue_creep_speed`` ``v_c`` the bound is continuous instead (no let-go, no step to the
        box's floor): outside the queue gap the larger of the even deceleration that reaches ``v_c``
        at ``g_q``, ``-(v^2 - v_c^2) / (2 (s - g_q))``, and the creep law
        ``QUEUE_CREEP_GAIN (v_c - v)``; inside it the creep law alone, so the ego creeps on at
        ``v_c`` (fast enough to plan its lane change, ``min_lane_change_speed``) until the IDM bound
        or the lane change takes over. Without it the module's command, let go below 5 m/s inside
        the gap, met the box's floor again above it (``docs/paper-mapping.md``, "A creep speed
        behind a stopped car").
        """
        low, high = self.settings.acceleration_range
        queue_gap = self.settings.stationary_queue_gap
        ego = self.ego_state
        if queue_gap is None or self.phase not in (Phase.FOLLOWING, Phase.ADJUSTING):
            return high
        creep = self.settings.queue_creep_speed
        v = ego.v_lon
        if creep is None and v <= QUEUE_RELEASE_SPEED:
            return high
        front = self.stopped_ahead()
        if front is None:
            return high
        room = rss.longitudinal_gap(ego.s, ego.length, front.s, front.length) - queue_gap
        if creep is None:
            return low if room <= 0.0 else min(high, max(low, even_stopping_acceleration(v, room)))
        bound = QUEUE_CREEP_GAIN * (creep - v)
        if room > 0.0:
            bound = max(bound, even_stopping_acceleration(v, room, final_speed=creep))
        return min(high, max(low, bound))

    def lateral_envelope_bound(self) -> float:
        """Upper bound [m/s^2] on the acceleration that keeps the running manoeuvre's lateral
        acceleration within ``lateral_acceleration_limit``.

        The reference's ``x`` is planned at the constant speed ``v_p`` it starts with, so the rest
        of the path has ``a_p``, its remaining peak ``|d2y/dt2|``, as lateral acceleration at
        ``v_p``; the speed may rise to ``v_max = path_speed_limit(v_p, a_p, limit)``. The bound is
        the acceleration from which the ego can still ease off to 0 at the jerk
        :data:`ENVELOPE_JERK` ``J`` before reaching ``v_max``: ``sqrt(2 J (v_max - v))`` (negative,
        mirrored, above ``v_max``), never below the action box's lower bound. The box's upper bound
        when no manoeuvre runs or no limit is set. On a path fixed in x (``path_fixed``: pulling out
        past a stopped car) the limit is at most the ego's ``design_lateral_acceleration``, set or
        not: that path is never stretched by a re-timing, so only the speed keeps it gentle.
        """
        low, high = self.settings.acceleration_range
        limit = self.settings.lateral_acceleration_limit
        reference = getattr(self.ego, "reference", None)
        if getattr(self.ego, "path_fixed", False):
            limit = self.fixed_path_limit()
        if limit is None or reference is None or self.phase not in (Phase.EXECUTING, Phase.ABORTING):
            return high
        planned_speed = max(float(reference.planned_speed), 0.0)
        remaining_peak = float(reference.peak_abs("y", 2, t_from=float(self.ego.time)))
        v_max = path_speed_limit(planned_speed, remaining_peak, limit)
        if math.isinf(v_max):
            return high
        margin = v_max - self.ego_state.v_lon
        bound = math.copysign(math.sqrt(2.0 * ENVELOPE_JERK * abs(margin)), margin)
        return min(high, max(low, bound))

    def command(self, acceleration: float, previous: float | None = None) -> float:
        """The acceleration to apply for a commanded one [m/s^2]: at most :meth:`guard_bound`.

        With ``guard_jerk_limit`` J and the previous applied command ``previous``, the IDM bound
        lowers the command by at most ``J / policy_frequency`` below ``previous`` per control step
        (an ACC's onset of braking, ISO 15622); the guard's other bounds (:meth:`guard_bounds`:
        lateral envelope, queue bound, RSS proper response, emergency brake) are never eased. With
        ``braking_onset`` too, and no proper response under way, the eased bound is also at most
        :meth:`braking_onset_bound`: the command from which braking at J still keeps the RSS
        distance, so that the onset starts early enough for the proper response's step to
        ``-b_min`` not to be needed (it still acts at once when it is).

        :param acceleration: the command after the actuator's limits [m/s^2].
        :param previous: the command applied at the previous control step [m/s^2] (``None``: no
            rate limit on this step, e.g. the episode's first).

        Sets :attr:`guard_active` (and counts :attr:`guard_interventions`) when it lowers the command.
        """
        self.guard_active = False
        if self.settings.guard is None:
            return acceleration
        idm, rest = self.guard_bounds()
        limit = self.settings.guard_jerk_limit
        if limit is not None and previous is not None:
            floor = previous - limit / self.settings.policy_frequency
            idm = max(idm, floor)
            if self.settings.braking_onset and not self.proper_response:
                candidate = min(acceleration, idm, rest)
                if candidate > floor:
                    idm = min(idm, self.braking_onset_bound(candidate, floor, limit))
        bound = min(idm, rest)
        if acceleration > bound:
            self.guard_active = True
            self.guard_interventions += 1
            return bound
        return acceleration

    def braking_onset_bound(self, high: float, low: float, rate: float) -> float:
        """The largest command [m/s^2] in ``[low, high]`` from which the ego, lowering it at
        ``rate``, keeps the RSS longitudinal distance (and :data:`BRAKING_ONSET_MARGIN` beyond it)
        to the nearest claimer ahead that holds it back in each lane the guard watches
        (:attr:`guarded_fronts` of the last :meth:`guard_bounds`), each predicted keeping its
        present deceleration (:func:`~highway_lc_hrl.safety.rss.braking_onset_bound`); ``low``
        where no command does.

        With ``braking_onset`` (:meth:`command`) the guard thus starts easing into its braking
        before the RSS proper response would step the command to ``-b_min`` at once. Needs ``rss``
        (``high`` without it).

        :param high: the command that would be applied without it [m/s^2].
        :param low: the lowest command the onset rate allows on this control step [m/s^2].
        :param rate: the onset rate [m/s^3] (``guard_jerk_limit``).
        """
        p = self.settings.rss
        if p is None:
            return high
        ego = self.ego_state
        step = 1.0 / self.settings.policy_frequency
        bound = high
        for front in self.guarded_fronts:
            gap = front.s - ego.s - 0.5 * (ego.length + front.length)
            a_front = commanded_acceleration(front.vehicle)
            bound = min(
                bound,
                rss.braking_onset_bound(
                    gap, ego.v_lon, front.v_lon, bound, low, rate, step, p, -a_front, BRAKING_ONSET_MARGIN
                ),
            )
        return bound

    # ------------------------------------------------------------------ reporting
    def crash_time(self, vehicle: Any) -> float | None:
        """The first time [s] ``vehicle`` was seen crashed, or None."""
        return self.crash_times.get(id(vehicle))

    def claim_times(self, vehicle: Any) -> dict[int, float]:
        """Lane number -> time [s] since which ``vehicle`` claims that lane (a copy)."""
        return dict(self.claims.get(id(vehicle), {}))
