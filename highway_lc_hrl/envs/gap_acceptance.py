"""A rule-based ``lane-change-v0`` policy: classic critical-gap acceptance for *when* and *which gap*.

:class:`GapAcceptancePolicy` (the ``gap-acceptance`` agent of ``python -m evaluate``) decides
from the target gap's lead and lag gaps against their critical values (:func:`critical_lead_gap`,
:func:`critical_lag_gap`): in the paper's decision space decision 1 while the gap beside passes; in
``gaps`` the gap beside when it passes, else the nearest candidate gap long enough to pass
(:meth:`GapAcceptancePolicy.choose`). Its longitudinal laws are the default car-following IDM of
:mod:`highway_lc_hrl.envs.policies` and its own adjustment law towards the place in the chosen gap
where both critical gaps hold (:meth:`GapAcceptancePolicy.adjustment`); the env's executor (quintic
+ Pure Pursuit, the start and abort rules) does *how*. It reads the observation and the env's
public ``phase``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from highway_lc_hrl.envs.base import LaneChangeBaseEnv
from highway_lc_hrl.envs.policies import (
    IDM_COMFORT_DECELERATION,
    IDM_MAX_ACCELERATION,
    IDMFollowingPolicy,
)
from highway_lc_hrl.safety.gaps import CANDIDATES
from highway_lc_hrl.safety.settings import Phase

__all__ = ["GapAcceptancePolicy", "critical_gap", "critical_lag_gap", "critical_lead_gap"]

#: Gains of the rule's adjustment law (:meth:`GapAcceptancePolicy.adjustment`): k_p [1/s^2] on the
#: distance to the acceptable interval, k_v [1/s] on the speed difference to the gap (natural
#: frequency sqrt(k_p) = 0.55 rad/s, damping k_v / (2 sqrt(k_p)) = 0.82); chosen on development
#: seeds (docs/paper-mapping.md, "The gap-acceptance baseline's adjustment").
POSITION_GAIN = 0.3
SPEED_GAIN = 0.9


def critical_gap(
    v_rear: float, v_front: float, time_gap: float, min_gap: float, safe_deceleration: float
) -> float:
    """Critical gap [m] between a rear and a front vehicle:
    ``s0 + T v_rear + max(0, v_rear - v_front)^2 / (2 b)`` (the rear one must be able to brake to
    the front one's speed within the gap beyond ``s0 + T v_rear``).

    :param v_rear: speed of the rear vehicle [m/s].
    :param v_front: speed of the front vehicle [m/s].
    :param time_gap: T [s].
    :param min_gap: s0 [m].
    :param safe_deceleration: b [m/s^2], > 0.
    """
    closing = max(0.0, v_rear - v_front)
    return min_gap + time_gap * v_rear + closing * closing / (2.0 * safe_deceleration)


def critical_lead_gap(
    v_ego: float, v_lead: float, time_gap: float, min_gap: float, safe_deceleration: float
) -> float:
    """Critical lead gap [m]: :func:`critical_gap` with the ego behind the target lane's leader,
    ``s0 + T_lead v_ego + max(0, v_ego - v_lead)^2 / (2 b)``.

    :param v_ego: ego speed [m/s].
    :param v_lead: speed of the target lane's leader [m/s].
    :param time_gap: T_lead [s].
    :param min_gap: s0 [m].
    :param safe_deceleration: b [m/s^2], > 0.
    """
    return critical_gap(v_ego, v_lead, time_gap, min_gap, safe_deceleration)


def critical_lag_gap(
    v_ego: float, v_lag: float, time_gap: float, min_gap: float, safe_deceleration: float
) -> float:
    """Critical lag gap [m]: :func:`critical_gap` with the target lane's follower behind the ego,
    ``s0 + T_lag v_lag + max(0, v_lag - v_ego)^2 / (2 b)``.

    :param v_ego: ego speed [m/s].
    :param v_lag: speed of the target lane's follower [m/s].
    :param time_gap: T_lag [s].
    :param min_gap: s0 [m].
    :param safe_deceleration: b [m/s^2], > 0.
    """
    return critical_gap(v_lag, v_ego, time_gap, min_gap, safe_deceleration)


class GapAcceptancePolicy:
    """A critical-gap rule for *when*, rule-based longitudinal control, our executor for *how*.

    A ``lane-change-v0`` policy (callable ``observation -> {"decision", "acceleration"}``). Every
    control step it decodes the observation and accepts the target gap when both bumper-to-bumper
    gaps exceed their critical values (:func:`critical_lead_gap`, :func:`critical_lag_gap`):

    - lead gap ``dx_target - L >= s0 + T_lead v_ego + max(0, v_ego - v_lead)^2 / (2 b)``,
    - lag gap ``dx_follow - L >= s0 + T_lag v_lag + max(0, v_lag - v_ego)^2 / (2 b)``.

    The structure (separate lead and lag critical gaps, each growing with the speed at which the
    rear vehicle closes in) is that of the gap-acceptance models of Ahmed (1999, MIT PhD thesis) and
    Toledo, Koutsopoulos & Ben-Akiva (2003, Transp. Res. Rec. 1857); the braking term is Gipps'
    (1986, Transp. Res. B 20(5)) safe-deceleration argument; the parameters are chosen, not
    estimated: ``T_lead`` = 1.0 s, ``T_lag`` = 1.5 s, ``s0`` = 2 m (IDM's s0), ``b`` = 4 m/s^2
    (MOBIL's b_safe). An absent (or unperceived) vehicle leaves an infinite gap.

    Paper decision space: decision 1 while the gap beside is accepted, with :meth:`adjustment`
    driving; decision 0 otherwise, with :class:`IDMFollowingPolicy`. ``gaps``: the gap beside when
    accepted, else the nearest candidate long enough for both critical gaps (:meth:`choose`), with
    :meth:`adjustment` moving the ego to where they hold; 0 (keep the lane) when none is. Once the
    execution has started (``env.phase`` is ``executing``) the rule commits (the gap beside) and
    only the env's own abort rule can withdraw it.
    The env's start rule (``gap_is_safe``) still gates the start, as for every ``lane-change-v0``
    agent.

    The lag rule needs the follower's speed, which the paper's state (eq. (1)) lacks: the env must
    observe it (``config={"observation": {"observe_follower_speed": True}}``).

    :param env: the ``lane-change-v0`` env (possibly wrapped) whose observations it reads.
    :param lead_time_gap: T_lead [s].
    :param lag_time_gap: T_lag [s].
    :param min_gap: s0 [m].
    :param safe_deceleration: b [m/s^2], > 0.
    :param commit: hold decision 1 once the execution started.
    :param position_gain: k_p of :meth:`adjustment` [1/s^2], > 0.
    :param speed_gain: k_v of :meth:`adjustment` [1/s], > 0.
    :raises ValueError: if the env does not observe the follower's speed, or for bad parameters.
    """

    def __init__(
        self,
        env: Any,
        lead_time_gap: float = 1.0,
        lag_time_gap: float = 1.5,
        min_gap: float = 2.0,
        safe_deceleration: float = 4.0,
        commit: bool = True,
        position_gain: float = POSITION_GAIN,
        speed_gain: float = SPEED_GAIN,
    ) -> None:
        base = env.unwrapped
        if not isinstance(base, LaneChangeBaseEnv):
            raise ValueError(f"GapAcceptancePolicy needs a lane-change env, got {type(base).__name__}")
        if not base.config["observation"]["observe_follower_speed"]:
            raise ValueError(
                "GapAcceptancePolicy needs the target follower's speed: make the env with "
                "config={'observation': {'observe_follower_speed': True}}"
            )
        for name, value in (
            ("lead_time_gap", lead_time_gap),
            ("lag_time_gap", lag_time_gap),
            ("min_gap", min_gap),
        ):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        for name, value in (
            ("safe_deceleration", safe_deceleration),
            ("position_gain", position_gain),
            ("speed_gain", speed_gain),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        self.base: LaneChangeBaseEnv = base
        self.lead_time_gap = float(lead_time_gap)
        self.lag_time_gap = float(lag_time_gap)
        self.min_gap = float(min_gap)
        self.safe_deceleration = float(safe_deceleration)
        self.commit = bool(commit)
        self.position_gain = float(position_gain)
        self.speed_gain = float(speed_gain)
        self.following = IDMFollowingPolicy(base)

    def reset(self) -> None:
        """Nothing to forget between episodes (the rule is memoryless)."""

    def accepts(self, features: Mapping[str, float]) -> bool:
        """Whether the target gap of a decoded observation is acceptable.

        :param features: :meth:`LaneChangeObservation.decode` output (SI units), with ``dv_follow``.
        """
        length = float(self.base.vehicle.LENGTH)
        perception = float(self.base.config["observation"]["perception_distance"])
        v = features["v_ego"]
        if features["dx_target"] < perception:
            lead = critical_lead_gap(
                v, v + features["dv_target"], self.lead_time_gap, self.min_gap, self.safe_deceleration
            )
            if features["dx_target"] - length < lead:
                return False
        if features["dx_follow"] < perception:
            lag = critical_lag_gap(
                v, v - features["dv_follow"], self.lag_time_gap, self.min_gap, self.safe_deceleration
            )
            if features["dx_follow"] - length < lag:
                return False
        return True

    def acceptable_interval(self, features: Mapping[str, float]) -> tuple[float, float]:
        """Where the ego's centre may be, relative to where it is now [m] (ahead positive), for both
        critical gaps of the target gap (eq. (1)'s ``dx_target``, ``dx_follow``: the chosen gap while
        adjusting) to hold at the present speeds: ``(low, high)``, ``-inf`` without a perceived rear
        car, ``+inf`` without a perceived front car. The ego's own leader bounds ``high`` too (the
        lead gap to it): the ego cannot pass it.

        :param features: :meth:`LaneChangeObservation.decode` output (SI units), with ``dv_follow``.
        """
        length = float(self.base.vehicle.LENGTH)
        perception = float(self.base.config["observation"]["perception_distance"])
        v = features["v_ego"]
        low, high = -math.inf, math.inf
        if features["dx_follow"] < perception:
            lag = critical_lag_gap(
                v, v - features["dv_follow"], self.lag_time_gap, self.min_gap, self.safe_deceleration
            )
            low = length + lag - features["dx_follow"]
        for dx, dv in (("dx_target", "dv_target"), ("dx_leader", "dv_leader")):
            if features[dx] < perception:
                lead = critical_lead_gap(
                    v, v + features[dv], self.lead_time_gap, self.min_gap, self.safe_deceleration
                )
                high = min(high, features[dx] - length - lead)
        return low, high

    def adjustment(self, features: Mapping[str, float]) -> float:
        """The rule's adjustment law [m/s^2]: the car-following law (:meth:`IDMFollowingPolicy.follow`),
        held between two bounds that bring the ego into the acceptable interval of the target gap
        (:meth:`acceptable_interval`, ``[low, high]``) at the gap's speeds, within IDM's comfort.

        Each end of the interval acts as a virtual car, ``s0`` (the margin) inside it:

        - from the front car (speed ``v_f``), an upper bound ``a_f = k_p (high - s0) + k_v (v_f - v)``
          (an ACC towards a virtual leader at ``high - s0``);
        - from the rear car (speed ``v_r``), a lower bound ``a_r = k_p (low + s0) + k_v (v_r - v)``
          (ahead of it at its speed);
        - ``a = clip(a_IDM, a_r, a_f)``; the middle ``(a_r + a_f) / 2`` when ``a_r > a_f`` (the gap
          is too short for both); then ``clip(a, -b, a_max)`` and never above ``a_IDM`` (the ego's
          own leader), saturated at the action box.

        An absent (unperceived) car sets no bound: with neither, this is the car-following law, so
        an ego beside an open gap drives on instead of aiming at the middle of 300 m of "gap" (the
        old law, before 2026-12-25, read an absent rear car as one at the perception distance and
        an absent leader as one at the ego's speed, and could stop dead beside an empty lane:
        ``python -m evaluate.trace --agent gap-acceptance --scenario nominal --seed 3000033``).
        ``b``, ``a_max``: IDM's comfortable deceleration and maximum acceleration of the default
        policies (3 and 2 m/s^2); ``k_p``, ``k_v``: ``position_gain``, ``speed_gain``.

        :param features: :meth:`LaneChangeObservation.decode` output (SI units), with ``dv_follow``.
        """
        perception = float(self.base.config["observation"]["perception_distance"])
        low, high = self.acceptable_interval(features)
        margin = self.min_gap
        follow = self.following.follow(features)
        upper = math.inf
        if features["dx_target"] < perception:
            upper = self.position_gain * (high - margin) + self.speed_gain * features["dv_target"]
        lower = -math.inf
        if features["dx_follow"] < perception:
            lower = self.position_gain * (low + margin) - self.speed_gain * features["dv_follow"]
        a = 0.5 * (lower + upper) if lower > upper else min(max(follow, lower), upper)
        a = min(max(a, -IDM_COMFORT_DECELERATION), IDM_MAX_ACCELERATION)
        return self.following.saturate(min(a, follow))

    def accepts_candidate(self, features: Mapping[str, float], candidate: str) -> bool:
        """Whether a candidate gap could take the ego: its bumper-to-bumper length, less the ego's,
        holds both critical gaps at the ego's present speed; for the gap ahead, also
        :meth:`reachable_ahead`.

        :param features: :meth:`LaneChangeObservation.decode` output with the candidate features.
        :param candidate: ``behind``, ``beside`` or ``ahead``.
        """
        if features[f"{candidate}_exists"] < 0.5:
            return False
        length = float(self.base.vehicle.LENGTH)
        perception = float(self.base.config["observation"]["perception_distance"])
        v = features["v_ego"]
        dx_front, dx_rear = features[f"{candidate}_dx_front"], features[f"{candidate}_dx_rear"]
        room = dx_front + dx_rear - 2.0 * length  # front's rear bumper to rear's front bumper, less the ego
        need = 0.0
        if dx_front < perception:
            need += critical_lead_gap(
                v,
                v + features[f"{candidate}_dv_front"],
                self.lead_time_gap,
                self.min_gap,
                self.safe_deceleration,
            )
        if dx_rear < perception:
            need += critical_lag_gap(
                v,
                v - features[f"{candidate}_dv_rear"],
                self.lag_time_gap,
                self.min_gap,
                self.safe_deceleration,
            )
        if room < need:
            return False
        return candidate != "ahead" or self.reachable_ahead(features)

    def reachable_ahead(self, features: Mapping[str, float]) -> bool:
        """Whether the car-following law lets the ego reach the gap ahead: the place where its lag
        gap holds (its rear car's centre plus the ego's length plus :func:`critical_lag_gap`) lies
        behind the distance that law keeps to the ego's own leader in equilibrium (eq. (6)'s
        ``d_ego`` at the leader's speed, :meth:`IDMFollowingPolicy.desired_distance`), and its rear
        car is slower than the lane's ``speed_limit``. Always, without a perceived leader, for the
        distance.

        The old rule (before 2026-12-25) chose gaps ahead that the ego could not get to; it then
        followed its leader, adjusting to the unreachable gap, to the time limit (traced:
        ``python -m evaluate.trace --agent gap-acceptance --scenario nominal --seed 3000017``).

        :param features: :meth:`LaneChangeObservation.decode` output with the candidate features.
        """
        c = self.base.config
        length = float(self.base.vehicle.LENGTH)
        v = features["v_ego"]
        v_rear = v - features["ahead_dv_rear"]
        if v_rear >= float(c["speed_limit"] or 40.0):
            return False
        if features["dx_leader"] >= float(c["observation"]["perception_distance"]):
            return True
        lag = critical_lag_gap(v, v_rear, self.lag_time_gap, self.min_gap, self.safe_deceleration)
        place = -features["ahead_dx_rear"] + length + lag
        keep = self.following.desired_distance(v + features["dv_leader"])
        return place <= features["dx_leader"] - keep

    def choose(self, features: Mapping[str, float]) -> int:
        """The ``gaps`` decision: the gap beside if :meth:`accepts` it now (read from its candidate
        features: eq. (1)'s target gap is the chosen one while adjusting), else the nearest (by the
        distance of its centre) of the candidates that :meth:`accepts_candidate` (the gap beside
        among them: long enough, the ego not yet where it fits), else 0 (keep the lane).

        :param features: :meth:`LaneChangeObservation.decode` output with the candidate features.
        """
        beside = {
            "v_ego": features["v_ego"],
            "dx_target": features["beside_dx_front"],
            "dv_target": features["beside_dv_front"],
            "dx_follow": features["beside_dx_rear"],
            "dv_follow": features["beside_dv_rear"],
        }
        if features["beside_exists"] >= 0.5 and self.accepts(beside):
            return 1 + CANDIDATES.index("beside")
        options = []
        for candidate in CANDIDATES:
            if self.accepts_candidate(features, candidate):
                offset = (features[f"{candidate}_dx_front"] - features[f"{candidate}_dx_rear"]) / 2.0
                options.append((abs(offset), 1 + CANDIDATES.index(candidate)))
        return min(options)[1] if options else 0

    def __call__(self, observation: Any) -> dict[str, Any]:
        """The ``lane-change-v0`` action for one observation.

        :param observation: a ``lane-change-v0`` observation (with ``dv_follow``).
        :return: ``{"decision": int, "acceleration": array([m/s^2])}``.
        """
        features = self.base.observation_type.decode(observation)
        committed = self.commit and self.base.phase in (Phase.EXECUTING, Phase.COMPLETED)
        if self.base.config["decision_space"] == "gaps":
            beside = 1 + CANDIDATES.index("beside")
            decision = beside if committed else self.choose(features)
        else:
            decision = 1 if committed or self.accepts(features) else 0
        if decision == 0:
            acceleration = self.following.command(features)
        else:
            acceleration = self.adjustment(features)
        return {"decision": decision, "acceleration": np.array([acceleration], dtype=np.float32)}
