"""highway-env vehicles: lane-keeping IDM traffic, the Pure-Pursuit ego, the baselines' egos, and
the laws they share (:mod:`highway_lc_hrl.vehicle.laws`)."""

from highway_lc_hrl.vehicle.baseline_egos import MetaActionEgo, MobilEgo, TrackedEgo
from highway_lc_hrl.vehicle.ego import PurePursuitEgo
from highway_lc_hrl.vehicle.manoeuvre import LANE_CHANGE_STATES, LaneChangeState, ManoeuvreState
from highway_lc_hrl.vehicle.telemetry import TELEMETRY_FIELDS, EgoTelemetry, moving_average_jerk
from highway_lc_hrl.vehicle.traffic import LaneKeepingIDMVehicle

__all__: list[str] = [
    "LANE_CHANGE_STATES",
    "TELEMETRY_FIELDS",
    "EgoTelemetry",
    "LaneChangeState",
    "LaneKeepingIDMVehicle",
    "ManoeuvreState",
    "MetaActionEgo",
    "MobilEgo",
    "PurePursuitEgo",
    "TrackedEgo",
    "moving_average_jerk",
]
