"""The typed view of the config table: what each key of ``env.unwrapped.config`` holds.

:class:`LaneChangeConfig` is a ``TypedDict`` of every key of
:func:`~highway_lc_hrl.envs.config.default_config`, with the type a valid config holds there (after
:func:`~highway_lc_hrl.envs.validation.validate_config`); :class:`FlatLaneChangeConfig` adds the keys
of ``flat-lane-change-v0``. The env's config stays highway-env's plain dict; the type checker reads
it through this view, so ``env.config["duration"]`` is a ``float`` without a cast. Units and ranges
are those of :data:`~highway_lc_hrl.envs.config.LANE_CHANGE_KEYS` and
:data:`~highway_lc_hrl.envs.config.BOUNDS` (a test checks that the view, the table and the
defaults agree key for key).

A ``float`` key may hold an ``int`` (the numeric tower); a ``[min, max]`` range is a list or tuple.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypedDict

__all__ = [
    "ActionConfig",
    "FlatLaneChangeConfig",
    "HighwayLaneChangeConfig",
    "LaneChangeConfig",
    "ObservationConfig",
    "RssConfig",
    "SafetyGuardConfig",
]


class ObservationConfig(TypedDict):
    """``config["observation"]``."""

    type: str
    normalize: bool
    perception_distance: float  # [m]
    observe_follower_speed: bool
    noise_std: float  # [feature scales]


class ActionConfig(TypedDict):
    """``config["action"]``."""

    type: str


class SafetyGuardConfig(TypedDict):
    """``config["safety_guard"]``: the guard's IDM bound and emergency brake."""

    time_headway: float  # [s] T
    minimum_gap: float  # [m] s_0
    comfort_deceleration: float  # [m/s^2] b
    emergency_deceleration: float  # [m/s^2]


class RssConfig(TypedDict):
    """``config["rss"]``: the RSS parameters."""

    response_time: float  # [s] rho
    max_acceleration: float  # [m/s^2]
    min_braking: float  # [m/s^2]
    max_braking: float  # [m/s^2]
    lateral_fluctuation_margin: float  # [m] mu
    lateral_max_acceleration: float  # [m/s^2]
    lateral_min_braking: float  # [m/s^2]


#: A stress event's dict (``leader_brake``, ``cut_in``, ...; keys in ``EVENT_KEYS``), or ``None``: off.
EventConfig = Mapping[str, Any] | None


class LaneChangeConfig(TypedDict):
    """Every key of the lane-change envs' config (see the module docstring)."""

    # highway-env's keys
    observation: ObservationConfig
    action: ActionConfig
    simulation_frequency: int  # [Hz]
    policy_frequency: int  # [Hz]
    other_vehicles_type: str
    traffic_lane_changes: bool
    screen_width: int  # [px]
    screen_height: int  # [px]
    centering_position: Sequence[float]
    scaling: float  # [px/m]
    show_trajectories: bool
    render_agent: bool
    offscreen_rendering: bool | None
    manual_control: bool
    real_time_rendering: bool
    neighbour_vehicles_connected_lanes: bool
    # road
    segment_length: float  # [m]
    lanes_count: int
    lane_width: float  # [m]
    ego_lane: int
    target_lane: int
    speed_limit: float | None  # [m/s]
    # traffic and initial state
    vehicles_count: int
    initial_speed_range: Sequence[float]  # [m/s]
    entry_delay_range: Sequence[float]  # [s]
    gap_length_range: Sequence[float]  # [m]
    gap_offset_range: Sequence[float]  # [m]
    traffic_headway_range: Sequence[float]  # [s]
    traffic_time_headway_range: Sequence[float] | None  # [s]
    feasibility_deceleration: float  # [m/s^2]
    initial_condition: Mapping[str, float] | None
    # stress events
    leader_brake: EventConfig
    gap_closing: EventConfig
    cut_in: EventConfig
    cut_in_front: EventConfig
    aggressive_follower: EventConfig
    execution_brake: EventConfig
    stalled_vehicle: EventConfig
    stress_mix: EventConfig
    mirror_lanes: bool
    # episode
    duration: float  # [s]
    terminate_on_lane_change: bool
    # control
    acceleration_range: Sequence[float]  # [m/s^2]
    decision_period: int  # [control steps]
    decision_space: Literal["gaps", "paper"]
    withdraw_on_decision: bool
    gap_selection: Literal["every_decision", "held"]
    initial_gap: Literal["random", "behind", "beside", "ahead"]
    jerk_limit: float | None  # [m/s^3]
    guard_jerk_limit: float | None  # [m/s^3]
    guard_braking_onset: bool
    deceleration_limit: float | None  # [m/s^2]
    emergency_release: bool
    lane_change_duration: float | None  # [s]
    abort_unsafe_lane_change: bool
    lateral_acceleration_limit: float | None  # [m/s^2]
    lane_change_retime_tolerance: float | None  # [-]
    stationary_queue_gap: float | None  # [m]
    queue_creep_speed: float | None  # [m/s]
    pull_out_gap: float | None  # [m]
    start_braking_prediction: bool
    gap_speed_match: float | None  # [m/s^2]
    gap_alignment: float | None  # [m/s^2]
    gap_commitment: bool
    lane_change_time_gap: float  # [s]
    safety_guard: SafetyGuardConfig | None
    # safety layer
    rss: RssConfig | None
    prediction_horizon: float  # [s]
    far_lane_caution: bool
    # desired distances, eq. (5)-(6)
    reaction_time: float  # [s]
    braking_deceleration: float  # [m/s^2]
    safety_threshold: float  # [m]
    minimum_distance: float  # [m]
    # rewards
    car_following_reward_weights: Sequence[float]
    gap_adjustment_reward_weights: Sequence[float]
    decision_reward_weights: Sequence[float]
    comfort_reward_weights: Sequence[float]
    collision_reward: float
    lane_change_reward: float
    gamma: float
    # simulation and logging
    fast_simulation: bool
    record_trajectory: bool


class FlatLaneChangeConfig(LaneChangeConfig):
    """The config of ``flat-lane-change-v0``: :class:`LaneChangeConfig` plus its own keys."""

    target_lane_reward: float
    time_penalty: float  # [1/s]
    target_speeds: Sequence[float]  # [m/s]


class HighwayLaneChangeConfig(LaneChangeConfig):
    """The config of ``highway-lane-change-v0``: :class:`LaneChangeConfig` plus highway-env's
    highway keys (:data:`~highway_lc_hrl.envs.highway.HIGHWAY_KEYS`)."""

    vehicles_density: float
    ego_spacing: float
    initial_lane_id: int | None
    ego_speed: float  # [m/s]
    road_length: float  # [m]
    right_lane_reward: float
    high_speed_reward: float
    reward_speed_range: Sequence[float]  # [m/s]
    normalize_reward: bool
