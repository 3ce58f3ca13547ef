"""The lane-change scenario of section IV.A, sampled as plain numbers (no highway-env objects).

The ego lane holds the **leader**, ahead of the ego, and, ahead of the leader, other traffic. The
target lane holds the selected gap, formed by the **target leader** and the **target follower**
(green in Fig. 5), with other traffic ahead of and behind the gap. Further lanes (``lanes_count >
2``) get other traffic only. Nothing drives behind the ego in its own lane: the ego "is generated at
the start of the lane".

Positions are vehicle centres along x [m]; the ego enters at x = 0, the start of the segment.

- Speeds: every vehicle's initial speed is drawn from ``initial_speed_range`` (75-136 km/h); it is
  also the vehicle's IDM desired speed.
- Leader: the ego enters ``t_e ~ U(entry_delay_range)`` after the leader, so the initial distance is
  the leader's travel, ``v_leader * t_e`` (the leader keeps its speed on an empty road ahead).
- Feasibility: every same-lane pair starts with a centre distance of at least
  ``L + d_0 + max(0, v_rear - v_front)^2 / (2 b)`` (vehicle length L, ``minimum_distance`` d_0,
  ``feasibility_deceleration`` b), so that no episode starts with an unavoidable crash. Draws are
  restricted to their feasible part (``t_e ~ U(max(t_min, low), high)``), which is the paper's
  distribution conditioned on feasibility. The paper's U(0.1, 7) s would otherwise start some
  episodes with the ego 2 m behind its leader.
- Gap: its length (target follower to target leader, centre to centre) and its centre relative to
  the ego are drawn from ``gap_length_range`` and ``gap_offset_range``.
- Other traffic: each remaining vehicle joins one of the open chains (ahead of the leader, ahead of
  the target leader, behind the target follower, or a further lane) uniformly at random and is
  placed at a time headway ``h ~ U(traffic_headway_range)`` from the chain's last vehicle (and at
  least the feasibility distance).
- Drivers (``traffic_time_headway_range``, not in the paper): when set, every vehicle but the ego
  and a stalled car gets its own IDM desired time headway ``T ~ U(traffic_time_headway_range)``,
  drawn after everything above (so the positions and speeds of a seed do not change); unset, every
  vehicle keeps its class's ``TIME_WANTED`` (highway-env's 1.5 s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from highway_lc_hrl.envs.config_types import LaneChangeConfig

#: Roles of the scenario's vehicles.
EGO = "ego"
LEADER = "leader"
TARGET_LEADER = "target_leader"
TARGET_FOLLOWER = "target_follower"
OTHER = "other"
#: The stress scenario's vehicle that cuts into the gap from the lane beyond the target lane.
CUT_IN = "cut_in"
#: The stopped car of the ``stalled_vehicle`` event (in place of the leader).
STALLED = "stalled"


@dataclass(frozen=True)
class VehicleSpec:
    """Initial state of one vehicle.

    :param role: one of ``ego``, ``leader``, ``target_leader``, ``target_follower``, ``cut_in``,
        ``stalled``, ``other``.
    :param lane: lane index on the segment (0 is the leftmost).
    :param x: longitudinal position of the centre [m].
    :param speed: initial (and IDM desired) speed [m/s].
    :param time_headway: the driver's IDM desired time headway T [s]; ``None``: its class's.
    """

    role: str
    lane: int
    x: float
    speed: float
    time_headway: float | None = None


@dataclass(frozen=True)
class Scenario:
    """One sampled initial state.

    :param vehicles: ego first, then leader, target leader, target follower, then other traffic.
    :param entry_delay: t_e [s]; NaN when the leader distance was fixed directly.
    """

    vehicles: tuple[VehicleSpec, ...]
    entry_delay: float

    def by_role(self, role: str) -> VehicleSpec:
        """The first vehicle with ``role``."""
        for spec in self.vehicles:
            if spec.role == role:
                return spec
        raise KeyError(role)


def feasible_distance(v_rear: float, v_front: float, length: float, d0: float, deceleration: float) -> float:
    """Smallest centre distance [m] from which the rear vehicle can brake to the front one's speed.

    :param v_rear: rear vehicle speed [m/s].
    :param v_front: front vehicle speed [m/s].
    :param length: vehicle length [m].
    :param d0: bumper-to-bumper minimum distance [m].
    :param deceleration: braking deceleration [m/s^2], > 0.
    """
    closing = max(0.0, v_rear - v_front)
    return length + d0 + closing * closing / (2.0 * deceleration)


def _uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(rng.uniform(low, high)) if high > low else float(low)


def sample_scenario(config: LaneChangeConfig, rng: np.random.Generator, vehicle_length: float) -> Scenario:
    """Draw one initial state.

    :param config: a validated env config.
    :param rng: the env's random generator (the only source of randomness).
    :param vehicle_length: vehicle length L [m].
    :raises ValueError: when the configured ranges admit no feasible gap.
    """
    fixed: Mapping[str, Any] = config["initial_condition"] or {}
    v_low, v_high = config["initial_speed_range"]
    d0 = config["minimum_distance"]
    b = config["feasibility_deceleration"]
    ego_lane = config["ego_lane"]
    target_lane = config["target_lane"]

    def speed(key: str) -> float:
        return float(fixed[key]) if key in fixed else _uniform(rng, v_low, v_high)

    v_ego = speed("ego_speed")
    v_leader = speed("leader_speed")
    v_target_leader = speed("target_leader_speed")
    v_target_follower = speed("target_follower_speed")

    # Leader: the ego enters t_e after the leader (section IV.A). When no t_e in range is feasible the
    # free speeds are redrawn (rejection sampling, as for the gap below).
    te_low, te_high = config["entry_delay_range"]
    for _ in range(0 if config.get("stalled_vehicle") is not None else 1000):
        min_leader_distance = feasible_distance(v_ego, v_leader, vehicle_length, d0, b)
        t_min = min_leader_distance / v_leader
        if t_min <= te_high or "leader_distance" in fixed or "entry_delay" in fixed:
            break
        if "ego_speed" in fixed and "leader_speed" in fixed:
            break
        if "ego_speed" not in fixed:
            v_ego = _uniform(rng, v_low, v_high)
        if "leader_speed" not in fixed:
            v_leader = _uniform(rng, v_low, v_high)
    stalled = config.get("stalled_vehicle")
    if stalled is not None:
        # the leader is a stopped car at a distance drawn in distance_range
        v_leader = 0.0
        leader_distance = _uniform(rng, *stalled["distance_range"])
        entry_delay = math.nan
    elif "leader_distance" in fixed:
        leader_distance = float(fixed["leader_distance"])
        entry_delay = math.nan
    else:
        if "entry_delay" in fixed:
            entry_delay = float(fixed["entry_delay"])
        elif t_min > te_high:
            raise ValueError(
                f"config 'entry_delay_range' {config['entry_delay_range']!r}: a leader at {v_leader:.1f} m/s "
                f"and an ego at {v_ego:.1f} m/s need t_e >= {t_min:.2f} s to start without a forced crash"
            )
        else:
            entry_delay = _uniform(rng, max(te_low, t_min), te_high)
        leader_distance = v_leader * entry_delay

    # The selected gap in the target lane. A sampled length is restricted to its feasible part; when
    # no length in range is feasible the gap's free speeds are redrawn (rejection sampling: the
    # paper's distribution conditioned on feasibility). Values fixed by ``initial_condition`` are
    # taken as given.
    g_low, g_high = config["gap_length_range"]
    if "gap_length" in fixed:
        gap_length = float(fixed["gap_length"])
    else:
        for _ in range(1000):
            min_gap = feasible_distance(v_target_follower, v_target_leader, vehicle_length, d0, b)
            if min_gap <= g_high or ("target_leader_speed" in fixed and "target_follower_speed" in fixed):
                break
            if "target_leader_speed" not in fixed:
                v_target_leader = _uniform(rng, v_low, v_high)
            if "target_follower_speed" not in fixed:
                v_target_follower = _uniform(rng, v_low, v_high)
        if min_gap > g_high:
            raise ValueError(
                f"config 'gap_length_range' {config['gap_length_range']!r}: a target follower at "
                f"{v_target_follower:.1f} m/s behind a target leader at {v_target_leader:.1f} m/s needs "
                f"a gap of at least {min_gap:.1f} m"
            )
        gap_length = _uniform(rng, max(g_low, min_gap), g_high)
    gap_offset = (
        float(fixed["gap_offset"]) if "gap_offset" in fixed else _uniform(rng, *config["gap_offset_range"])
    )

    vehicles = [
        VehicleSpec(EGO, ego_lane, 0.0, v_ego),
        VehicleSpec(LEADER if stalled is None else STALLED, ego_lane, leader_distance, v_leader),
        VehicleSpec(TARGET_LEADER, target_lane, gap_offset + gap_length / 2, v_target_leader),
        VehicleSpec(TARGET_FOLLOWER, target_lane, gap_offset - gap_length / 2, v_target_follower),
    ]

    # Other traffic: chains that grow away from the scenario's core vehicles. Each chain holds
    # [lane, direction (+1 ahead, -1 behind), last x, last speed]; a further lane's chain starts
    # empty (last x None) at a random point near the ego.
    chains: list[list[Any]] = [
        [ego_lane, +1, leader_distance, v_leader],
        [target_lane, +1, vehicles[2].x, v_target_leader],
        [target_lane, -1, vehicles[3].x, v_target_follower],
    ]
    far_lane = 2 * target_lane - ego_lane
    cut_in = config["cut_in"]
    if cut_in is not None:
        # The cut-in vehicle drives beside the gap in the lane beyond it, at the gap's mean speed.
        x = gap_offset + _uniform(rng, *cut_in["offset_range"])
        v = (v_target_leader + v_target_follower) / 2
        vehicles.append(VehicleSpec(CUT_IN, far_lane, x, v))
        chains += [[far_lane, +1, x, v], [far_lane, -1, x, v]]
    for lane in range(config["lanes_count"]):
        if lane not in (ego_lane, target_lane) and not (lane == far_lane and cut_in is not None):
            chains.append([lane, +1, None, None])
    h_low, h_high = config["traffic_headway_range"]
    while len(vehicles) < config["vehicles_count"] + 1:
        chain = chains[int(rng.integers(len(chains)))]
        lane, direction, last_x, last_v = chain
        v = _uniform(rng, v_low, v_high)
        headway = _uniform(rng, h_low, h_high)
        if last_x is None:
            x = _uniform(rng, -100.0, 0.0)
        elif direction > 0:  # the new vehicle drives ahead of the chain's last one
            distance = max(
                vehicle_length + last_v * headway, feasible_distance(last_v, v, vehicle_length, d0, b)
            )
            x = last_x + distance
        else:  # the new vehicle drives behind
            distance = max(vehicle_length + v * headway, feasible_distance(v, last_v, vehicle_length, d0, b))
            x = last_x - distance
        chain[2], chain[3] = x, v
        vehicles.append(VehicleSpec(OTHER, lane, x, v))
    if config["traffic_time_headway_range"] is not None:
        t_low, t_high = config["traffic_time_headway_range"]
        vehicles = [
            spec if spec.role in (EGO, STALLED) else replace(spec, time_headway=_uniform(rng, t_low, t_high))
            for spec in vehicles
        ]
    return Scenario(tuple(vehicles), entry_delay)
