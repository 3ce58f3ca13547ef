"""The paper's reward functions, eq. (4)-(13), as pure functions of floats.

Conventions (see ``docs/paper-mapping.md``):

- Distances are centre-to-centre along the lane [m]: ``dx_leader = x_leader - x_ego``,
  ``dx_target = x_target_leader - x_ego`` and ``dx_follow = x_ego - x_target_follower`` (positive when
  the follower is behind the ego).
- Weights are non-negative; each penalty carries its minus sign explicitly, as eq. (8), (9), (11)
  and (12) print it.
- Eq. (4) prints no signs and ``|d_ego - x_leader - x_ego|``. We read its first line as
  ``-w1 |d_ego - (x_leader - x_ego)| - w2 |v_ego - v_leader|`` (the car-following penalty of
  eq. (8)-(9)) and its second as ``w3 (d_gap - d_target) - w4 |v_ego - v_target|``: the text says a
  lane change should be preferred when "the gap d_gap is big enough", so the reward must grow with
  the margin of the available gap over the required one.

:func:`reward_terms` evaluates every term for one control step (the env's ``info["rewards"]``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from highway_lc_hrl.envs.observation import Measurements


def desired_following_distance(
    v_ego: float, reaction_time: float, braking_deceleration: float, safety_threshold: float
) -> float:
    """Eq. (6): ``d_ego = v_ego tau + v_ego^2 / (2 a) + d_t`` [m].

    :param v_ego: ego speed [m/s].
    :param reaction_time: tau [s].
    :param braking_deceleration: a [m/s^2], > 0.
    :param safety_threshold: d_t [m].
    """
    return v_ego * reaction_time + v_ego * v_ego / (2.0 * braking_deceleration) + safety_threshold


def desired_target_distance(
    v_ego: float,
    dx_target: float,
    v_target: float,
    lane_change_duration: float,
    reaction_time: float,
    minimum_distance: float,
) -> float:
    """Eq. (5): ``d_target = v_ego t + (x_target - x_ego) + tau (v_target - v_ego) + d_0`` [m].

    :param v_ego: ego speed [m/s].
    :param dx_target: ``x_target - x_ego``, the distance to the target-lane leader [m].
    :param v_target: target-lane leader speed [m/s].
    :param lane_change_duration: t, the total time of the lane change [s].
    :param reaction_time: tau [s].
    :param minimum_distance: d_0 [m].
    """
    return v_ego * lane_change_duration + dx_target + reaction_time * (v_target - v_ego) + minimum_distance


def decision_reward(
    decision: int,
    *,
    d_ego: float,
    dx_leader: float,
    v_ego: float,
    v_leader: float,
    d_target: float,
    d_gap: float,
    v_target: float,
    weights: tuple[float, float, float, float] | list[float],
) -> float:
    """Eq. (4): r_safe for a decision ``a_I`` (0: not now, 1: now).

    :param decision: a_I, 0 or 1.
    :param d_ego: desired following distance, eq. (6) [m].
    :param dx_leader: ``x_leader - x_ego`` [m].
    :param v_ego: ego speed [m/s].
    :param v_leader: leader speed [m/s].
    :param d_target: desired distance in the target lane, eq. (5) [m].
    :param d_gap: the target gap, ``x_target_leader - x_target_follower`` [m].
    :param v_target: target-lane leader speed [m/s].
    :param weights: (w1, w2, w3, w4) [1/m, s/m, 1/m, s/m], non-negative.
    """
    w1, w2, w3, w4 = weights
    if decision == 0:
        return -w1 * abs(d_ego - dx_leader) - w2 * abs(v_ego - v_leader)
    if decision == 1:
        return w3 * (d_gap - d_target) - w4 * abs(v_ego - v_target)
    raise ValueError(f"decision must be 0 or 1, got {decision!r}")


def car_following_distance_reward(dx_leader: float, d_ego: float, w_dis: float) -> float:
    """Eq. (8): ``R_dis = -w_dis |x_leader - x_ego - d_ego|``.

    :param dx_leader: ``x_leader - x_ego`` [m].
    :param d_ego: desired distance to the leader, eq. (6) [m].
    :param w_dis: weight [1/m].
    """
    return -w_dis * abs(dx_leader - d_ego)


def speed_difference_reward(v_ego: float, v_reference: float, w_dv: float) -> float:
    """Eq. (9) with ``v_reference = v_leader`` (and eq. (12) with ``min(v_leader, v_target)``).

    :param v_ego: ego speed [m/s].
    :param v_reference: the speed to match [m/s].
    :param w_dv: weight [s/m].
    """
    return -w_dv * abs(v_ego - v_reference)


def car_following_reward(
    dx_leader: float, d_ego: float, v_ego: float, v_leader: float, weights: tuple[float, float] | list[float]
) -> tuple[float, float, float]:
    """Eq. (10): ``R_C = R_dis + R_dv``.

    :param dx_leader: ``x_leader - x_ego`` [m].
    :param d_ego: desired distance, eq. (6) [m].
    :param v_ego: ego speed [m/s].
    :param v_leader: leader speed [m/s].
    :param weights: (w_dis, w_dv) [1/m, s/m].
    :return: (R_dis, R_dv, R_C).
    """
    w_dis, w_dv = weights
    r_dis = car_following_distance_reward(dx_leader, d_ego, w_dis)
    r_dv = speed_difference_reward(v_ego, v_leader, w_dv)
    return r_dis, r_dv, r_dis + r_dv


def gap_distance_reward(
    dx_leader: float, dx_target: float, dx_follow: float, w_dis: float, follower_present: bool = True
) -> float:
    """Eq. (11): ``r_dis = -w_dis |min(dx_leader, dx_target) - dx_follow|``.

    Zero when the ego sits midway between the target follower and the closer of its leader and the
    target leader. Without a (perceived) target follower there is no "middle" to aim at and the term
    is 0: reading the missing follower as one far behind would pull the ego backwards, towards the
    middle of a gap hundreds of metres long.

    :param dx_leader: ``x_leader - x_ego`` [m].
    :param dx_target: ``x_target_leader - x_ego`` [m].
    :param dx_follow: ``x_ego - x_target_follower`` [m].
    :param w_dis: weight [1/m].
    :param follower_present: whether a target follower is perceived.
    """
    if not follower_present:
        return 0.0
    return -w_dis * abs(min(dx_leader, dx_target) - dx_follow)


def gap_adjustment_reward(
    dx_leader: float,
    dx_target: float,
    dx_follow: float,
    v_ego: float,
    v_leader: float,
    v_target: float,
    weights: tuple[float, float] | list[float],
    follower_present: bool = True,
) -> tuple[float, float, float]:
    """Eq. (11)-(13): ``R_A = r_dis + R_dv`` with ``R_dv = -w_dv |v_ego - min(v_leader, v_target)|``.

    :param dx_leader: ``x_leader - x_ego`` [m].
    :param dx_target: ``x_target_leader - x_ego`` [m].
    :param dx_follow: ``x_ego - x_target_follower`` [m].
    :param v_ego: ego speed [m/s].
    :param v_leader: leader speed [m/s].
    :param v_target: target-lane leader speed [m/s].
    :param weights: (w_dis, w_dv) [1/m, s/m].
    :param follower_present: whether a target follower is perceived (see :func:`gap_distance_reward`).
    :return: (r_dis, R_dv, R_A).
    """
    w_dis, w_dv = weights
    r_dis = gap_distance_reward(dx_leader, dx_target, dx_follow, w_dis, follower_present)
    r_dv = speed_difference_reward(v_ego, min(v_leader, v_target), w_dv)
    return r_dis, r_dv, r_dis + r_dv


def comfort_reward(
    acceleration: float, previous_acceleration: float, weights: tuple[float, float] | list[float]
) -> float:
    """Comfort penalty (not an equation of the paper; its text asks the modules to keep "the
    acceleration of ego vehicle within a comfortable range"): ``-w_a a^2 - w_j (a - a_prev)^2``.

    The previous command is part of the observation (``a_ego``), so the penalty keeps the task Markov.

    :param acceleration: this step's command a [m/s^2].
    :param previous_acceleration: the previous step's command [m/s^2].
    :param weights: (w_a [s^4/m^2], w_j [s^4/m^2]), non-negative.
    """
    w_a, w_j = weights
    change = acceleration - previous_acceleration
    return -w_a * acceleration * acceleration - w_j * change * change


def reward_terms(
    m: Measurements,
    config: Mapping[str, Any],
    manoeuvre_duration: float,
    previous_acceleration: float,
    crashed_now: bool,
    completed_now: bool,
) -> dict[str, float]:
    """Every reward term of eq. (4)-(13), the comfort term and the episode events, for one step.

    :param m: the relative state of eq. (1) after the step (true state).
    :param config: the env config (reward weights, ``reaction_time`` tau [s],
        ``braking_deceleration`` a [m/s^2], ``safety_threshold`` d_t [m], ``minimum_distance`` d_0
        [m], ``collision_reward``, ``lane_change_reward``).
    :param manoeuvre_duration: t of eq. (5) [s].
    :param previous_acceleration: the previous step's command [m/s^2].
    :param crashed_now: whether the ego crashed in this step.
    :param completed_now: whether the lane change completed in this step.
    :return: term name -> value (the equation of each in the comments).
    """
    tau, a, d_t, d0 = (
        float(config[k])
        for k in ("reaction_time", "braking_deceleration", "safety_threshold", "minimum_distance")
    )
    d_ego = desired_following_distance(m.v_ego, tau, a, d_t)
    cf_dis, cf_dv, r_c = car_following_reward(
        m.dx_leader, d_ego, m.v_ego, m.v_leader, config["car_following_reward_weights"]
    )
    ga_dis, ga_dv, r_a = gap_adjustment_reward(
        m.dx_leader,
        m.dx_target,
        m.dx_follow,
        m.v_ego,
        m.v_leader,
        m.v_target,
        config["gap_adjustment_reward_weights"],
        m.follower_present,
    )
    d_target = desired_target_distance(m.v_ego, m.dx_target, m.v_target, manoeuvre_duration, tau, d0)
    common = {
        "d_ego": d_ego,
        "dx_leader": m.dx_leader,
        "v_ego": m.v_ego,
        "v_leader": m.v_leader,
        "d_target": d_target,
        "d_gap": m.d_gap,
        "v_target": m.v_target,
        "weights": config["decision_reward_weights"],
    }
    comfort = comfort_reward(m.a_ego, previous_acceleration, config["comfort_reward_weights"])
    return {
        "car_following_distance": cf_dis,  # eq. (8)
        "car_following_speed": cf_dv,  # eq. (9)
        "car_following": r_c,  # eq. (10)
        "gap_adjustment_distance": ga_dis,  # eq. (11)
        "gap_adjustment_speed": ga_dv,  # eq. (12)
        "gap_adjustment": r_a,  # eq. (13)
        "desired_following_distance": d_ego,  # eq. (6)
        "desired_target_distance": d_target,  # eq. (5)
        "decision_not_now": decision_reward(0, **common),  # eq. (4), a_I = 0
        "decision_now": decision_reward(1, **common),  # eq. (4), a_I = 1
        "comfort": comfort,  # not in the paper, see comfort_reward
        "collision": float(config["collision_reward"]) if crashed_now else 0.0,
        "lane_change": float(config["lane_change_reward"]) if completed_now else 0.0,
    }


# ---------------------------------------------------------------------- highway-lane-change-v0
def high_speed_reward(forward_speed: float, speed_range: tuple[float, float]) -> float:
    """highway-env's ``high_speed_reward`` term: the forward speed mapped linearly from
    ``speed_range`` [m/s] onto [0, 1] and clipped (``HighwayEnv._rewards``).

    :param forward_speed: ``v cos(heading)`` [m/s].
    :param speed_range: (speed worth 0, speed worth 1) [m/s].
    """
    low, high = speed_range
    return min(max((forward_speed - low) / (high - low), 0.0), 1.0)


def right_lane_reward(lane: int, lanes_count: int) -> float:
    """highway-env's ``right_lane_reward`` term: the lane number over the rightmost one's (lane 0
    is the leftmost), 0 on a one-lane road."""
    return lane / max(lanes_count - 1, 1)


def highway_env_reward(
    collision: float, right_lane: float, high_speed: float, on_road: float, weights: Mapping[str, Any]
) -> float:
    """highway-env's own ``HighwayEnv._reward`` of one step, from its terms (each in [0, 1]):
    ``collision_reward c + right_lane_reward r + high_speed_reward s``, mapped from
    ``[collision_reward, high_speed_reward + right_lane_reward]`` onto [0, 1] when
    ``normalize_reward``, times ``on_road``.

    :param weights: the config (its ``collision_reward``, ``right_lane_reward``,
        ``high_speed_reward`` and ``normalize_reward``).
    """
    w_c, w_r, w_s = (
        float(weights[k]) for k in ("collision_reward", "right_lane_reward", "high_speed_reward")
    )
    reward = w_c * collision + w_r * right_lane + w_s * high_speed
    if weights["normalize_reward"]:
        reward = (reward - w_c) / ((w_s + w_r) - w_c)
    return reward * on_road
