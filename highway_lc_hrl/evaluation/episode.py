"""The metrics of one episode (:class:`EpisodeMetrics`) and their output: CSV rows and strict JSON.

Undefined values are NaN (e.g. the lane-change duration of an episode without a completed lane change);
a minimum TTC without any closing, laterally overlapping vehicle is ``inf``. :func:`json_safe` turns
both into what ``json.dumps(..., allow_nan=False)`` accepts.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class EpisodeMetrics:
    """The metrics of one episode (definitions in ``docs/paper-mapping.md`` (section "Evaluation metrics")).

    :param seed: the reset seed, if known.
    :param env_id: the env's registered id, if known.
    :param steps: env steps taken (decisions in the decision env).
    :param control_steps: control steps simulated.
    :param episode_length: simulated time [s] (control steps / policy_frequency).
    :param episode_return: sum of the rewards the env returned (undiscounted over env steps).
    :param terminated: the last step's ``terminated``.
    :param truncated: the last step's ``truncated``.
    :param collision: whether the ego crashed.
    :param reached_end: whether the ego's centre passed the end of the segment.
    :param lane_change_started: whether a lane-change execution started.
    :param lane_change_completed: whether the lane change completed.
    :param lane_change_success: completed and no collision.
    :param aborts: number of aborted lane-change executions.
    :param lane_change_start_time: time of the first execution start [s]; NaN if none.
    :param lane_change_duration: start of the execution that completed to its completion [s];
        NaN if not completed.
    :param lane_change_total_duration: first execution start to completion [s], aborted attempts
        included; NaN if not completed.
    :param time_to_complete: episode start to completion [s]; NaN if not completed.
    :param peak_lateral_acceleration: peak |lateral acceleration| [m/s^2].
    :param peak_lateral_jerk: peak |lateral jerk|, 0.5 s moving average [m/s^3].
    :param peak_longitudinal_deceleration: maximum braking [m/s^2] (positive; 0 if never braked).
    :param min_ttc: minimum TTC to a laterally overlapping vehicle [s]; ``inf`` if never closing.
    :param min_gap: minimum bumper-to-bumper gap to a laterally overlapping vehicle [m]; negative
        when footprints overlap; NaN if no vehicle ever overlapped laterally.
    :param min_centre_distance: minimum centre-to-centre distance to any vehicle [m].
    :param mean_speed: time-averaged ego speed [m/s].
    :param comfort_source: where the comfort peaks come from: ``telemetry`` (per frame, vehicle
        frame), ``frames`` or ``steps`` (recorder samples of the centre, road frame).
    :param safety_interval: median interval between the safety samples [s] (their resolution).
    :param at_fault_collision: the ego crashed and the fault rule
        (:mod:`highway_lc_hrl.safety.fault`) puts it at fault.
    :param collision_role: role of the vehicle the ego collided with ("" without a collision).
    :param collision_kind: ``front``, ``rear``, ``lateral`` or ``stopped_ego`` ("" without one).
    :param peak_longitudinal_jerk: peak |longitudinal jerk|, 0.5 s moving average of the derivative
        of the applied acceleration [m/s^3]; NaN if the episode is shorter than the window.
    :param peak_deceleration_2s: largest deceleration averaged over a 2 s window [m/s^2] (ISO 15622;
        0 if no window has a net deceleration); NaN if the episode is shorter than 2 s.
    :param hard_braking_2s: ``peak_deceleration_2s`` > 3.5 m/s^2.
    :param hard_braking_2s_demanded: hard braking, and the safety layer (guard, RSS proper response,
        emergency brake) acted within every 2 s window above 3.5 m/s^2.
    :param traffic_collision: vehicles of the traffic crashed among themselves and the ego did not
        crash (highway-env stops a crashed vehicle where it is, so the wreck may block the lanes the
        ego needs: a failure the scenario made, not the agent).
    """

    seed: int | None
    env_id: str | None
    steps: int
    control_steps: int
    episode_length: float
    episode_return: float
    terminated: bool
    truncated: bool
    collision: bool
    reached_end: bool
    lane_change_started: bool
    lane_change_completed: bool
    lane_change_success: bool
    aborts: int
    lane_change_start_time: float
    lane_change_duration: float
    lane_change_total_duration: float
    time_to_complete: float
    peak_lateral_acceleration: float
    peak_lateral_jerk: float
    peak_longitudinal_deceleration: float
    min_ttc: float
    min_gap: float
    min_centre_distance: float
    mean_speed: float
    comfort_source: str
    safety_interval: float
    at_fault_collision: bool = False
    collision_role: str = ""
    collision_kind: str = ""
    peak_longitudinal_jerk: float = math.nan
    peak_deceleration_2s: float = math.nan
    hard_braking_2s: bool = False
    hard_braking_2s_demanded: bool = False
    traffic_collision: bool = False

    def as_row(self) -> dict[str, Any]:
        """Flat dict in field order, for a CSV row (NaN and inf kept as floats)."""
        return asdict(self)

    def as_json_dict(self) -> dict[str, Any]:
        """Strict-JSON dict (see :func:`json_safe`)."""
        result: dict[str, Any] = json_safe(asdict(self))
        return result


#: Column order of :meth:`EpisodeMetrics.as_row`.
CSV_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(EpisodeMetrics))


def json_safe(value: Any) -> Any:
    """Copy of a nested dict / list structure that ``json.dumps(..., allow_nan=False)`` accepts.

    NaN becomes ``None``; ``+inf`` / ``-inf`` become the strings ``"inf"`` / ``"-inf"``; numpy
    scalars become Python numbers; tuples become lists.

    :param value: the structure.
    """
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        if math.isnan(value):
            return None
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
    return value


def write_csv(path: str | Path, episodes: Iterable[EpisodeMetrics]) -> Path:
    """Write one row per episode (header :data:`CSV_FIELDS`; NaN as ``nan``, inf as ``inf``).

    :param path: output file.
    :param episodes: the episodes.
    :return: the path written.
    """
    out = Path(path)
    with out.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(CSV_FIELDS))
        writer.writeheader()
        for episode in episodes:
            writer.writerow(episode.as_row())
    return out
