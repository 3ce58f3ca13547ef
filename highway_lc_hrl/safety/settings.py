"""What the lane-change executor reads of an env config, and its vocabulary.

:class:`Phase` (the phases of one lane change), :data:`DECISION_SPACES`, :data:`GAP_SELECTIONS`,
:class:`GuardParameters` (the guard's IDM bound) and :class:`ExecutorSettings` (every setting of
:class:`~highway_lc_hrl.safety.executor.LaneChangeExecutor`, built from a validated env config
by :meth:`ExecutorSettings.from_config`). What each setting does is documented with the executor.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from highway_lc_hrl.safety import rss
from highway_lc_hrl.safety.gaps import CANDIDATES


class Phase(StrEnum):
    """Lane-change phase of an episode (described in :mod:`highway_lc_hrl.safety.executor`)."""

    FOLLOWING = "following"
    ADJUSTING = "adjusting"
    EXECUTING = "executing"
    ABORTING = "aborting"
    COMPLETED = "completed"


PHASES: tuple[str, ...] = tuple(p.value for p in Phase)

#: Decision spaces: their number of decisions (described in :mod:`highway_lc_hrl.safety.executor`).
DECISION_SPACES: dict[str, int] = {"paper": 2, "gaps": 1 + len(CANDIDATES)}
#: When a decision naming a gap resolves it again (config ``gap_selection``; see
#: :mod:`highway_lc_hrl.safety.executor`).
GAP_SELECTIONS: tuple[str, ...] = ("held", "every_decision")
#: Jerk [m/s^3] at which the lateral envelope lets the ego ease off before its speed bound (ISO
#: 15622's ACC bound, as ``jerk_limit``'s default).
ENVELOPE_JERK = 2.5
#: Distance [m] beyond the RSS longitudinal distance that the guard's braking onset (config
#: ``guard_braking_onset``) keeps: a plan that ends exactly at RSS's distance rides it, and a
#: control step's rounding then trips the proper response it was to make unneeded (traced,
#: ``docs/paper-mapping.md``, "A braking onset that keeps the RSS distance").
BRAKING_ONSET_MARGIN = 1.0
#: Speed [m/s] below which a vehicle ahead counts as stopped for ``stationary_queue_gap``.
QUEUE_STOPPED_SPEED = 1.0
#: Ego speed [m/s] below which the ``stationary_queue_gap`` bound lets go (the modules and the IDM
#: bound take the ego the rest of the way, so that it can still pull up to a queue or set off).
QUEUE_RELEASE_SPEED = 5.0
#: Gain [1/s] of the ``queue_creep_speed`` bound: it brakes (or lets the ego accelerate) this times
#: the speed [m/s] above (below) the creep speed.
QUEUE_CREEP_GAIN = 1.0

#: Gain [1/s] of :meth:`~highway_lc_hrl.safety.rules.SafetyRules.pull_out_bound` below its
#: stopping envelope: the bound is this times the speed [m/s] the ego may still gain.
PULL_OUT_SPEED_GAIN = 1.0
#: Lateral clearance [m] beyond the two half widths that a path pulling out past a stopped car
#: reaches before the car (``SafetyRules.pull_out_path_length``): more than the RSS lateral safe
#: distance of an ego moving away from a stopped car (``mu`` = 0.2 m), so that the guard lets go
#: of the car (``passed_beside``) before the ego reaches it.
PULL_OUT_LATERAL_MARGIN = 0.5
#: On a path pulling out past a stopped car, the command is at least ``min(PULL_OUT_CREEP_ACCELERATION,
#: PULL_OUT_SPEED_GAIN (PULL_OUT_CREEP_SPEED - v))`` [m/s^2] below ``PULL_OUT_CREEP_SPEED`` [m/s]
#: (``LaneChangeExecutor.pull_out_floor``): a module that brakes for the car in front does not stop
#: the ego before its side is clear of it.
PULL_OUT_CREEP_SPEED = 2.0
PULL_OUT_CREEP_ACCELERATION = 0.5
#: Time [s] in which ``gap_speed_match`` would close the ego's speed deficit to its gap.
SPEED_MATCH_TIME = 2.0
#: Gains of ``gap_alignment``'s law ``a = K_P e + K_V (v_gap - v)``: position [1/s^2] and speed [1/s]
#: (critically damped: natural frequency 0.5 rad/s, damping ratio 1).
ALIGNMENT_GAINS = (0.25, 1.0)


@dataclass(frozen=True, slots=True)
class GuardParameters:
    """The IDM bound of the guard (config ``safety_guard``).

    :param time_headway: desired time headway T [s].
    :param minimum_gap: jam distance s_0, bumper to bumper [m].
    :param comfort_deceleration: comfortable deceleration b [m/s^2].
    :param emergency_deceleration: the automatic emergency brake [m/s^2]: the guard commands
        ``-emergency_deceleration`` (beyond the action box) while braking at the proper response's
        ``b_min`` would not avoid a vehicle ahead that keeps its present deceleration.
    """

    time_headway: float = 1.0
    minimum_gap: float = 2.0
    comfort_deceleration: float = 3.0
    emergency_deceleration: float = 8.0


@dataclass(frozen=True, slots=True)
class ExecutorSettings:
    """What the executor reads of an env config.

    :param minimum_distance: d_0 of eq. (5) [m].
    :param lane_change_time_gap: tau_g of the start rule [s].
    :param abort_unsafe_lane_change: whether unsafe manoeuvres are aborted.
    :param acceleration_range: (min, max) commanded acceleration [m/s^2].
    :param perception_distance: vehicles farther than this [m] impose nothing on the start rule.
    :param guard: the IDM guard, or ``None`` for no longitudinal guard at all (neither the IDM
        bound nor the RSS proper response; the RSS start and abort rules still apply).
    :param rss: the RSS parameters, or ``None`` for the paper's rules only.
    :param prediction_horizon: H of the corridor prediction [s].
    :param policy_frequency: control steps per second [Hz].
    :param far_lane_caution: with ``rss``, the start also needs every vehicle of the lane beyond
        the target lane at the RSS longitudinal distance (it could merge into the target lane at the
        same time as the ego).
    :param decision_space: ``paper`` or ``gaps`` (:data:`DECISION_SPACES`).
    :param withdraw_on_decision: a decision 0 withdraws a lane change that runs (before the lane
        line), as the paper's decision layer could; else only the safety rules abort.
    :param gap_selection: when a decision naming a gap resolves it again (:data:`GAP_SELECTIONS`).
    :param lateral_acceleration_limit: the lateral acceleration [m/s^2] the guard keeps a running
        manoeuvre within by bounding the speed (:func:`~highway_lc_hrl.control.quintic.path_speed_limit`),
        or ``None`` for no such bound.
    :param stationary_queue_gap: while no manoeuvre runs, the bumper gap [m] at which the guard
        brings the ego to rest behind a stopped vehicle ahead in its lane (room to pull out and
        speed up into the target lane), braking evenly from afar; ``None`` for no such bound.
    :param queue_creep_speed: with ``stationary_queue_gap``, the bound brakes evenly to this speed
        [m/s] at the queue gap instead of to rest, and holds it inside the gap, continuous in the
        speed and the gap (:meth:`~highway_lc_hrl.safety.rules.SafetyRules.queue_bound`); ``None``:
        to rest, let go below :data:`QUEUE_RELEASE_SPEED` and at the box's floor inside the gap.
    :param gap_speed_match: while adjusting inside the chosen gap, slower than its rear car and
        clear of its front car, the executor raises the command to at least
        ``min(gap_speed_match, deficit / SPEED_MATCH_TIME)`` [m/s^2] (the guard still caps it;
        :meth:`~highway_lc_hrl.safety.executor.LaneChangeExecutor.speed_match_floor`); ``None``: off.
    :param gap_alignment: while adjusting inside the chosen gap, when the gap is long enough for
        both of the start rule's clearances at once, the executor replaces the command by the
        alignment law towards the position where both hold, bounded to +-``gap_alignment``
        [m/s^2] (:meth:`~highway_lc_hrl.safety.executor.LaneChangeExecutor.alignment_command`);
        ``None``: off.
    :param gap_commitment: while the ego adjusts inside a chosen gap that :meth:`gap_fit
        <highway_lc_hrl.safety.executor.LaneChangeExecutor.gap_fit>` finds long enough, a decision
        naming a gap keeps that gap (a decision to keep the lane still leaves it).
    :param pull_out_gap: while a lane change executes, towards a stopped claimer (slower than
        :data:`QUEUE_STOPPED_SPEED`) ahead in the lane the ego is leaving, the guard's IDM bound is
        replaced by the speed envelope that stops the ego this bumper gap [m] behind it
        (:meth:`~highway_lc_hrl.safety.rules.SafetyRules.pull_out_bound`), so that the ego keeps
        moving, and steering out, instead of being held at IDM's comfortable gap; and a lane change
        started behind such a car follows the path fixed in x that is clear of it this gap before
        it (:meth:`~highway_lc_hrl.safety.rules.SafetyRules.pull_out_path_length`, the start rule's
        ``stopped-car`` refusal, the creep floor
        :meth:`~highway_lc_hrl.safety.executor.LaneChangeExecutor.pull_out_floor`); ``None``: off
        (the env config's default is 1.0).
    :param guard_jerk_limit: the rate [m/s^3] at which the guard's IDM bound may lower the applied
        command below the previous one; its other bounds (lateral envelope, queue bound, RSS proper
        response, emergency brake) still act at once. ``None``: at once.
    :param braking_onset: with ``guard_jerk_limit`` and ``rss``, the guard's eased bound is also
        at most the command from which braking at ``guard_jerk_limit`` keeps the RSS longitudinal
        distance to the car ahead (:meth:`~highway_lc_hrl.safety.rules.SafetyRules.braking_onset_bound`);
        False: the RSS proper response alone, at once, once that distance is crossed.
    :param start_braking_jerk: the start rule predicts the ego's travel, in the T-rear's clearance,
        with its applied command, while braking, rising back to 0 at this rate [m/s^3] (the env's
        ``jerk_limit``, the fastest the actuator lets go of a brake;
        :meth:`~highway_lc_hrl.safety.rules.SafetyRules.ego_travel`); ``None``: at constant speed
        (the paper's prediction).
    """

    minimum_distance: float = 5.0
    lane_change_time_gap: float = 0.5
    abort_unsafe_lane_change: bool = True
    acceleration_range: tuple[float, float] = (-5.0, 5.0)
    perception_distance: float = 300.0
    guard: GuardParameters | None = field(default_factory=GuardParameters)
    rss: rss.RSSParameters | None = field(default_factory=rss.RSSParameters)
    prediction_horizon: float = 2.0
    policy_frequency: float = 10.0
    far_lane_caution: bool = True
    decision_space: str = "gaps"
    withdraw_on_decision: bool = False
    gap_selection: str = "every_decision"
    lateral_acceleration_limit: float | None = None
    stationary_queue_gap: float | None = None
    queue_creep_speed: float | None = None
    guard_jerk_limit: float | None = None
    braking_onset: bool = False
    gap_speed_match: float | None = None
    gap_alignment: float | None = None
    gap_commitment: bool = False
    pull_out_gap: float | None = None
    start_braking_jerk: float | None = None

    def __post_init__(self) -> None:
        if self.decision_space not in DECISION_SPACES:
            raise ValueError(
                f"decision_space must be one of {tuple(DECISION_SPACES)}, got {self.decision_space!r}"
            )
        if self.gap_selection not in GAP_SELECTIONS:
            raise ValueError(f"gap_selection must be one of {GAP_SELECTIONS}, got {self.gap_selection!r}")
        for name, unit in (
            ("lateral_acceleration_limit", "m/s^2"),
            ("stationary_queue_gap", "m"),
            ("queue_creep_speed", "m/s"),
            ("pull_out_gap", "m"),
            ("guard_jerk_limit", "m/s^3"),
            ("gap_speed_match", "m/s^2"),
            ("gap_alignment", "m/s^2"),
            ("start_braking_jerk", "m/s^3"),
        ):
            value = getattr(self, name)
            valid = isinstance(value, int | float) and math.isfinite(value) and value > 0
            if value is not None and not valid:
                raise ValueError(f"{name} must be > 0 {unit} or None, got {value!r}")

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> ExecutorSettings:
        """The settings of a validated env config."""
        guard = config["safety_guard"]
        rss_config = config["rss"]
        low, high = config["acceleration_range"]
        return cls(
            minimum_distance=float(config["minimum_distance"]),
            lane_change_time_gap=float(config["lane_change_time_gap"]),
            abort_unsafe_lane_change=bool(config["abort_unsafe_lane_change"]),
            acceleration_range=(float(low), float(high)),
            perception_distance=float(config["observation"]["perception_distance"]),
            guard=None if guard is None else GuardParameters(**{k: float(v) for k, v in guard.items()}),
            rss=None if rss_config is None else rss.RSSParameters.from_config(rss_config),
            prediction_horizon=float(config["prediction_horizon"]),
            policy_frequency=float(config["policy_frequency"]),
            far_lane_caution=bool(config["far_lane_caution"]),
            decision_space=str(config["decision_space"]),
            withdraw_on_decision=bool(config["withdraw_on_decision"]),
            gap_selection=str(config["gap_selection"]),
            lateral_acceleration_limit=(
                None
                if config["lateral_acceleration_limit"] is None
                else float(config["lateral_acceleration_limit"])
            ),
            stationary_queue_gap=(
                None if config["stationary_queue_gap"] is None else float(config["stationary_queue_gap"])
            ),
            queue_creep_speed=(
                None if config["queue_creep_speed"] is None else float(config["queue_creep_speed"])
            ),
            guard_jerk_limit=(
                None if config["guard_jerk_limit"] is None else float(config["guard_jerk_limit"])
            ),
            braking_onset=bool(config["guard_braking_onset"]),
            gap_speed_match=(None if config["gap_speed_match"] is None else float(config["gap_speed_match"])),
            gap_alignment=(None if config["gap_alignment"] is None else float(config["gap_alignment"])),
            gap_commitment=bool(config["gap_commitment"]),
            pull_out_gap=(None if config["pull_out_gap"] is None else float(config["pull_out_gap"])),
            start_braking_jerk=(
                float(config["jerk_limit"])
                if config["start_braking_prediction"] and config["jerk_limit"] is not None
                else None
            ),
        )
