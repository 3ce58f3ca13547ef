"""Default longitudinal policies of the decision env (used until learned modules exist).

A longitudinal policy is any callable ``observation -> acceleration`` [m/s^2] (a float or an
array of shape (1,)); the decision env validates its output against ``acceleration_range``.
These defaults read the observation through the env's :class:`LaneChangeObservation` and saturate
their command at the action bounds (a physical actuator limit, documented here, not a hidden clip).

- :class:`IDMFollowingPolicy` (decision 0): the Intelligent Driver Model whose desired gap is the
  paper's desired distance ``d_ego`` of eq. (6) (so that it drives towards the car-following
  reward's optimum), desired speed ``speed_limit``.
- :class:`GapSeekingPolicy` (a gap decision): a proportional-derivative law towards the target of
  eq. (11)-(12) (midway between the target follower and the closer of the two leaders, at speed
  ``min(v_leader, v_target)``), never exceeding the IDM acceleration towards the leader it still
  follows. It reads an unperceived vehicle as the observation encodes it (at the perception
  distance, at the ego's speed), as eq. (11)-(12)'s reward does; the ``gap-acceptance`` baseline
  has its own adjustment law, which does not
  (:meth:`~highway_lc_hrl.envs.gap_acceptance.GapAcceptancePolicy.adjustment`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from highway_lc_hrl.envs.rewards import desired_following_distance
from highway_lc_hrl.vehicle.laws import idm_acceleration, idm_desired_gap

if TYPE_CHECKING:
    from highway_lc_hrl.envs.base import LaneChangeBaseEnv

#: IDM parameters of the default policies.
IDM_MAX_ACCELERATION = 2.0  # [m/s^2]
IDM_COMFORT_DECELERATION = 3.0  # [m/s^2]
IDM_DELTA = 4.0


class _EnvPolicy:
    def __init__(self, env: LaneChangeBaseEnv) -> None:
        self.env = env

    def saturate(self, a: float) -> float:
        """``a`` [m/s^2] within the env's ``acceleration_range`` (the actuator's bounds)."""
        low, high = self.env.config["acceleration_range"]
        return min(max(a, float(low)), float(high))

    def desired_distance(self, v: float) -> float:
        """Eq. (6)'s desired distance ``d_ego`` [m] at speed ``v`` [m/s], with the env's ``tau``,
        ``a`` and ``d_t``: the equilibrium gap of :meth:`follow`."""
        c = self.env.config
        return desired_following_distance(
            v, float(c["reaction_time"]), float(c["braking_deceleration"]), float(c["safety_threshold"])
        )

    def follow(self, f: Mapping[str, float]) -> float:
        """IDM towards the leader with eq. (6)'s desired distance as equilibrium gap [m/s^2],
        unsaturated.

        :param f: :meth:`LaneChangeObservation.decode` output (SI units).
        """
        c = self.env.config
        v = f["v_ego"]
        length = float(self.env.vehicle.LENGTH)
        d_ego = self.desired_distance(v)
        desired_speed = float(c["speed_limit"] or 40.0)
        perception = float(c["observation"]["perception_distance"])
        if f["dx_leader"] >= perception:
            return idm_acceleration(v, desired_speed, None, 0.0, IDM_MAX_ACCELERATION, IDM_DELTA)
        # IDM with eq. (6)'s gap as equilibrium gap, s* floored at 0 and the gap at 0.1 m.
        s_star = idm_desired_gap(
            v, -f["dv_leader"], max(d_ego - length, 0.0), IDM_MAX_ACCELERATION, IDM_COMFORT_DECELERATION
        )
        gap = max(f["dx_leader"] - length, 0.1)
        return idm_acceleration(v, desired_speed, gap, max(s_star, 0.0), IDM_MAX_ACCELERATION, IDM_DELTA)


class IDMFollowingPolicy(_EnvPolicy):
    """Car following by IDM with the desired gap of eq. (6). Callable ``observation -> [m/s^2]``.

    :param env: the env whose observations it reads (its ``observation_type`` decodes them).
    """

    def __call__(self, observation: Any) -> float:
        return self.command(self.env.observation_type.decode(observation))

    def command(self, f: Mapping[str, float]) -> float:
        """The policy's command [m/s^2] for decoded features: :meth:`follow`, saturated.

        :param f: :meth:`LaneChangeObservation.decode` output (SI units).
        """
        return self.saturate(self.follow(f))


class GapSeekingPolicy(_EnvPolicy):
    """Gap adjustment towards the target of eq. (11)-(12). Callable ``observation -> [m/s^2]``.

    ``a = k_p e + k_v (min(v_leader, v_target) - v_ego)`` with the position error
    ``e = (min(dx_leader, dx_target) - dx_follow) / 2`` [m], capped by the car-following IDM.

    :param env: the env whose observations it reads.
    :param position_gain: k_p [1/s^2].
    :param speed_gain: k_v [1/s].
    """

    def __init__(self, env: LaneChangeBaseEnv, position_gain: float = 0.05, speed_gain: float = 0.6) -> None:
        super().__init__(env)
        self.position_gain = position_gain
        self.speed_gain = speed_gain

    def __call__(self, observation: Any) -> float:
        f = self.env.observation_type.decode(observation)
        v_leader = f["v_ego"] + f["dv_leader"]
        v_target = f["v_ego"] + f["dv_target"]
        error = (min(f["dx_leader"], f["dx_target"]) - f["dx_follow"]) / 2.0
        a = self.position_gain * error + self.speed_gain * (min(v_leader, v_target) - f["v_ego"])
        return self.saturate(min(a, self.follow(f)))
