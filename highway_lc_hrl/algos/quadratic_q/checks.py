"""QuadraticQ's input checks: its action space, its hyperparameters, finiteness of what it learns from.

Each failure names the offending space, parameter or value (``ValueError`` / ``TypeError``), the
way :mod:`highway_lc_hrl.algos.quadratic_q.quadratic_q` raises them before any learning starts.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from gymnasium import spaces

__all__ = [
    "MAX_ACTION_MAGNITUDE",
    "NonFiniteError",
    "check_action_space",
    "check_hyperparameters",
    "is_finite",
]

#: Largest accepted ``|low|`` and ``|high|`` of the action box [env action units]. The TD loss squares
#: rewards that typically scale with the squared action; beyond this, float32 overflows within a few
#: hundred steps (a ``Box(+-1e30)`` diverged to NaN in 120).
MAX_ACTION_MAGNITUDE = 1e6


class NonFiniteError(ValueError):
    """A NaN or infinite observation, reward, loss or gradient met by :class:`QuadraticQ`."""


def is_finite(value: Any) -> bool:
    """Whether every entry of an observation (array or dict of arrays) or reward array is finite."""
    if isinstance(value, dict):
        return all(is_finite(v) for v in value.values())
    array = np.asarray(value)
    return array.dtype.kind not in "fc" or bool(np.isfinite(array).all())


def check_action_space(action_space: spaces.Space | None) -> None:
    """Raise a clear error for action spaces QuadraticQ cannot handle.

    :param action_space: the env's action space (None while loading without an env: nothing to check)
    """
    if action_space is None:
        return
    if not isinstance(action_space, spaces.Box):
        raise TypeError(
            f"QuadraticQ needs a continuous gymnasium.spaces.Box action space, got {action_space} "
            f"({type(action_space).__name__}). For discrete actions use DQN."
        )
    if not (np.all(np.isfinite(action_space.low)) and np.all(np.isfinite(action_space.high))):
        raise ValueError(
            f"QuadraticQ needs a bounded Box action space (finite low and high), got {action_space}: "
            "the greedy action B(s) is bounded to the box."
        )
    low, high = np.asarray(action_space.low, np.float64), np.asarray(action_space.high, np.float64)
    if np.any(np.abs(low) > MAX_ACTION_MAGNITUDE) or np.any(np.abs(high) > MAX_ACTION_MAGNITUDE):
        raise ValueError(
            f"QuadraticQ accepts action bounds of magnitude <= {MAX_ACTION_MAGNITUDE:g} "
            f"(MAX_ACTION_MAGNITUDE), got low {low.min():g}, high {high.max():g}: rescale the env's actions"
        )
    if np.any(high <= low):
        raise ValueError(
            f"QuadraticQ needs high > low in every action dimension, got {action_space} "
            "(a zero-width dimension cannot be rescaled to [-1, 1])"
        )


def _is_int(value: Any) -> bool:
    """Whether ``value`` is an integer, or a float with an integral value (yaml's ``!!float 3e5``)."""
    if isinstance(value, bool):
        return False
    if isinstance(value, numbers.Integral):
        return True
    return isinstance(value, float) and value.is_integer()


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and not math.isnan(float(value))


def check_hyperparameters(**params: Any) -> None:
    """Validate the numeric hyperparameters, naming the offending parameter and value.

    :param params: hyperparameters by name
    """

    def require(name: str, ok: bool, requirement: str) -> None:
        if not ok:
            raise ValueError(f"{name} must be {requirement}, got {params[name]!r}")

    lr = params["learning_rate"]
    require(
        "learning_rate", callable(lr) or (_is_real(lr) and 0.0 < float(lr) < math.inf), "> 0 or a schedule"
    )
    for name in ("buffer_size", "batch_size", "target_update_interval", "exploration_steps"):
        require(name, _is_int(params[name]) and int(params[name]) > 0, "a positive int")
    require(
        "learning_starts", _is_int(params["learning_starts"]) and int(params["learning_starts"]) >= 0, ">= 0"
    )
    require(
        "gradient_steps",
        _is_int(params["gradient_steps"]) and int(params["gradient_steps"]) >= -1,
        "an int >= -1 (-1: as many as env steps collected)",
    )
    require("tau", _is_real(params["tau"]) and 0.0 < float(params["tau"]) <= 1.0, "in (0, 1]")
    require("gamma", _is_real(params["gamma"]) and 0.0 <= float(params["gamma"]) <= 1.0, "in [0, 1]")
    for name in ("exploration_initial_eps", "exploration_final_eps"):
        require(name, _is_real(params[name]) and 0.0 <= float(params[name]) <= 1.0, "a probability in [0, 1]")
    require(
        "max_grad_norm",
        _is_real(params["max_grad_norm"]) and float(params["max_grad_norm"]) > 0.0,
        "> 0 (float('inf') disables clipping)",
    )
    require("loss", params["loss"] in ("mse", "huber"), "'mse' or 'huber'")
