"""The lane-change executor: the decisions, the chosen gap and the phases, over the safety rules.

One object per episode, on a road and an ego built by anyone (an env, a test with a hand-built
road). It sees every vehicle that can enter the ego's corridor (:mod:`highway_lc_hrl.safety.corridor`)
and applies the safety rules of :mod:`highway_lc_hrl.safety.rules` (:class:`SafetyRules`, which it
extends) each control step; the env only feeds it decisions and accelerations and reads its state.

Phases (:class:`Phase`): ``following`` (car following in the ego lane), ``adjusting`` (a
decision named a gap: the ego adjusts to it and waits for it to be safe), ``executing`` (the
quintic lane change runs), ``aborting`` (returning to the lane of origin), ``completed``.

Decisions (:data:`DECISION_SPACES`, config ``decision_space``):

- ``paper``: eq. (2)'s a_I, 0 "not now" or 1 "now"; "now" means the gap beside the ego, found
  again every step;
- ``gaps`` (the default): 0 keeps the lane, 1, 2, 3 name a candidate gap of the target lane
  (:data:`~highway_lc_hrl.safety.gaps.CANDIDATES`: behind, beside, ahead;
  :mod:`highway_lc_hrl.safety.gaps`). The gap is resolved when the decision names it and then
  held by its two vehicles (``chosen_gap``) until it is resolved again; the lane change starts
  only with the ego inside the chosen gap. When a named gap is resolved again is
  ``gap_selection`` (:data:`GAP_SELECTIONS`):

  - ``every_decision`` (the default; what the shipped bundles were trained with): at every
    decision time and whenever the decision changes, so that repeating "behind" moves back to the
    next gap behind each time. A named candidate that does not exist (no vehicle behind the ego:
    no gap behind) keeps the lane on the control step it is resolved; the held steps after it
    adjust to the gap beside.
  - ``held``: only when the decision changes, or while no gap is held, so that "the gap behind"
    stays the same gap while the ego drops back into it; a named candidate that does not exist
    keeps the lane for as long as it is named and does not exist. Decision layers retrained
    with it corner more gently but complete fewer lane changes in dense traffic, so it is not the
    default (``docs/paper-mapping.md``, "Held gaps and the lateral envelope").

In both, a decision 0 withdraws a running lane change only with ``withdraw_on_decision`` (the
paper's reading, off by default): otherwise only the safety rules below abort.
"""

from __future__ import annotations

from typing import Any

from highway_env.road.road import LaneIndex, Road

from highway_lc_hrl.safety.gaps import CANDIDATES, Gap, candidate_gaps, find_gap
from highway_lc_hrl.safety.rss import longitudinal_gap, longitudinal_safe_distance
from highway_lc_hrl.safety.rules import SafetyRules
from highway_lc_hrl.safety.settings import (
    ALIGNMENT_GAINS,
    DECISION_SPACES,
    ENVELOPE_JERK,
    GAP_SELECTIONS,
    PHASES,
    PULL_OUT_CREEP_ACCELERATION,
    PULL_OUT_CREEP_SPEED,
    PULL_OUT_SPEED_GAIN,
    SPEED_MATCH_TIME,
    ExecutorSettings,
    GuardParameters,
    Phase,
)
from highway_lc_hrl.vehicle.ego import LaneChangeState

#: Re-exported: the settings and phases of :mod:`highway_lc_hrl.safety.settings`, where they were before.
__all__ = [
    "DECISION_SPACES",
    "ENVELOPE_JERK",
    "GAP_SELECTIONS",
    "PHASES",
    "ExecutorSettings",
    "GuardParameters",
    "LaneChangeExecutor",
    "Phase",
    "SafetyRules",
]


class LaneChangeExecutor(SafetyRules):
    """Runs one ego's lane change from ``origin`` to ``target`` (see the module docstring).

    Call :meth:`refresh` after every simulation advance (the env does it after each control step),
    :meth:`apply_decision` with the decision layer's output, :meth:`command` with the acceleration
    command (it returns the guarded one), then :meth:`update` to move the phase.

    :param road: the road.
    :param ego: a vehicle with :class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo`'s manoeuvre API
        (``start_lane_change``, ``abort_lane_change``, ``lane_change_state``, ``reference``,
        ``planned_lane_change_duration``, ``longitudinal_speed``, ``min_lane_change_speed``, ``time``;
        with ``pull_out_gap`` also ``start_lane_change``'s ``path_length``, ``path_fixed``,
        ``fixed_path_speed`` and ``timing``).
    :param origin: the ego's lane of origin.
    :param target: the target lane.
    :param settings: the rules' parameters.
    :param initial_phase: ``following`` or ``adjusting``.
    """

    def __init__(
        self,
        road: Road,
        ego: Any,
        origin: LaneIndex,
        target: LaneIndex,
        settings: ExecutorSettings | None = None,
        initial_phase: str = Phase.FOLLOWING,
    ) -> None:
        phase = Phase(initial_phase)
        if phase not in (Phase.FOLLOWING, Phase.ADJUSTING):
            raise ValueError(f"initial_phase must be 'following' or 'adjusting', got {initial_phase!r}")
        self._candidates: dict[str, Gap | None] | None = None
        super().__init__(road, ego, origin, target, settings, phase)
        #: The number of decisions of the decision space (2 for ``paper``, 4 for ``gaps``).
        self.decision_count = DECISION_SPACES[self.settings.decision_space]
        #: The last decision (an adjusting start counts as "the gap beside").
        self.decision = 0 if phase == Phase.FOLLOWING else self._beside_decision
        #: The candidate the last decision named (``gaps``), or ``None``.
        self.gap_choice: str | None = None
        #: The (rear, front) vehicles of the chosen gap (``gaps``), or ``None``.
        self._gap_bounds: tuple[Any, Any] | None = None
        self.lane_change_started = False
        self.lane_change_completed = False
        #: Whether the lane change completed during the last :meth:`update`.
        self.completed_now = False
        self.lane_change_aborts = 0
        self.abort_reasons: list[str] = []
        self.lane_change_start_step: int | None = None
        self.lane_change_end_step: int | None = None
        if phase == Phase.ADJUSTING and self.settings.decision_space == "gaps":
            self.select_gap("beside")

    def refresh(self, time: float) -> None:
        """Track every vehicle again (see :meth:`SafetyRules.refresh`) and forget the candidate gaps.

        :param time: the episode time [s].
        """
        super().refresh(time)
        self._candidates = None  # computed on demand, per refresh

    # ------------------------------------------------------------------ gaps
    @property
    def _beside_decision(self) -> int:
        """The decision that names the gap beside the ego (1 in ``paper``: "now")."""
        return 1 if self.settings.decision_space == "paper" else 1 + CANDIDATES.index("beside")

    def candidates(self) -> dict[str, Gap | None]:
        """The candidate gaps of the target lane now (:func:`~highway_lc_hrl.safety.gaps.candidate_gaps`),
        computed once per :meth:`refresh` (a copy of the dict: the gaps themselves are frozen)."""
        if self._candidates is None:
            self._candidates = candidate_gaps(
                self.tracked, self.target_number, self.ego_state.s, self.settings.perception_distance
            )
        return dict(self._candidates)

    def beside_gap(self) -> Gap:
        """The gap of the target lane that contains the ego now (it always exists: an empty lane is
        one open gap)."""
        return self.candidates()["beside"] or Gap(self.target_number, None, None)

    def select_gap(self, candidate: str) -> bool:
        """Choose a candidate gap of the target lane now and hold it by its vehicles (``gaps``).

        :param candidate: one of :data:`~highway_lc_hrl.safety.gaps.CANDIDATES`.
        :return: whether it exists (else nothing is chosen and the lane is kept).
        :raises ValueError: for an unknown candidate.
        """
        if candidate not in CANDIDATES:
            raise ValueError(f"candidate must be one of {CANDIDATES}, got {candidate!r}")
        gap = self.candidates()[candidate]
        if gap is None:
            self.gap_choice, self._gap_bounds = None, None
            return False
        self.gap_choice = candidate
        self.decision = 1 + CANDIDATES.index(candidate)
        self._gap_bounds = (
            None if gap.rear is None else gap.rear.vehicle,
            None if gap.front is None else gap.front.vehicle,
        )
        return True

    def chosen_gap(self) -> Gap:
        """The gap the ego adjusts to: the chosen one (``gaps``, held by its vehicles), else the gap
        beside the ego now."""
        s = self.ego_state.s
        if self._gap_bounds is not None:
            rear, front = self._gap_bounds
            return find_gap(
                self.tracked, self.target_number, rear, front, s, self.settings.perception_distance
            )
        return self.beside_gap()

    def observed_gap(self) -> Gap:
        """The target gap of eq. (1)'s ``dx_target``, ``dx_follow``, ``dv_target``: the chosen gap
        while adjusting, else the gap beside the ego (the vehicles the safety rules watch)."""
        if self.phase == Phase.ADJUSTING:
            return self.chosen_gap()
        return self.beside_gap()

    def in_chosen_gap(self) -> bool:
        """Whether the ego is inside the chosen gap (always, in ``paper``)."""
        return self._gap_bounds is None or self.chosen_gap().contains(self.ego_state.s)

    def speed_match_floor(self) -> float | None:
        """Lower bound [m/s^2] on the commanded acceleration that brings the ego up to its gap's
        speed (config ``gap_speed_match``), or ``None`` when none applies.

        While adjusting inside the chosen gap, an ego slower than the gap's rear car cannot pass the
        RSS start rule against it: once the ego is far enough behind the gap's front car (the start
        rule's front half, :meth:`~highway_lc_hrl.safety.rules.SafetyRules.front_is_clear`, holds),
        the bound is ``min(gap_speed_match, (v_g - v) / SPEED_MATCH_TIME)`` with ``v_g`` the slower
        of the rear and the front car. No bound without a rear car, or while the ego must still drop
        back from the front one (the module does that by braking, which a bound would undo). It acts
        before the actuator's rate limit and the guard, so the jerk limit and every guard bound
        still hold.
        """
        limit = self.settings.gap_speed_match
        if limit is None or self.phase != Phase.ADJUSTING:
            return None
        gap = self.chosen_gap()  # in_chosen_gap's test, without resolving the gap a second time
        if self._gap_bounds is not None and not gap.contains(self.ego_state.s):
            return None
        rear, front = self._perceived(gap.rear), self._perceived(gap.front)
        if rear is None:
            return None
        reference = rear.v_lon if front is None else min(rear.v_lon, front.v_lon)
        deficit = reference - self.ego_state.v_lon
        if deficit <= 0.0 or (front is not None and not self.front_is_clear(front)):
            return None
        return min(limit, deficit / SPEED_MATCH_TIME)

    def command_floor(self) -> float | None:
        """Lower bound [m/s^2] the executor puts on the command before the rate limit and the guard
        (the env applies it to the module's command): the larger of :meth:`speed_match_floor` and
        :meth:`pull_out_floor`, or ``None`` when neither applies."""
        floors = [f for f in (self.speed_match_floor(), self.pull_out_floor()) if f is not None]
        return max(floors) if floors else None

    def pull_out_floor(self) -> float | None:
        """Lower bound [m/s^2] on the commanded acceleration while the lane change pulls out past a
        stopped car (``pull_out_gap``: executing on the path fixed in x of
        :meth:`~highway_lc_hrl.safety.rules.SafetyRules.pull_out_path_length`), or ``None``.

        Below :data:`~highway_lc_hrl.safety.settings.PULL_OUT_CREEP_SPEED` it is
        ``min(PULL_OUT_CREEP_ACCELERATION, PULL_OUT_SPEED_GAIN (PULL_OUT_CREEP_SPEED - v))``: the
        ego moves on along its path at walking pace even when its module brakes for the car in
        front, since at rest it does not move sideways and its side never clears the car, nor
        reaches the target lane once clear of it (traced with ``td3`` and ``gap-acceptance``,
        ``docs/paper-mapping.md``, "Stopped cars"). It acts before the rate limit and the guard, so
        the pull-out bound still stops the ego ``g`` behind the car, and the guard's other bounds
        and RSS still act.
        """
        if self.phase != Phase.EXECUTING or not getattr(self.ego, "path_fixed", False):
            return None
        v = self.ego_state.v_lon
        if v >= PULL_OUT_CREEP_SPEED:
            return None
        return min(PULL_OUT_CREEP_ACCELERATION, PULL_OUT_SPEED_GAIN * (PULL_OUT_CREEP_SPEED - v))

    def alignment_command(self) -> float | None:
        """The command [m/s^2] that aligns the ego in its chosen gap (config ``gap_alignment``), or
        ``None`` when none applies.

        While adjusting inside the chosen gap (``gaps``), with the start rule's T-rear and T-front
        perceived (:meth:`gap_fit`), the start rule asks for a clearance behind the ego of
        ``req_r = d_0 + tau_g v_r`` and ahead of ``req_f = d_0 + tau_g v`` (with ``rss``, at least
        the RSS longitudinal distance of each pair). When the gap is long enough for both at once
        (``c_r + c_f >= req_r + req_f``, the bumper-to-bumper clearances ``c``), the command is the
        alignment law
        ``K_P e + K_V ((v_r + v_f) / 2 - v)`` bounded to ``+-gap_alignment``, with
        ``e = ((c_f - req_f) - (c_r - req_r)) / 2`` the distance [m] to the position where the two
        margins are equal (:data:`~highway_lc_hrl.safety.settings.ALIGNMENT_GAINS`). The rate limit
        and the guard still act on it. No command outside the gap, without both cars, or in a gap
        too short at these speeds: the module's command stands.
        """
        limit = self.settings.gap_alignment
        if limit is None:
            return None
        fit = self.gap_fit()
        if fit is None:
            return None
        error, v_gap = fit
        k_p, k_v = ALIGNMENT_GAINS
        command = k_p * error + k_v * (v_gap - self.ego_state.v_lon)
        return max(-limit, min(limit, command))

    def gap_fit(self) -> tuple[float, float] | None:
        """``(e, v_gap)`` when the ego is adjusting inside its chosen gap, the start rule's T-rear
        and T-front (the nearest claimers of the target lane behind and ahead of the ego, a car
        that has cut into the gap included) are both perceived, and the space between them is long
        enough for the rule's two clearances at once (see :meth:`alignment_command`): ``e`` [m] how
        far ahead the position of equal margins is, ``v_gap`` [m/s] the mean speed of the two
        cars; else ``None``."""
        if self.phase != Phase.ADJUSTING or self._gap_bounds is None:
            return None
        ego = self.ego_state
        if not self.chosen_gap().contains(ego.s):
            return None
        front, rear = (self._perceived(v) for v in self.neighbours(self.target))
        if rear is None or front is None:
            return None
        c_rear = longitudinal_gap(rear.s, rear.length, ego.s, ego.length)
        c_front = longitudinal_gap(ego.s, ego.length, front.s, front.length)
        req_rear = self.start_clearance(rear.v_lon)
        req_front = self.start_clearance(ego.v_lon)
        p = self.settings.rss
        if p is not None:
            req_rear = max(req_rear, longitudinal_safe_distance(rear.v_lon, ego.v_lon, p))
            req_front = max(req_front, longitudinal_safe_distance(ego.v_lon, front.v_lon, p))
        if c_rear + c_front < req_rear + req_front:
            return None
        return 0.5 * ((c_front - req_front) - (c_rear - req_rear)), 0.5 * (rear.v_lon + front.v_lon)

    # ------------------------------------------------------------------ the control step
    def apply_decision(self, decision: int, new: bool = True) -> None:
        """Move the phase with the decision layer's output (see the module docstring).

        A decision other than 0 moves ``following`` to ``adjusting``; 0 moves ``adjusting`` to
        ``following`` and, with ``withdraw_on_decision``, ``executing`` to ``aborting`` while the
        ego's centre is still in its lane of origin (once across the lane line the manoeuvre is
        committed). An abort that settles returns to ``adjusting`` if the decision is not 0 then,
        else to ``following``. In ``gaps`` a decision naming a gap chooses it again when it differs
        from the last one or while no gap is held (``gap_selection`` ``held``), or also when ``new``
        (a decision time; ``every_decision``); in between the chosen gap is held. With
        ``gap_commitment``, a decision naming a gap changes nothing while :meth:`gap_fit` holds (the
        ego is inside a chosen gap long enough for the start rule); a 0 still leaves it.

        :param decision: an integer in ``[0, decision_count)``.
        :param new: whether this is a new decision (the decision layer was asked at this step).
        :raises ValueError: for a decision outside the decision space.
        """
        decision = int(decision)
        if not 0 <= decision < self.decision_count:
            raise ValueError(
                f"decision must be in [0, {self.decision_count}) for decision_space "
                f"{self.settings.decision_space!r}, got {decision}"
            )
        changed = decision != self.decision
        if decision != 0 and self.settings.gap_commitment and self.gap_fit() is not None:
            return  # committed to the gap it is in: another named gap does not move it (gap_commitment)
        self.decision = decision
        if decision != 0 and self.settings.decision_space == "gaps":
            if self.settings.gap_selection == "held":
                if changed or self._gap_bounds is None:
                    self.select_gap(CANDIDATES[decision - 1])
                if self._gap_bounds is None:
                    decision = 0  # no such gap: keep the lane while it is named and does not exist
            elif (new or changed) and not self.select_gap(CANDIDATES[decision - 1]):
                decision = 0  # every_decision: keeps the lane on this control step only
        elif decision == 0:
            self.gap_choice, self._gap_bounds = None, None
        if decision != 0 and self.phase == Phase.FOLLOWING:
            self.phase = Phase.ADJUSTING
        elif decision == 0 and self.phase == Phase.ADJUSTING:
            self.phase = Phase.FOLLOWING
        elif (
            decision == 0
            and self.settings.withdraw_on_decision
            and self.phase == Phase.EXECUTING
            and self.can_plan()
            and not self.crossed_into_target_lane()
        ):
            self._abort("withdrawn")

    def _abort(self, reason: str, emergency: bool = False) -> None:
        if emergency:
            self.ego.abort_lane_change(emergency=True)
        else:
            self.ego.abort_lane_change()
        self.phase = Phase.ABORTING
        self.lane_change_aborts += 1
        self.abort_reasons.append(reason)

    def update(self, control_step: int) -> None:
        """Move the phase after a control step (start, complete, abort, or the proper response).

        :param control_step: the number of control steps done in the episode.
        """
        ego = self.ego
        self.completed_now = False
        if self.proper_response:
            self.proper_responses += 1
        self.proper_response = False
        if ego.crashed:
            return
        state = ego.lane_change_state
        if self.phase == Phase.ADJUSTING and self.can_plan() and self.in_chosen_gap() and self.gap_is_safe():
            length = self.pull_out_path_length()
            if length is None:
                ego.start_lane_change(self.target)
            else:  # the start rule admitted it: the path clears the stopped car ahead (pull_out_gap)
                ego.start_lane_change(self.target, path_length=length)
            self.phase = Phase.EXECUTING
            if not self.lane_change_started:
                self.lane_change_start_step = control_step
            self.lane_change_started = True
        elif self.phase == Phase.EXECUTING:
            if state == LaneChangeState.COMPLETED:
                self.phase = Phase.COMPLETED
                self.lane_change_completed = True
                self.completed_now = True
                self.lane_change_end_step = control_step
                self.leader_lane = self.target
            elif self.settings.abort_unsafe_lane_change:
                self._respond()
        elif self.phase == Phase.ABORTING:
            if state == LaneChangeState.ABORTED:
                keeps = self.decision == 0 or (
                    self.settings.decision_space == "gaps" and self._gap_bounds is None
                )
                self.phase = Phase.FOLLOWING if keeps else Phase.ADJUSTING
            elif self.settings.rss is not None and not self.return_is_safe():
                self.proper_response = True

    def _respond(self) -> None:
        """While executing: abort an unsafe continuation if returning is safe, else brake.

        A vehicle entering the target lane within the RSS distance aborts at any time (reason
        ``cut-in``); the paper-side rule (:meth:`gap_became_unsafe`) before the lane line (reason
        ``unsafe gap``). Without ``rss`` the return is not checked.
        """
        if self.settings.rss is not None and self.intruders(self.target_number):
            reason = "cut-in"
        elif self.gap_became_unsafe():
            reason = "unsafe gap"
        else:
            return
        if self.can_plan() and (self.settings.rss is None or self.return_is_safe()):
            self._abort(reason, emergency=reason == "cut-in")
        else:
            self.proper_response = True
