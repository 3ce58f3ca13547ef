"""Pure control math: quintic references (eq. 14-16) and Pure Pursuit (eq. 17-18).

No highway-env import here: numbers in, numbers out.
"""

from highway_lc_hrl.control.pure_pursuit import (
    lookahead_distance,
    lookahead_point,
    pure_pursuit_steering,
    pure_pursuit_steering_sin,
    pursuit_radius,
    rear_axle_position,
    target_angle,
    wrap_angle,
)
from highway_lc_hrl.control.quintic import (
    REST_TO_REST_PEAK_ACCELERATION,
    REST_TO_REST_PEAK_JERK,
    BoundaryState,
    QuinticTrajectory,
    comfortable_duration,
    local_quintic_coefficients,
    path_speed_limit,
    quintic_coefficients,
)

__all__ = [
    "REST_TO_REST_PEAK_ACCELERATION",
    "REST_TO_REST_PEAK_JERK",
    "BoundaryState",
    "QuinticTrajectory",
    "comfortable_duration",
    "local_quintic_coefficients",
    "lookahead_distance",
    "lookahead_point",
    "path_speed_limit",
    "pure_pursuit_steering",
    "pure_pursuit_steering_sin",
    "pursuit_radius",
    "quintic_coefficients",
    "rear_axle_position",
    "target_angle",
    "wrap_angle",
]
