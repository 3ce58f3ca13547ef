"""The report's document: ``docs/results.md`` from the cells' results, and the README's headline.

:func:`write_document` lays out the setup (models, agents, scenarios, env configs), the headline
table, the per-scenario tables, the targets of the issues, the spread over training seeds, the
figures and the checks; :func:`update_readme` copies the headline between the README's markers.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from evaluate import highway
from evaluate.agents import (
    DESCRIPTIONS,
)
from evaluate.core import EVAL_SEED
from evaluate.report_paired import paired_section
from evaluate.report_seeds import (
    SeedSet,
    seed_spread_lines,
)
from evaluate.report_tables import LEGEND, matrix_table, scenario_table
from evaluate.report_targets import decision_targets, falsification_table, safety_targets
from evaluate.simulators import SECTION_END as SIMULATORS_END
from evaluate.simulators import SECTION_START as SIMULATORS_START
from evaluate.simulators import existing_section
from highway_lc_hrl.envs.config import default_config
from highway_lc_hrl.envs.scenarios import SCENARIOS

SCENARIO_NOTES = {
    "nominal": "the paper's scenario (section IV.A)",
    "dense": "more traffic, shorter headways, smaller gaps",
    "leader-hard-brake": "the leader brakes hard once, at a random time",
    "gap-closing": "the target follower accelerates while the ego executes its lane change",
    "cut-in": "three lanes, the ego on either side of the target lane; a vehicle from the far lane cuts "
    "into the target gap at a random time, once its merge is clear of the target lane's other cars",
    "cut-in-front": "a target-lane vehicle cuts into the ego's lane 10-30 m ahead of it",
    "aggressive-follower": "the target follower accelerates to deny the gap once the ego adjusts",
    "leader-brake-during-lane-change": "the leader brakes at 6 m/s^2 0-2 s after the ego starts executing",
    "stalled-vehicle": "the leader is a stopped car 150-400 m ahead",
    "mixed": "the layout of cut-in; each episode draws one or two of the five events above",
    "sensor-noise": "Gaussian noise on every observed feature (the env's rules see the true state)",
    "slow-traffic": "every vehicle at 8-16 m/s, below the 21-38 m/s every learned layer was trained on",
    "lane-changing-traffic": "highway-env's IDMVehicle traffic, changing lanes by MOBIL on its own "
    "(unscripted)",
}
README_START = "<!-- results-headline:start -->"
README_END = "<!-- results-headline:end -->"


def config_differences(config: Mapping[str, Any], reference: Mapping[str, Any]) -> dict[str, Any]:
    """Keys (``observation.*`` flattened) whose value differs from ``reference`` (or is new)."""
    diff: dict[str, Any] = {}
    for key, value in config.items():
        if key == "observation" and isinstance(value, Mapping):
            for sub, v in value.items():
                if reference.get("observation", {}).get(sub) != v:
                    diff[f"observation.{sub}"] = v
        elif reference.get(key, object()) != value:
            diff[key] = value
    return diff


def _model_lines(results: Mapping[tuple[str, str], Mapping[str, Any]], agents: Sequence[str]) -> list[str]:
    lines = []
    for agent in agents:
        data = next((d for (a, _), d in results.items() if a == agent), None)
        if data is None:
            continue
        info = data["agent_info"]
        if "model" not in info:
            lines.append(f"- `{agent}`: rule-based ({info.get('rule', '')}); no model.")
            continue
        training = info.get("training", {})
        steps = training.get("training_steps")
        seconds = training.get("training_seconds")
        lines.append(
            f"- `{agent}`: `{info['model']}` (SHA-256 `{info['sha256'][:16]}...`), made by "
            f"`{training.get('command', 'unknown')}`; training steps {json.dumps(steps)}, "
            f"wall time [s] {json.dumps(seconds)}."
            + (
                f" Keep budget (`keep_budget`): {info['keep_budget']} s."
                if info.get("keep_budget") is not None
                else ""
            )
        )
    return lines


def _relative(path: str, doc: Path) -> str:
    return os.path.relpath(Path(path).resolve(), doc.parent.resolve())


def write_document(
    doc: Path,
    results: Mapping[tuple[str, str], Mapping[str, Any]],
    agents: Sequence[str],
    scenarios: Sequence[str],
    figures: Mapping[str, str],
    run: Mapping[str, Any],
    seed_sets: Mapping[str, SeedSet] | None = None,
) -> str:
    """Write ``docs/results.md``; returns the headline table.

    :param seed_sets: the training-seed bundles of each agent and their cells (section "Spread over
        training seeds"; none: no such section).
    """
    nominal = {a: results[(a, "nominal")] for a in agents if (a, "nominal") in results}
    headline = scenario_table(nominal, agents) if nominal else ""
    first = next(iter(results.values()))
    seed = first["seeds"]["first"]
    counts = sorted({d["episodes"] for d in results.values()})
    out: list[str] = [
        "# Results",
        "",
        f"> Generated by `{run['command']}` on {run['date']} in {run['seconds']:.0f} s "
        f"({run['workers']} worker process(es); {run['cached']} of {len(results)} cells from the cache; "
        f"the cells took {run['cell_seconds']:.0f} s of evaluation in all); do not edit by hand, "
        "rerun the command. "
        "Per-episode data: `metrics.json` and `episodes.csv` of each cell under "
        f"`{run['cache']}/<agent>/<scenario>/`.",
        "",
        "## Setup",
        "",
        f"- Episodes per cell: {run['episodes']} ({run['hrl_nominal_episodes']} for `hrl` on `nominal`, "
        f"{run.get('hrl_stress_episodes', run['episodes'])} on every other scenario"
        + (f"; `--cell-episodes` {' '.join(run['cell_episodes'])}" if run.get("cell_episodes") else "")
        + f"); cells with {', '.join(map(str, counts))} episodes.",
        f"- Seeds: episode i of every cell is reset with seed {seed} + i, so every agent meets the same "
        "initial scenes in every scenario (paired comparison). Training seeds are `1000 s + i` "
        "(training env i of a run with `--seed s`; `1000 s + 999` for its evaluation env), below "
        f"10^6 for the shipped models (s = 0): evaluation seeds (>= {EVAL_SEED}) are disjoint from them.",
        "- Sampling: safety (TTC, gaps) after every simulation frame (0.1 s); comfort from the ego's "
        "per-frame telemetry; definitions in `docs/paper-mapping.md` (Evaluation metrics), agents and "
        "scenarios in `docs/paper-mapping.md` (Evaluation).",
        "- Intervals: 95 %; Wilson score intervals for rates, Student t for means. Means are over the "
        "episodes where the quantity exists (lane-change duration: completed lane changes).",
        "- Lane-change duration: from the start of the execution that completed to the settle test "
        "(centre within 0.05 m of the target lane centre, heading within 0.01 rad), the same test for "
        "every agent.",
        "",
        "Models:",
        "",
        *_model_lines(results, agents),
        "",
        "Agents:",
        "",
        *[f"- `{a}`: {DESCRIPTIONS[a]}." for a in agents],
        "",
        "Scenarios (env config on top of the defaults):",
        "",
        *[f"- `{s}`: {SCENARIO_NOTES[s]}; `{json.dumps(SCENARIOS[s])}`." for s in scenarios],
        "",
    ]
    defaults = default_config()
    diffs = []
    for agent in agents:
        data = next((d for (a, s), d in results.items() if a == agent and s == "nominal"), None)
        if data is not None:
            diff = config_differences(data["env_config"], defaults)
            diff.pop("record_trajectory", None)
            diffs.append(f"- `{agent}` (`{data['env_id']}`): {json.dumps(diff) if diff else 'none'}")
    out += ["Env config of each agent on `nominal`, keys that differ from the package defaults:", ""]
    out += [*diffs, ""]
    stale = {a: d for a, d in run.get("training_differences", {}).items() if d}
    if stale:
        out += [
            "Models trained on another scene distribution than the one evaluated (key: [training, "
            "evaluation]); retrain them with their command for a like-for-like comparison:",
            "",
            *[f"- `{a}`: `{json.dumps(d)}`" for a, d in stale.items()],
            "",
        ]
    out += ["## Headline: the nominal scenario", "", headline, LEGEND, ""]
    out += ["## By scenario", ""]
    for title, metric, kind in (
        ("Lane-change success rate [%] (completed, no collision)", "lane_change_success_rate", "rate"),
        ("Collision rate [%], 95 % CI", "collision_rate", "rate"),
        (
            "At-fault collision rate [%], 95 % CI (fault rule of `docs/paper-mapping.md`)",
            "at_fault_collision_rate",
            "rate",
        ),
        (
            "Episodes in which the traffic crashed among itself [%] (the ego not involved; the wreck "
            "stays where it is and may block the lanes the ego needs), 95 % CI",
            "traffic_collision_rate",
            "rate",
        ),
        ("Lane-change duration [s], mean [95 % CI]", "lane_change_duration", "mean"),
        ("Peak lateral acceleration [m/s^2], mean (max)", "peak_lateral_acceleration", "mean_max"),
        (
            "Undemanded hard braking [%] (a 2 s mean deceleration above 3.5 m/s^2 without the safety layer "
            "acting), 95 % CI",
            "hard_braking_undemanded_rate",
            "rate",
        ),
        ("Episodes with a minimum TTC below 1.5 s [%]", "ttc_below_threshold_rate", "rate_only"),
    ):
        out += [f"### {title}", "", matrix_table(results, agents, scenarios, metric, kind)]
    out += seed_spread_lines(seed_sets or {}, scenarios, int(run.get("seed_episodes", 0)), seed, run["cache"])
    falsified = run.get("falsification") or {}
    hrl_seeds = (seed_sets or {}).get("hrl")
    nominal_seeds = (
        {n: c for (n, sc), c in hrl_seeds.cells.items() if sc == "nominal"} if hrl_seeds is not None else None
    )
    out += [
        "## Decision-layer targets",
        "",
        "The targets of the target-gap decision layer (`hrl` on held-out seeds; each line checked from the "
        "tables of this document):",
        "",
        *decision_targets(results, nominal_seeds),
        "",
    ]
    out += ["## Safety targets", ""]
    out += [
        "The targets of the safety layer (`hrl` on held-out seeds; each line checked from the tables "
        "of this document):",
        "",
        *safety_targets(results, {tuple(k.split("/")): v for k, v in falsified.items()}),  # type: ignore[misc]
        "",
    ]
    if falsified:
        budget = next(iter(falsified.values()))["budget"]
        out += [
            "## Falsification",
            "",
            f"`python -m evaluate.falsify --agent A --scenario S --budget {budget}` for each row (the same "
            "budget for every agent): a cross-entropy search over the scenario's parameters (initial speeds, "
            "gap length and offset, each stress event's time and magnitude) towards collisions, at-fault "
            "ones first, then a low time to collision. Every collision found is written as a replayable "
            "case (agent, scenario, env config, seed) and replayed at the end. Runs under "
            f"`{run.get('falsify_cache', 'runs/falsify')}/<agent>-<scenario>/`.",
            "",
            falsification_table({tuple(k.split("/")): v for k, v in falsified.items()}),  # type: ignore[misc]
            "",
        ]
    out += paired_section(Path(str(run["cache"])), scenarios)
    out += ["## Each scenario", ""]
    for scenario in scenarios:
        cells = {a: results[(a, scenario)] for a in agents if (a, scenario) in results}
        out += [f"### `{scenario}`", "", scenario_table(cells, agents)]
    out += ["## Figures", ""]
    captions = {
        "fig6": "Fig. 6: training loss and episode reward of the `hrl` agent, per training stage.",
        "fig7": "Fig. 7: the car-following module from the typical initial condition.",
        "fig8": "Fig. 8: a lane change of the `hrl` agent: (a) kinematics, (b) trajectory and reference.",
        "fig9": "Lane changes of the agents compared: lateral offset and lateral acceleration.",
    }
    for name, caption in captions.items():
        result = figures.get(name)
        if result is None:
            continue
        if result.startswith("not made"):
            out += [f"- {caption} {result}", ""]
        else:
            out += [f"![{caption}]({_relative(result, doc)})", "", f"*{caption}*", ""]
            if name == "fig7" and "fig7_summary" in figures:
                out += [f"Typical initial condition: {figures['fig7_summary']}", ""]
    notes = run.get("notes", [])
    if notes:
        out += ["## Checks", "", *[f"- {note}" for note in notes], ""]
    # sections other commands make: python -m evaluate.simulators, python -m evaluate.highway
    for start, end in ((SIMULATORS_START, SIMULATORS_END), (highway.SECTION_START, highway.SECTION_END)):
        kept = existing_section(doc, start, end)
        if kept is not None:
            out += [kept]
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(checkout_relative("\n".join(out).rstrip() + "\n"))
    return headline


def checkout_relative(text: str, root: Path | None = None) -> str:
    """``text`` with the absolute paths inside ``root`` (default the working directory, the
    checkout the report runs from) written relative to it, so that the document reads the same
    whichever clone or worktree made it.

    :param text: the document.
    :param root: the directory whose absolute prefix is dropped.
    """
    prefix = str((root or Path.cwd()).resolve()) + os.sep
    return text.replace(prefix, "")


def update_readme(readme: Path, headline: str, doc: Path) -> bool:
    """Write the headline between the README markers, if both are there."""
    if not readme.is_file():
        return False
    text = readme.read_text()
    if README_START not in text or README_END not in text:
        return False
    before, rest = text.split(README_START, 1)
    _, after = rest.split(README_END, 1)
    link = os.path.relpath(doc.resolve(), readme.parent.resolve())
    block = f"{README_START}\nNominal scenario (from [{link}]({link})):\n\n{headline}{README_END}"
    readme.write_text(before + block + after)
    return True
