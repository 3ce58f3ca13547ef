"""The state of eq. (1) as a highway-env ``ObservationType``, built without pandas.

Features, in order (``LaneChangeObservation.features``):

==============  =========================================================  ==========  =========
name            meaning                                                    unit        scale
==============  =========================================================  ==========  =========
``dx_leader``   ``x_leader - x_ego``, leader in the ego's lane              m           P
``dx_target``   ``x_target_leader - x_ego``, the target gap's front vehicle m           P
``dx_follow``   ``x_ego - x_target_follower``, the target gap's rear        m           P
``dv_leader``   ``v_leader - v_ego`` (the rate of change of ``dx_leader``)  m/s         V
``dv_target``   ``v_target_leader - v_ego``                                 m/s         V
``v_ego``       ego speed                                                   m/s         V
``a_ego``       ego acceleration command                                    m/s^2       A
``dv_follow``   ``v_ego - v_target_follower`` (only with                    m/s         V
                ``observe_follower_speed``; not in the paper)
==============  =========================================================  ==========  =========

The target gap is the gap the ego adjusts to while it adjusts (the chosen gap of the ``gaps``
decision space, held by its two vehicles: ``dx_follow`` is negative for a gap ahead of the ego,
``dx_target`` for a gap behind), and otherwise the gap beside the ego: its front (rear) vehicle is
the nearest target-lane vehicle ahead of (behind) the ego, found again every step, so that a
vehicle cutting in, or the ego moving past a vehicle, changes the gap observed
(:meth:`LaneChangeExecutor.observed_gap <highway_lc_hrl.safety.executor.LaneChangeExecutor.observed_gap>`).
In the ``paper`` decision space that is always the gap beside. At reset it is the scenario's
selected gap when the ego starts alongside it.

**Candidate gaps** (the decision layer's view in the ``gaps`` decision space: envs whose action has
a decision, ``candidate_gaps=True``): after the features above, five per candidate gap of the target
lane (:data:`~highway_lc_hrl.safety.gaps.CANDIDATES`, behind, beside, ahead;
:mod:`highway_lc_hrl.safety.gaps`), named ``<candidate>_<feature>``:

==============  =========================================================  ==========  =========
feature         meaning                                                    unit        scale
==============  =========================================================  ==========  =========
``exists``      1 if the candidate exists, else 0 (and its other features  -           1
                are 0)
``dx_front``    ``x_front - x_ego`` (P without a front vehicle)             m           P
``dx_rear``     ``x_ego - x_rear`` (P without a rear vehicle)               m           P
``dv_front``    ``v_front - v_ego`` (0 without a front vehicle)             m/s         V
``dv_rear``     ``v_ego - v_rear`` (0 without a rear vehicle)               m/s         V
==============  =========================================================  ==========  =========

The gap's length is ``dx_front + dx_rear`` and its centre's offset from the ego
``(dx_front - dx_rear) / 2``: both are linear in these two, so the network sees them.

Distances are centre to centre along the lane. With ``normalize`` (the
default) each feature is divided by its scale: P = ``perception_distance`` (300 m by default),
V = 40 m/s (highway-env's ``Vehicle.MAX_SPEED``), A = the largest magnitude in
``acceleration_range``.

A vehicle that is absent or farther than P reads as a vehicle at distance P driving at the ego's
speed: ``dx = P`` and ``dv = 0`` (for the follower: P behind).

Every observation lies in ``space()`` by construction: features are clipped to its bounds (which
only bites while the safety guard's emergency brake commands more than ``acceleration_range``
allows, or when sensor noise exceeds six standard deviations).

``noise_std`` (default 0) adds Gaussian sensor noise to every feature, with standard deviation
``noise_std`` times the feature's scale (so ``noise_std`` is in normalised units), drawn from the
env's random generator. Rewards and the env's execution rules keep using the true state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.observation import ObservationType
from highway_env.vehicle.kinematics import Vehicle

from highway_lc_hrl.safety.gaps import CANDIDATES, Gap

if TYPE_CHECKING:
    from highway_env.road.road import LaneIndex

    from highway_lc_hrl.envs.base import LaneChangeBaseEnv
    from highway_lc_hrl.safety.executor import LaneChangeExecutor

SPEED_SCALE = float(Vehicle.MAX_SPEED)  # [m/s]
#: Physical bound on |speed| used for the observation space [m/s]: highway-env lets a speed overshoot
#: MAX_SPEED by one integration step before clipping the acceleration.
SPEED_BOUND = SPEED_SCALE + 10.0

BASE_FEATURES: tuple[str, ...] = (
    "dx_leader",
    "dx_target",
    "dx_follow",
    "dv_leader",
    "dv_target",
    "v_ego",
    "a_ego",
)


#: The features of each candidate gap (see the module docstring).
GAP_FEATURES: tuple[str, ...] = ("exists", "dx_front", "dx_rear", "dv_front", "dv_rear")
#: The candidate-gap features, in observation order.
CANDIDATE_FEATURES: tuple[str, ...] = tuple(f"{c}_{f}" for c in CANDIDATES for f in GAP_FEATURES)


def candidate_gap_features(
    candidates: dict[str, Gap | None], s_ego: float, v_ego: float, perception_distance: float
) -> tuple[float, ...]:
    """The SI values of :data:`CANDIDATE_FEATURES` for the candidates of
    :func:`~highway_lc_hrl.safety.gaps.candidate_gaps`.

    :param candidates: candidate name -> gap (or ``None``).
    :param s_ego: the ego's longitudinal position [m].
    :param v_ego: the ego's speed [m/s].
    :param perception_distance: P [m], the distance read for an absent bounding vehicle.
    """
    values: list[float] = []
    for name in CANDIDATES:
        gap = candidates.get(name)
        if gap is None:
            values += [0.0] * len(GAP_FEATURES)
            continue
        front, rear = gap.front, gap.rear
        values += [
            1.0,
            perception_distance if front is None else front.s - s_ego,
            perception_distance if rear is None else s_ego - rear.s,
            0.0 if front is None else float(front.vehicle.speed) - v_ego,
            0.0 if rear is None else v_ego - float(rear.vehicle.speed),
        ]
    return tuple(values)


def _gap_feature(name: str) -> str:
    """The :data:`GAP_FEATURES` part of a candidate feature's name (``[side_]candidate_feature``)."""
    for candidate in CANDIDATES:
        marker = f"{candidate}_"
        if marker in name:
            return name.split(marker, 1)[1]
    raise ValueError(f"{name!r} is not a candidate-gap feature")


@dataclass(frozen=True, slots=True)
class Measurements:
    """The relative state of eq. (1) in SI units, plus what the rewards need.

    Distances [m] are centre to centre along the lane; an absent vehicle reads as described in the
    module docstring (``*_present`` tells which).
    """

    dx_leader: float
    dx_target: float
    dx_follow: float
    v_ego: float
    a_ego: float
    v_leader: float
    v_target: float
    v_follow: float
    leader_present: bool
    target_present: bool
    follower_present: bool
    #: SI values of :data:`CANDIDATE_FEATURES` (empty when the observation does not describe them).
    candidates: tuple[float, ...] = ()

    @property
    def dv_leader(self) -> float:
        """``v_leader - v_ego`` [m/s]."""
        return self.v_leader - self.v_ego

    @property
    def dv_target(self) -> float:
        """``v_target_leader - v_ego`` [m/s]."""
        return self.v_target - self.v_ego

    @property
    def dv_follow(self) -> float:
        """``v_ego - v_target_follower`` [m/s]."""
        return self.v_ego - self.v_follow

    @property
    def d_gap(self) -> float:
        """Length of the target gap, ``x_target_leader - x_target_follower`` [m]."""
        return self.dx_target + self.dx_follow


def measure(
    executor: LaneChangeExecutor,
    ego: Any,
    leader_lane: LaneIndex,
    perception: float,
    with_candidates: bool,
) -> tuple[Measurements, Any, Any]:
    """The relative state of eq. (1) from the executor's tracked vehicles (true state).

    :param executor: the episode's executor, refreshed after the step.
    :param ego: the ego vehicle.
    :param leader_lane: the lane whose front vehicle is the leader (the ego lane, the target lane
        once changed).
    :param perception: perception distance [m]; an absent vehicle reads as described in the
        module docstring.
    :param with_candidates: whether to describe the candidate gaps too.
    :return: (the measurements, the target gap's front vehicle or None, its rear vehicle or None).
    """
    v_ego = float(ego.speed)
    a_ego = float(getattr(ego, "acceleration_command", ego.action.get("acceleration", 0.0)))
    s_ego = executor.ego_state.s

    front, _ = executor.neighbours(leader_lane)
    dx_leader, v_leader, leader_present = perception, v_ego, False
    if front is not None and abs(front.s - s_ego) <= perception:
        dx_leader, v_leader, leader_present = front.s - s_ego, float(front.vehicle.speed), True

    gap = executor.observed_gap()
    dx_target, v_target, target_present = perception, v_ego, False
    if gap.front is not None:
        dx_target, v_target, target_present = gap.front.s - s_ego, float(gap.front.vehicle.speed), True
    dx_follow, v_follow, follower_present = perception, v_ego, False
    if gap.rear is not None:
        dx_follow, v_follow, follower_present = s_ego - gap.rear.s, float(gap.rear.vehicle.speed), True
    candidates: tuple[float, ...] = ()
    if with_candidates:
        candidates = candidate_gap_features(executor.candidates(), s_ego, v_ego, perception)
    measurements = Measurements(
        dx_leader=dx_leader,
        dx_target=dx_target,
        dx_follow=dx_follow,
        v_ego=v_ego,
        a_ego=a_ego,
        v_leader=v_leader,
        v_target=v_target,
        v_follow=v_follow,
        leader_present=leader_present,
        target_present=target_present,
        follower_present=follower_present,
        candidates=candidates,
    )
    front_vehicle = None if gap.front is None else gap.front.vehicle
    rear_vehicle = None if gap.rear is None else gap.rear.vehicle
    return measurements, front_vehicle, rear_vehicle


class LaneChangeObservation(ObservationType):
    """Observation of eq. (1) (+ ``a_ego``), see the module docstring.

    :param env: the lane-change env.
    :param normalize: divide each feature by its scale.
    :param perception_distance: P [m], the sensing range and the distance scale.
    :param observe_follower_speed: append ``dv_follow``.
    :param noise_std: sensor noise standard deviation, in units of each feature's scale.
    :param candidate_gaps: append the candidate-gap features (:data:`CANDIDATE_FEATURES`).
    :param candidate_sides: with ``candidate_gaps``, the sides whose candidates are described, each
        with its own :data:`CANDIDATE_FEATURES` prefixed by the side's name (``("left", "right")``
        in ``highway-lane-change-v0``); empty (the default): the target lane's only, unprefixed.
    """

    env: LaneChangeBaseEnv

    def __init__(
        self,
        env: LaneChangeBaseEnv,
        normalize: bool = True,
        perception_distance: float = 300.0,
        observe_follower_speed: bool = False,
        noise_std: float = 0.0,
        candidate_gaps: bool = False,
        candidate_sides: tuple[str, ...] = (),
        **kwargs: Any,
    ) -> None:
        super().__init__(env)
        self.normalize = normalize
        self.perception_distance = float(perception_distance)
        self.observe_follower_speed = observe_follower_speed
        self.noise_std = float(noise_std)
        self.candidate_gaps = bool(candidate_gaps)
        self.candidate_sides = tuple(candidate_sides)
        candidates: tuple[str, ...] = ()
        if candidate_gaps:
            candidates = (
                tuple(f"{side}_{name}" for side in self.candidate_sides for name in CANDIDATE_FEATURES)
                if self.candidate_sides
                else CANDIDATE_FEATURES
            )
        #: The candidate-gap features, in observation order.
        self.candidate_features = candidates
        self.features = BASE_FEATURES + (("dv_follow",) if observe_follower_speed else ()) + candidates
        low, high = env.config["acceleration_range"]
        self.acceleration_scale = max(abs(float(low)), abs(float(high)))
        p, v = self.perception_distance, SPEED_BOUND
        bounds = {
            "dx_leader": (-p, p),
            "dx_target": (-p, p),
            "dx_follow": (-p, p),
            "dv_leader": (-2 * v, 2 * v),
            "dv_target": (-2 * v, 2 * v),
            "v_ego": (-v, v),
            "a_ego": (float(low), float(high)),
            "dv_follow": (-2 * v, 2 * v),
        }
        for name in candidates:
            feature = _gap_feature(name)  # exists, dx_front, dx_rear, dv_front, dv_rear
            bounds[name] = (0.0, 1.0) if feature == "exists" else bounds[f"{feature[:2]}_leader"]
        self.scales = np.array([self._scale(name) for name in self.features], dtype=np.float64)
        raw_low = np.array([bounds[name][0] for name in self.features], dtype=np.float64)
        raw_high = np.array([bounds[name][1] for name in self.features], dtype=np.float64)
        # Noise can push a feature past its physical bound: widen the box by 6 standard deviations.
        raw_low = raw_low - 6.0 * self.noise_std * self.scales
        raw_high = raw_high + 6.0 * self.noise_std * self.scales
        if normalize:
            raw_low, raw_high = raw_low / self.scales, raw_high / self.scales
        self._low = raw_low.astype(np.float32)
        self._high = raw_high.astype(np.float32)

    def _scale(self, name: str) -> float:
        if name.endswith("_exists"):
            return 1.0
        if name in self.candidate_features:
            name = _gap_feature(name)
        if name.startswith("dx"):
            return self.perception_distance
        if name == "a_ego":
            return self.acceleration_scale
        return SPEED_SCALE

    def space(self) -> spaces.Box:
        """A ``Box`` of shape (7,) (+1 with ``observe_follower_speed``, +15 with ``candidate_gaps``),
        float32."""
        return spaces.Box(low=self._low, high=self._high, dtype=np.float32)

    def values(self, m: Measurements) -> list[float]:
        """The raw (SI) feature values of a measurement, in feature order."""
        row = [m.dx_leader, m.dx_target, m.dx_follow, m.dv_leader, m.dv_target, m.v_ego, m.a_ego]
        if self.observe_follower_speed:
            row.append(m.dv_follow)
        if self.candidate_gaps:
            row.extend(m.candidates)
        return row

    def observe(self) -> np.ndarray:
        """The current observation (float32)."""
        row = np.array(self.values(self.env.measurements), dtype=np.float64)
        if self.noise_std > 0:
            row += self.env.np_random.normal(0.0, self.noise_std, size=row.shape) * self.scales
        if self.normalize:
            row /= self.scales
        # Inside the box by construction: a_ego may exceed acceleration_range while the guard's
        # emergency brake acts, and noise may exceed its 6-sigma margin.
        return np.clip(row.astype(np.float32), self._low, self._high)

    def decode(self, observation: np.ndarray) -> dict[str, float]:
        """Feature name -> SI value of an observation this type produced.

        :param observation: shape ``(n_features,)``.
        :raises ValueError: for an observation of the wrong shape.
        """
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape != (len(self.features),):
            raise ValueError(
                f"observation must have shape ({len(self.features)},) with features {self.features}, "
                f"got shape {obs.shape}"
            )
        if self.normalize:
            obs = obs * self.scales
        return dict(zip(self.features, obs.tolist(), strict=True))
