"""Action types of the lane-change envs (highway-env ``ActionType`` subclasses).

highway-env's ``action_factory`` is a hard-coded chain, so the envs install these in
``define_spaces``. Each type validates an action and splits it into a lane-change decision
(``0``: not now, ``1``: now, or ``None`` when the action carries none) and a longitudinal
acceleration [m/s^2] (or ``None``). Invalid actions raise ``ValueError``; nothing is clipped.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.action import ActionType

if TYPE_CHECKING:
    from highway_lc_hrl.envs.base import LaneChangeBaseEnv


class ParsedAction(NamedTuple):
    """A validated action: the decision a_I and the acceleration a_E [m/s^2]."""

    decision: int | None
    acceleration: float | None


def _tolerance(bound: float) -> float:
    # Box bounds are float32: accept what float32 rounding of a bound produces, nothing more.
    return 4.0 * float(np.spacing(np.float32(abs(bound)))) + 1e-12


class _Base(ActionType):
    env: LaneChangeBaseEnv

    def __init__(self, env: LaneChangeBaseEnv, **kwargs: Any) -> None:
        super().__init__(env)
        self.env = env
        low, high = env.config["acceleration_range"]
        self.low, self.high = float(low), float(high)

    @property
    def vehicle_class(self) -> Any:
        from highway_lc_hrl.vehicle.ego import PurePursuitEgo

        return PurePursuitEgo

    def parse(self, action: Any) -> ParsedAction:
        raise NotImplementedError

    def act(self, action: Any) -> None:
        """Forward the acceleration of ``action`` to the controlled vehicle (decisions are the env's)."""
        parsed = self.parse(action)
        if parsed.acceleration is not None:
            self.controlled_vehicle.act({"acceleration": parsed.acceleration})

    def _acceleration(self, value: Any, name: str = "action") -> float:
        array = np.asarray(value)
        if array.dtype.kind not in "fiu":
            raise ValueError(f"{name} must be numeric, got {value!r}")
        if array.shape not in ((1,), ()):
            raise ValueError(
                f"{name} must have shape (1,) (an acceleration in m/s^2), got shape {array.shape}"
            )
        a = float(array.reshape(-1)[0])
        if not math.isfinite(a):
            raise ValueError(f"{name} must be finite, got {a!r}")
        if a < self.low - _tolerance(self.low) or a > self.high + _tolerance(self.high):
            raise ValueError(
                f"{name} {a!r} m/s^2 is outside acceleration_range [{self.low}, {self.high}]; "
                "actions are not clipped"
            )
        return min(max(a, self.low), self.high)

    @staticmethod
    def _decision(value: Any, name: str = "action") -> int:
        array = np.asarray(value)
        if array.shape not in ((), (1,)) or array.dtype.kind not in "iub":
            raise ValueError(f"{name} must be an integer 0 or 1, got {value!r}")
        d = int(array.reshape(-1)[0])
        if d not in (0, 1):
            raise ValueError(f"{name} must be 0 (not now) or 1 (now), got {d}")
        return d

    def _box(self) -> spaces.Box:
        return spaces.Box(
            low=np.array([self.low], dtype=np.float32),
            high=np.array([self.high], dtype=np.float32),
            dtype=np.float32,
        )


class AccelerationAction(_Base):
    """``Box(1)``: the longitudinal acceleration a_E [m/s^2] of eq. (3), within ``acceleration_range``."""

    def space(self) -> spaces.Box:
        return self._box()

    def parse(self, action: Any) -> ParsedAction:
        return ParsedAction(None, self._acceleration(action))


class DecisionAction(_Base):
    """``Discrete(2)``: the decision a_I of eq. (2), 0 = not now, 1 = now."""

    def space(self) -> spaces.Discrete:
        return spaces.Discrete(2)

    def parse(self, action: Any) -> ParsedAction:
        return ParsedAction(self._decision(action), None)


class LaneChangeAction(_Base):
    """``Dict(decision=Discrete(2), acceleration=Box(1))``: both layers' outputs at control rate."""

    def space(self) -> spaces.Dict:
        return spaces.Dict({"decision": spaces.Discrete(2), "acceleration": self._box()})

    def parse(self, action: Any) -> ParsedAction:
        if not isinstance(action, dict) or set(action) != {"decision", "acceleration"}:
            raise ValueError(f"action must be a dict with keys 'decision' and 'acceleration', got {action!r}")
        return ParsedAction(
            self._decision(action["decision"], "action['decision']"),
            self._acceleration(action["acceleration"], "action['acceleration']"),
        )
