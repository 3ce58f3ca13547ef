"""The rules and array helpers of :class:`~highway_lc_hrl.road.fast_road.FastRoad`'s batched paths.

Which vehicle classes the road may act and step in one vectorised batch (:func:`batch_act_ok`,
:func:`batch_step_ok`: only :class:`~highway_lc_hrl.vehicle.LaneKeepingIDMVehicle` with its control
laws unmodified), the attributes a batch reads (:data:`IDM_PARAMETERS`, :data:`STEP_PARAMETERS`), the
exact shortcut of the collision test for two axis-aligned vehicles (:func:`clearly_apart`), and
highway-env's scalar helpers on arrays (:func:`not_zero_array`, :func:`clip_array`).
"""

from __future__ import annotations

from operator import attrgetter
from typing import Any

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.vehicle.traffic import LaneKeepingIDMVehicle

__all__ = [
    "IDM_PARAMETERS",
    "STEP_PARAMETERS",
    "batch_act_ok",
    "batch_step_ok",
    "clearly_apart",
    "clip_array",
    "not_zero_array",
]

#: The attributes of a lane-keeping IDM vehicle that its batched ``act`` reads.
IDM_PARAMETERS = attrgetter(
    "COMFORT_ACC_MAX",
    "COMFORT_ACC_MIN",
    "DELTA",
    "DISTANCE_WANTED",
    "TIME_WANTED",
    "ACC_MAX",
    "MAX_STEERING_ANGLE",
    "KP_LATERAL",
    "KP_HEADING",
    "LENGTH",
    "target_speed",
)
#: The attributes its batched ``step`` reads.
STEP_PARAMETERS = attrgetter("speed", "heading", "MAX_SPEED", "MIN_SPEED", "LENGTH", "timer")


def batch_act_ok(cls: type) -> bool:
    """Whether ``FastRoad`` may evaluate this class's ``act`` in a vectorised batch."""
    return issubclass(cls, LaneKeepingIDMVehicle) and cls.FAST_PATH and cls.act is LaneKeepingIDMVehicle.act


def batch_step_ok(cls: type) -> bool:
    """Whether ``FastRoad`` may integrate this class's ``step`` in a vectorised batch."""
    return (
        issubclass(cls, LaneKeepingIDMVehicle)
        and cls.step is LaneKeepingIDMVehicle.step
        and cls.on_state_update is LaneKeepingIDMVehicle.on_state_update
        and cls.clip_actions is Vehicle.clip_actions
    )


def clearly_apart(a: Any, b: Any, dt: float) -> bool:
    """Whether highway-env's polygon test would find two axis-aligned vehicles apart, now and after dt.

    For headings exactly 0 the rectangles' edge normals are the world axes, and the parent's
    separating-axis test reports neither an intersection nor a future one when the centres are
    farther apart along y than the half widths (the relative displacement has no y component), or
    along x than the half lengths plus the relative displacement. A 1e-9 m margin keeps the answer
    exact despite rounding. Anything else goes through the parent's test.
    """
    if a.heading != 0.0 or b.heading != 0.0:
        return False
    ax, ay = a.position.tolist()
    bx, by = b.position.tolist()
    if abs(ay - by) > (a.WIDTH + b.WIDTH) / 2 + 1e-9:
        return True
    return abs(ax - bx) > (a.LENGTH + b.LENGTH) / 2 + abs(float(a.speed) - float(b.speed)) * dt + 1e-9


def not_zero_array(x: np.ndarray, eps: float = 1e-2) -> np.ndarray:
    """Vectorised ``highway_env.utils.not_zero``."""
    return np.where(np.abs(x) > eps, x, np.where(x >= 0, eps, -eps))


def clip_array(x: np.ndarray, low: Any, high: Any) -> np.ndarray:
    """``np.clip`` without its dispatch overhead (same result for non-NaN input)."""
    return np.minimum(np.maximum(x, low), high)
