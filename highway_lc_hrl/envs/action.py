"""Action types of the lane-change envs (highway-env ``ActionType`` subclasses).

highway-env's ``action_factory`` is a hard-coded chain, so the envs install these in
``define_spaces``. Each type validates an action and splits it into a lane-change decision
(``0``: not now, ``1``: now, or ``None`` when the action carries none) and a longitudinal
acceleration [m/s^2] (or ``None``). Invalid actions raise ``ValueError``; nothing is clipped.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.action import ActionType, DiscreteMetaAction

if TYPE_CHECKING:
    from highway_lc_hrl.envs.base import LaneChangeBaseEnv


class ParsedAction(NamedTuple):
    """A validated action: the decision a_I and the acceleration a_E [m/s^2]."""

    decision: int | None
    acceleration: float | None


def _tolerance(bound: float) -> float:
    # Box bounds are float32: accept what float32 rounding of a bound produces, nothing more.
    return 4.0 * float(np.spacing(np.float32(abs(bound)))) + 1e-12


def parse_acceleration(value: Any, low: float, high: float, name: str = "action") -> float:
    """A validated longitudinal acceleration [m/s^2].

    :param value: a number or an array of shape ``(1,)``.
    :param low: lower bound of ``acceleration_range`` [m/s^2].
    :param high: upper bound of ``acceleration_range`` [m/s^2].
    :param name: what to call the value in an error message.
    :return: the acceleration, within ``[low, high]`` (float32 rounding of a bound is accepted and
        brought back to the bound; nothing else is clipped).
    :raises ValueError: for a non-numeric, wrongly shaped, non-finite or out-of-range value.
    """
    array = np.asarray(value)
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be numeric, got {value!r}")
    if array.shape not in ((1,), ()):
        raise ValueError(f"{name} must have shape (1,) (an acceleration in m/s^2), got shape {array.shape}")
    a = float(array.reshape(-1)[0])
    if not math.isfinite(a):
        raise ValueError(f"{name} must be finite, got {a!r}")
    if a < low - _tolerance(low) or a > high + _tolerance(high):
        raise ValueError(
            f"{name} {a!r} m/s^2 is outside acceleration_range [{low}, {high}]; actions are not clipped"
        )
    return min(max(a, low), high)


DECISION_MEANINGS: dict[int, str] = {
    2: "0 (not now) or 1 (now)",
    4: "0 (keep the lane), 1 (the gap behind), 2 (the gap beside) or 3 (the gap ahead)",
}


def parse_decision(value: Any, name: str = "action", count: int = 2) -> int:
    """A validated lane-change decision: an integer in ``[0, count)``.

    :param value: an integer (or boolean) scalar or array of shape ``(1,)``.
    :param name: what to call the value in an error message.
    :param count: the number of decisions (2: the paper's a_I, 0 not now / 1 now; 4: the ``gaps``
        decision space, 0 keep the lane, 1-3 the gap behind / beside / ahead).
    :raises ValueError: for anything else.
    """
    meaning = DECISION_MEANINGS.get(count, f"an integer in [0, {count})")
    array = np.asarray(value)
    if array.shape not in ((), (1,)) or array.dtype.kind not in "iub":
        raise ValueError(f"{name} must be an integer {meaning}, got {value!r}")
    d = int(array.reshape(-1)[0])
    if not 0 <= d < count:
        raise ValueError(f"{name} must be {meaning}, got {d}")
    return d


def decision_count(decision_space: str) -> int:
    """The number of decisions of a decision space (config ``decision_space``).

    :raises ValueError: for an unknown decision space.
    """
    from highway_lc_hrl.safety.settings import DECISION_SPACES

    if decision_space not in DECISION_SPACES:
        raise ValueError(f"decision_space must be one of {tuple(DECISION_SPACES)}, got {decision_space!r}")
    return DECISION_SPACES[decision_space]


class LaneChangeActionType(ActionType):
    """Base of the action types of the lane-change envs (the type of ``LaneChangeBaseEnv.ACTION_TYPE``).

    A subclass defines ``space()`` and :meth:`parse`. The envs' ``step()`` parses the action and
    drives the ego itself (it does not go through ``AbstractEnv._simulate``), so no action type
    defines highway-env's ``act``.

    :param env: the env.
    """

    env: LaneChangeBaseEnv
    #: Whether the action carries a lane-change decision.
    HAS_DECISION: ClassVar[bool] = False

    def __init__(self, env: LaneChangeBaseEnv, **kwargs: Any) -> None:
        super().__init__(env)
        self.env = env
        low, high = env.config["acceleration_range"]
        #: Bounds of the longitudinal action [m/s^2] (config ``acceleration_range``).
        self.low, self.high = float(low), float(high)
        #: Number of decisions of the config's ``decision_space`` (2 ``paper``, 4 ``gaps``).
        self.decision_count = decision_count(env.config["decision_space"])

    def parse_decision(self, value: Any, name: str = "action") -> int:
        """:func:`parse_decision` in this env's decision space.

        :param value: an integer scalar or array of shape ``(1,)``.
        :param name: what to call the value in an error message.
        """
        return parse_decision(value, name, self.decision_count)

    @property
    def vehicle_class(self) -> Any:
        """The ego class the env builds: :class:`~highway_lc_hrl.vehicle.ego.PurePursuitEgo`."""
        from highway_lc_hrl.vehicle.ego import PurePursuitEgo

        return PurePursuitEgo

    def parse(self, action: Any) -> ParsedAction:
        """Validate an action and split it into decision and acceleration.

        :param action: an element of ``space()``.
        :raises ValueError: for an invalid action.
        """
        raise NotImplementedError

    def parse_acceleration(self, value: Any, name: str = "action") -> float:
        """:func:`parse_acceleration` within this env's ``acceleration_range`` [m/s^2].

        :param value: a number or an array of shape ``(1,)`` [m/s^2].
        :param name: what to call the value in an error message.
        """
        return parse_acceleration(value, self.low, self.high, name)

    def _box(self) -> spaces.Box:
        return spaces.Box(
            low=np.array([self.low], dtype=np.float32),
            high=np.array([self.high], dtype=np.float32),
            dtype=np.float32,
        )


class AccelerationAction(LaneChangeActionType):
    """``Box(1)``: the longitudinal acceleration a_E [m/s^2] of eq. (3), within ``acceleration_range``."""

    def space(self) -> spaces.Box:
        return self._box()

    def parse(self, action: Any) -> ParsedAction:
        return ParsedAction(None, self.parse_acceleration(action))


class DecisionAction(LaneChangeActionType):
    """``Discrete(n)``: the decision, ``n`` = 2 for the paper's a_I of eq. (2) (0 not now, 1 now),
    4 for the ``gaps`` decision space (0 keep the lane, 1-3 the gap behind / beside / ahead)."""

    HAS_DECISION: ClassVar[bool] = True

    def space(self) -> spaces.Discrete:
        return spaces.Discrete(self.decision_count)

    def parse(self, action: Any) -> ParsedAction:
        return ParsedAction(self.parse_decision(action), None)


class LaneChangeAction(LaneChangeActionType):
    """``Dict(decision=Discrete(n), acceleration=Box(1))``: both layers' outputs at control rate
    (``n`` as for :class:`DecisionAction`)."""

    HAS_DECISION: ClassVar[bool] = True

    def space(self) -> spaces.Dict:
        return spaces.Dict({"decision": spaces.Discrete(self.decision_count), "acceleration": self._box()})

    def parse(self, action: Any) -> ParsedAction:
        if not isinstance(action, dict) or set(action) != {"decision", "acceleration"}:
            raise ValueError(f"action must be a dict with keys 'decision' and 'acceleration', got {action!r}")
        return ParsedAction(
            self.parse_decision(action["decision"], "action['decision']"),
            self.parse_acceleration(action["acceleration"], "action['acceleration']"),
        )


class NoAction(LaneChangeActionType):
    """``Discrete(1)``: the ego drives itself (the only action, 0, changes nothing); used by
    :class:`~highway_lc_hrl.envs.baselines.IDMMobilLaneChangeEnv`."""

    def space(self) -> spaces.Discrete:
        return spaces.Discrete(1)

    def parse(self, action: Any) -> ParsedAction:
        array = np.asarray(action)
        if array.shape not in ((), (1,)) or array.dtype.kind not in "iu" or int(array.reshape(-1)[0]) != 0:
            raise ValueError(f"this env's only action is 0 (the ego drives itself), got {action!r}")
        return ParsedAction(None, None)


class MetaAction(LaneChangeActionType):
    """``Discrete(5)``: highway-env's meta-actions ``DiscreteMetaAction.ACTIONS_ALL``
    (0 ``LANE_LEFT``, 1 ``IDLE``, 2 ``LANE_RIGHT``, 3 ``FASTER``, 4 ``SLOWER``); used by
    :class:`~highway_lc_hrl.envs.baselines.FlatLaneChangeEnv`, which gives :meth:`meta_action`'s
    name to its ego."""

    ACTIONS: ClassVar[dict[int, str]] = dict(DiscreteMetaAction.ACTIONS_ALL)

    def space(self) -> spaces.Discrete:
        return spaces.Discrete(len(self.ACTIONS))

    def meta_action(self, action: Any) -> str:
        """The meta-action name of an action index.

        :param action: an integer index in ``[0, 5)``.
        :raises ValueError: for anything but an integer in ``[0, 5)``.
        """
        array = np.asarray(action)
        if array.shape not in ((), (1,)) or array.dtype.kind not in "iu":
            raise ValueError(f"action must be an integer meta-action index, got {action!r}")
        index = int(array.reshape(-1)[0])
        if index not in self.ACTIONS:
            raise ValueError(f"action must be one of {self.ACTIONS}, got {index}")
        return self.ACTIONS[index]

    def parse(self, action: Any) -> ParsedAction:
        self.meta_action(action)
        return ParsedAction(None, None)
