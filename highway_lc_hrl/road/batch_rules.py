"""The rules of :class:`~highway_lc_hrl.road.fast_road.FastRoad`'s lane-keeping fast paths.

Which vehicle classes the road may act and step itself (:func:`batch_act_ok`, :func:`batch_step_ok`:
only :class:`~highway_lc_hrl.vehicle.LaneKeepingIDMVehicle` with its control laws unmodified), and
the exact shortcut of the collision test for two axis-aligned vehicles (:func:`clearly_apart`).
"""

from __future__ import annotations

from typing import Any

from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.vehicle.traffic import LaneKeepingIDMVehicle

__all__ = ["batch_act_ok", "batch_step_ok", "clearly_apart"]


def batch_act_ok(cls: type) -> bool:
    """Whether ``FastRoad`` may evaluate this class's ``act`` itself (``FastRoad._act_lane_keeping``)."""
    return issubclass(cls, LaneKeepingIDMVehicle) and cls.FAST_PATH and cls.act is LaneKeepingIDMVehicle.act


def batch_step_ok(cls: type) -> bool:
    """Whether ``FastRoad`` may integrate this class's ``step`` itself (``FastRoad._step_lane_keeping``)."""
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
