"""Episode metrics (safety, comfort, lane-change timing) and their aggregation over episodes.

One module per layer, each usable on its own:

1. **Pure functions on numbers and arrays** (the definitions, testable on hand-built values):
   :mod:`~highway_lc_hrl.evaluation.safety_measures` (TTC, footprints, gaps, :func:`instant_safety`),
   :mod:`~highway_lc_hrl.evaluation.kinematics` (finite differences, the 0.5 s moving-average
   jerk, peaks, the 2 s mean deceleration and hard braking, time averages) and
   :mod:`~highway_lc_hrl.evaluation.stats` (Student t and Wilson intervals, from ``scipy.stats``).
2. **Recording one episode**: :mod:`~highway_lc_hrl.evaluation.recorder` (:class:`EpisodeRecorder`,
   :func:`run_episode`) produces an :class:`EpisodeMetrics` (:mod:`~highway_lc_hrl.evaluation.episode`,
   with its CSV and strict-JSON output).
3. **Aggregation**: :mod:`~highway_lc_hrl.evaluation.aggregate` (:func:`aggregate`,
   :func:`format_markdown_table`).

Every definition (units, resolution, which episodes a mean is taken over) is in
``docs/paper-mapping.md`` (section "Evaluation metrics"). ``highway_lc_hrl.metrics`` re-exports all of
this under its former name.
"""

from highway_lc_hrl.evaluation.aggregate import DEFAULT_TTC_THRESHOLD, aggregate, format_markdown_table
from highway_lc_hrl.evaluation.episode import CSV_FIELDS, EpisodeMetrics, json_safe, write_csv
from highway_lc_hrl.evaluation.kinematics import (
    HARD_BRAKING_WINDOW,
    ISO_HARD_BRAKING_DECELERATION,
    ISO_LATERAL_ACCELERATION,
    ISO_LATERAL_JERK,
    ISO_LONGITUDINAL_DECELERATION,
    JERK_WINDOW,
    finite_difference_acceleration,
    hard_braking_demanded,
    lateral_acceleration_from_positions,
    moving_average_jerk,
    peak_abs,
    peak_deceleration,
    peak_windowed_deceleration,
    time_average,
    windowed_mean_deceleration,
)
from highway_lc_hrl.evaluation.recorder import EpisodeRecorder, Policy, run_episode
from highway_lc_hrl.evaluation.safety_measures import (
    SafetySample,
    VehicleState,
    footprint_half_extents,
    instant_safety,
    lateral_overlap,
    longitudinal_gap,
    time_to_collision,
)
from highway_lc_hrl.evaluation.stats import (
    MeanEstimate,
    PairedComparison,
    mean_confidence_interval,
    paired_binary_comparison,
    student_t_quantile,
    wilson_interval,
)

__all__ = [
    "CSV_FIELDS",
    "DEFAULT_TTC_THRESHOLD",
    "HARD_BRAKING_WINDOW",
    "ISO_HARD_BRAKING_DECELERATION",
    "ISO_LATERAL_ACCELERATION",
    "ISO_LATERAL_JERK",
    "ISO_LONGITUDINAL_DECELERATION",
    "JERK_WINDOW",
    "EpisodeMetrics",
    "EpisodeRecorder",
    "MeanEstimate",
    "PairedComparison",
    "Policy",
    "SafetySample",
    "VehicleState",
    "aggregate",
    "finite_difference_acceleration",
    "footprint_half_extents",
    "format_markdown_table",
    "hard_braking_demanded",
    "instant_safety",
    "json_safe",
    "lateral_acceleration_from_positions",
    "lateral_overlap",
    "longitudinal_gap",
    "mean_confidence_interval",
    "moving_average_jerk",
    "paired_binary_comparison",
    "peak_abs",
    "peak_deceleration",
    "peak_windowed_deceleration",
    "run_episode",
    "student_t_quantile",
    "time_average",
    "time_to_collision",
    "wilson_interval",
    "windowed_mean_deceleration",
    "write_csv",
]
