"""A rule-based ``lane-change-v0`` policy: classic critical-gap acceptance for *when*.

:class:`GapAcceptancePolicy` (the ``gap-acceptance`` agent of ``python -m evaluate``) decides
from the target gap's lead and lag gaps against their critical values (:func:`critical_lead_gap`,
:func:`critical_lag_gap`): in the paper's decision space decision 1 while the gap beside passes; in
``gaps`` the nearest candidate gap that passes (:meth:`GapAcceptancePolicy.choose`). The default
longitudinal policies of :mod:`highway_lc_hrl.envs.policies` drive, and the env's executor (quintic
+ Pure Pursuit, the start and abort rules) does *how*. It reads the observation and the env's
public ``phase``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from highway_lc_hrl.envs.base import LaneChangeBaseEnv
from highway_lc_hrl.envs.policies import GapSeekingPolicy, IDMFollowingPolicy
from highway_lc_hrl.safety.gaps import CANDIDATES
from highway_lc_hrl.safety.settings import Phase

__all__ = ["GapAcceptancePolicy", "critical_gap", "critical_lag_gap", "critical_lead_gap"]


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

    Paper decision space: decision 1 while the gap beside is accepted, with
    :class:`GapSeekingPolicy` driving; decision 0 otherwise, with :class:`IDMFollowingPolicy`.
    ``gaps``: the nearest accepted candidate (:meth:`choose`), the gap-seeking law moving the ego
    there; 0 (keep the lane) when none is. Once the execution has started (``env.phase`` is
    ``executing``) the rule commits (the gap beside) and only the env's own abort rule can withdraw it.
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
        if not (math.isfinite(safe_deceleration) and safe_deceleration > 0.0):
            raise ValueError(f"safe_deceleration must be > 0, got {safe_deceleration!r}")
        self.base: LaneChangeBaseEnv = base
        self.lead_time_gap = float(lead_time_gap)
        self.lag_time_gap = float(lag_time_gap)
        self.min_gap = float(min_gap)
        self.safe_deceleration = float(safe_deceleration)
        self.commit = bool(commit)
        self.following = IDMFollowingPolicy(base)
        self.seeking = GapSeekingPolicy(base)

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

    def accepts_candidate(self, features: Mapping[str, float], candidate: str) -> bool:
        """Whether a candidate gap (not the one beside) could take the ego: its bumper-to-bumper
        length, less the ego's, holds both critical gaps at the ego's present speed.

        :param features: :meth:`LaneChangeObservation.decode` output with the candidate features.
        :param candidate: ``behind`` or ``ahead``.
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
        return room >= need

    def choose(self, features: Mapping[str, float]) -> int:
        """The ``gaps`` decision: the gap beside if :meth:`accepts` it (read from its candidate
        features: eq. (1)'s target gap is the chosen one while adjusting), else the nearer (by the
        distance of its centre) of the gaps behind and ahead that :meth:`accepts_candidate`, else 0.

        :param features: :meth:`LaneChangeObservation.decode` output with the candidate features.
        """
        beside = {
            "v_ego": features["v_ego"],
            "dx_target": features["beside_dx_front"],
            "dv_target": features["beside_dv_front"],
            "dx_follow": features["beside_dx_rear"],
            "dv_follow": features["beside_dv_rear"],
        }
        if self.accepts(beside):
            return 1 + CANDIDATES.index("beside")
        options = []
        for candidate in ("behind", "ahead"):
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
        policy = self.following if decision == 0 else self.seeking
        return {"decision": decision, "acceleration": np.array([policy(observation)], dtype=np.float32)}
