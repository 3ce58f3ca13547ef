"""The report's markdown: numbers, rates and means as text, the per-scenario and matrix tables.

Pure formatting of ``metrics.json`` summaries (:mod:`highway_lc_hrl.evaluation.aggregate`); no
evaluation runs here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

#: The scenarios in the order of the tables' columns.
SCENARIO_ORDER = (
    "nominal",
    "dense",
    "leader-hard-brake",
    "gap-closing",
    "cut-in",
    "cut-in-front",
    "aggressive-follower",
    "leader-brake-during-lane-change",
    "stalled-vehicle",
    "mixed",
    "sensor-noise",
    "slow-traffic",
    "lane-changing-traffic",
)


def num_text(value: Any, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if value == "inf":
        return "inf"
    return f"{float(value):.{digits}g}"


def rate_text(entry: Mapping[str, Any]) -> str:
    if entry["estimate"] is None:
        return "n/a"
    return (
        f"{100 * entry['estimate']:.1f} [{100 * entry['ci_low']:.1f}, {100 * entry['ci_high']:.1f}]"
        if entry["ci_low"] is not None
        else f"{100 * entry['estimate']:.1f}"
    )


def mean_text(entry: Mapping[str, Any], with_ci: bool = True) -> str:
    if entry["estimate"] is None:
        return "n/a"
    text = num_text(entry["estimate"])
    if with_ci and entry["ci_low"] is not None:
        text += f" [{num_text(entry['ci_low'])}, {num_text(entry['ci_high'])}]"
    return text


#: Columns of the per-scenario tables: (header, metric, formatter).
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("success %", "lane_change_success_rate", "rate"),
    ("collision %", "collision_rate", "rate"),
    ("at-fault %", "at_fault_collision_rate", "rate_only"),
    ("LC duration [s]", "lane_change_duration", "mean"),
    ("time to LC [s]", "time_to_complete", "mean_only"),
    ("peak a_lat [m/s^2]", "peak_lateral_acceleration", "mean_max"),
    ("peak lat. jerk [m/s^3]", "peak_lateral_jerk", "mean_only"),
    ("a_lat > 3 %", "lateral_acceleration_above_iso_rate", "rate_only"),
    ("peak braking [m/s^2]", "peak_longitudinal_deceleration", "mean_only"),
    ("peak long. jerk [m/s^3]", "peak_longitudinal_jerk", "mean_only"),
    ("braking 2 s [m/s^2]", "peak_deceleration_2s", "mean_max"),
    ("undemanded hard braking %", "hard_braking_undemanded_rate", "rate_only"),
    ("demanded hard braking", "hard_braking_demanded_rate", "count"),
    ("min TTC [s]", "min_ttc", "median"),
    ("TTC < 1.5 s %", "ttc_below_threshold_rate", "rate_only"),
    ("speed [m/s]", "mean_speed", "mean_only"),
    ("abort %", "abort_rate", "rate_only"),
)
#: What each column is (printed under the headline table).
LEGEND = (
    "success %: lane change completed without collision, with its 95 % Wilson interval; "
    "collision %: ego crashed (Wilson interval); at-fault %: collisions the fault rule "
    "(`highway_lc_hrl.safety.fault`) puts on the ego; LC duration: execution start to settle, mean over "
    "completed lane changes [95 % t interval]; time to LC: episode start to completion, mean; "
    "peak a_lat: per-episode peak lateral acceleration (vehicle frame, per frame), mean over episodes "
    "(largest episode in brackets); peak lat. jerk: per-episode peak of the 0.5 s moving-average lateral "
    "jerk (ISO 11270), mean; a_lat > 3 %: episodes whose peak exceeds the ISO 11270 3 m/s^2; peak braking: "
    "per-episode largest deceleration, mean; peak long. jerk: per-episode peak of the 0.5 s moving-average "
    "longitudinal jerk (of the applied acceleration), mean; braking 2 s: per-episode largest deceleration "
    "averaged over 2 s (ISO 15622 limits it to 3.5 m/s^2), mean (largest episode in brackets); "
    "undemanded hard braking %: episodes with a 2 s window above 3.5 m/s^2 in which the safety layer "
    "(guard, RSS proper response, emergency brake) did not act; demanded hard braking: the number of "
    "episodes whose every such window it acted in; min TTC: median over episodes of the per-episode minimum "
    "time to collision (episodes that never close in on anyone left out); TTC < 1.5 s %: episodes whose "
    "minimum TTC falls below 1.5 s; speed: time-averaged ego speed, mean; abort %: episodes with at "
    "least one withdrawn lane change."
)


def cell_text(entry: Mapping[str, Any], kind: str) -> str:
    if kind == "rate":
        return rate_text(entry)
    if kind == "rate_only":
        return "n/a" if entry["estimate"] is None else f"{100 * entry['estimate']:.1f}"
    if kind == "mean":
        return mean_text(entry)
    if kind == "mean_only":
        return mean_text(entry, with_ci=False)
    if kind == "mean_max":
        return (
            "n/a"
            if entry["estimate"] is None
            else f"{num_text(entry['estimate'])} ({num_text(entry['max'])})"
        )
    if kind == "median":
        return num_text(entry["median"])
    if kind == "count":
        return str(entry["successes"])
    raise ValueError(kind)


def scenario_table(cells: Mapping[str, Mapping[str, Any]], agents: Sequence[str]) -> str:
    """Markdown table: one row per agent, the :data:`COLUMNS`."""
    header = "| agent | episodes | " + " | ".join(c[0] for c in COLUMNS) + " |"
    lines = [header, "|" + "---|" * (len(COLUMNS) + 2)]
    for agent in agents:
        data = cells.get(agent)
        if data is None:
            continue
        metrics = data["summary"]["metrics"]
        row = [f"`{agent}`", str(data["episodes"])] + [cell_text(metrics[m], k) for _, m, k in COLUMNS]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def matrix_table(
    results: Mapping[tuple[str, str], Mapping[str, Any]],
    agents: Sequence[str],
    scenarios: Sequence[str],
    metric: str,
    kind: str,
) -> str:
    """Markdown table of one metric: agents x scenarios."""
    lines = [
        "| agent | " + " | ".join(f"`{s}`" for s in scenarios) + " |",
        "|" + "---|" * (len(scenarios) + 1),
    ]
    for agent in agents:
        row = [f"`{agent}`"]
        for scenario in scenarios:
            data = results.get((agent, scenario))
            row.append("-" if data is None else cell_text(data["summary"]["metrics"][metric], kind))
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"
