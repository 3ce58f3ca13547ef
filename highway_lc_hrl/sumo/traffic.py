"""SUMO's traffic models for the scenario, and one episode's route file.

Config ``sumo`` (:data:`SUMO_DEFAULTS`, checked by :func:`validate_sumo_config`):

- ``car_following``: ``IDM`` (SUMO's IDM with highway-env's ``IDMVehicle`` parameters, so that the
  two simulators' traffic differ only by their integration: a = 3 m/s^2, b = 5 m/s^2, T = 1.5 s,
  s0 = 5 m bumper to bumper (highway-env's 10 m centre to centre less a 5 m car), delta = 4) or
  ``Krauss`` (SUMO's default model with SUMO's default parameters: a = 2.6 m/s^2, b = 4.5 m/s^2,
  tau = 1 s, minGap 2.5 m, and its driver imperfection sigma = 0.5, random dawdling drawn from
  SUMO's generator, seeded per episode).
- ``lane_changing``: ``keep`` (every vehicle keeps its lane, as in our highway-env scenario:
  ``laneChangeMode`` 0, only the stress events' TraCI requests change lanes) or ``LC2013`` (SUMO's
  default lane-change model, free: strategic, cooperative, speed-gain and keep-right changes, with
  its default parameters).
- ``lane_change_duration`` [s]: how long a SUMO lane change takes (``--lanechange.duration``;
  SUMO's default 0 jumps a lane in one step, which no lateral prediction can see coming).

Desired speeds: every vehicle's is its initial speed, as in highway-env (``speedFactor = v /
speed_limit`` on lanes of ``speed_limit``, with no spread). Every vehicle is 5 m x 2 m.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any
from xml.sax.saxutils import quoteattr

from highway_lc_hrl.sumo.network import EDGE_ID, FrameMap

#: Defaults of config ``sumo``.
SUMO_DEFAULTS: dict[str, Any] = {
    "car_following": "IDM",
    "lane_changing": "keep",
    "lane_change_duration": 3.0,
}
CAR_FOLLOWING_MODELS: tuple[str, ...] = ("IDM", "Krauss")
LANE_CHANGING: tuple[str, ...] = ("keep", "LC2013")

#: The ``vType`` attributes of each car-following model (see the module docstring).
CAR_FOLLOWING_PARAMETERS: dict[str, dict[str, str]] = {
    "IDM": {
        "carFollowModel": "IDM",
        "accel": "3.0",
        "decel": "5.0",
        "tau": "1.5",
        "minGap": "5.0",
        "delta": "4",
    },
    "Krauss": {
        "carFollowModel": "Krauss",
        "accel": "2.6",
        "decel": "4.5",
        "tau": "1.0",
        "minGap": "2.5",
        "sigma": "0.5",
    },
}
#: ``laneChangeMode`` of each ``lane_changing``: 0 changes only on TraCI requests (ignoring the
#: others' gaps, as highway-env's scripted cut-in does); 1621 is SUMO's default (free changes).
LANE_CHANGE_MODES: dict[str, int] = {"keep": 0, "LC2013": 1621}
#: Vehicle size [m], as highway-env's.
LENGTH, WIDTH = 5.0, 2.0
#: SUMO ids of the ego and of the stalled car.
EGO_ID = "ego"
STALLED_ID = "stalled"


def validate_sumo_config(value: Any) -> dict[str, Any]:
    """Check config ``sumo`` (a dict with the keys of :data:`SUMO_DEFAULTS`).

    :return: a copy.
    :raises ValueError: naming the key and what it accepts.
    """
    if not isinstance(value, Mapping):
        raise ValueError(f"config 'sumo' must be a dict with keys {sorted(SUMO_DEFAULTS)}, got {value!r}")
    unknown = sorted(set(value) - set(SUMO_DEFAULTS))
    if unknown:
        raise ValueError(f"config 'sumo' has unknown key(s) {unknown}; allowed {sorted(SUMO_DEFAULTS)}")
    missing = sorted(set(SUMO_DEFAULTS) - set(value))
    if missing:
        raise ValueError(f"config 'sumo' misses key(s) {missing}")
    if value["car_following"] not in CAR_FOLLOWING_MODELS:
        got = value["car_following"]
        raise ValueError(f"config 'sumo.car_following' must be one of {CAR_FOLLOWING_MODELS}, got {got!r}")
    if value["lane_changing"] not in LANE_CHANGING:
        raise ValueError(
            f"config 'sumo.lane_changing' must be one of {LANE_CHANGING}, got {value['lane_changing']!r}"
        )
    duration = value["lane_change_duration"]
    if (
        isinstance(duration, bool)
        or not isinstance(duration, int | float)
        or not math.isfinite(duration)
        or not 0.0 <= duration <= 20.0
    ):
        raise ValueError(f"config 'sumo.lane_change_duration' must be in [0, 20] s, got {duration!r}")
    return dict(value)


@dataclass(frozen=True, slots=True)
class Departure:
    """One vehicle of the episode's route file.

    :param vehicle_id: SUMO id.
    :param lane: our lane number.
    :param x: centre x [m].
    :param speed: initial speed [m/s] (also the desired speed).
    :param kind: ``traffic``, ``ego`` or ``stalled``.
    """

    vehicle_id: str
    lane: int
    x: float
    speed: float
    kind: str = "traffic"


def route_file(
    departures: list[Departure], frame: FrameMap, speed_limit: float, settings: Mapping[str, Any]
) -> str:
    """The episode's ``.rou.xml``: the vehicle types and every vehicle departing at t = 0 where the
    scenario places it (``insertionChecks="none"``: the scene is taken as sampled).

    :param departures: the vehicles, the ego included.
    :param frame: the frame map of the network.
    :param speed_limit: the lanes' speed [m/s].
    :param settings: config ``sumo``.
    """
    parameters = CAR_FOLLOWING_PARAMETERS[settings["car_following"]]
    traffic = " ".join(f"{k}={quoteattr(v)}" for k, v in parameters.items())
    size = f'length="{LENGTH!r}" width="{WIDTH!r}" speedDev="0"'
    lines = [
        "<routes>",
        f'  <vType id="traffic" {size} {traffic} laneChangeModel="LC2013"/>',
        # the ego and the stalled car are moved by TraCI; minGap 0 so that SUMO's followers keep
        # their own model's gap to the ego's bumper
        f'  <vType id="ego" {size} minGap="0" color="1,0,0"/>',
        f'  <vType id="stalled" {size} minGap="0" color="0.5,0.5,0.5"/>',
        f'  <route id="through" edges="{EDGE_ID}"/>',
    ]
    for d in departures:
        vtype = d.kind if d.kind in ("ego", "stalled") else "traffic"
        factor = 1.0 if d.kind != "traffic" else max(min(d.speed, speed_limit), 0.01) / speed_limit
        lines.append(
            f'  <vehicle id={quoteattr(d.vehicle_id)} type={quoteattr(vtype)} route="through" depart="0" '
            f'departLane="{frame.sumo_lane(d.lane)}" departPos="{frame.depart_position(d.x, LENGTH)!r}" '
            f'departSpeed="{max(d.speed, 0.0)!r}" speedFactor="{factor!r}" insertionChecks="none"/>'
        )
    lines.append("</routes>")
    return "\n".join(lines) + "\n"
