"""highway-env vehicles: lane-keeping IDM traffic and the Pure-Pursuit ego."""

from highway_lc_hrl.vehicle.ego import LANE_CHANGE_STATES, PurePursuitEgo
from highway_lc_hrl.vehicle.telemetry import TELEMETRY_FIELDS, EgoTelemetry, moving_average_jerk
from highway_lc_hrl.vehicle.traffic import LaneKeepingIDMVehicle

__all__: list[str] = [
    "LANE_CHANGE_STATES",
    "TELEMETRY_FIELDS",
    "EgoTelemetry",
    "LaneKeepingIDMVehicle",
    "PurePursuitEgo",
    "moving_average_jerk",
]
