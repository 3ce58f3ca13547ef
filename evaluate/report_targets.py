"""The issues' targets, each checked against the report's results (markdown lines), and the
falsification table.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from evaluate.report_tables import SCENARIO_ORDER

#: Stress scenarios of the safety targets (every scenario but nominal and sensor-noise).
STRESS_SCENARIOS = tuple(s for s in SCENARIO_ORDER if s not in ("nominal", "sensor-noise"))


def falsification_table(falsified: Mapping[tuple[str, str], Mapping[str, Any]]) -> str:
    """Markdown table of the falsification runs."""
    lines = [
        "| agent | scenario | evaluations | collisions found | at-fault collisions found | cases replayed |",
        "|---|---|---|---|---|---|",
    ]
    for (agent, scenario), d in falsified.items():
        n = int(d["evaluations"])
        lines.append(
            f"| `{agent}` | `{scenario}` | {n} | {d['collisions']} ({100 * d['collisions'] / n:.1f} %) | "
            f"{d['at_fault_collisions']} ({100 * d['at_fault_collisions'] / n:.1f} %) | "
            f"{d['cases_reproduced']} of {len(d['cases'])} |"
        )
    return "\n".join(lines)


def decision_targets(
    results: Mapping[tuple[str, str], Mapping[str, Any]],
    seed_cells: Mapping[int, Mapping[str, Any]] | None = None,
) -> list[str]:
    """The targets of the decision-layer issue (target gaps, comfort, seeds), each checked against
    the results (markdown lines).

    :param results: the report's cells, by (agent, scenario).
    :param seed_cells: ``hrl``'s nominal cell of each training seed, by seed number (if evaluated).
    """

    def metric(agent: str, scenario: str, name: str) -> Mapping[str, Any] | None:
        data = results.get((agent, scenario))
        if data is None:
            return None
        value = data["summary"]["metrics"].get(name)
        return None if value is None or value.get("estimate") is None else value

    lines: list[str] = []

    def check(ok: bool, text: str) -> None:
        lines.append(f"- {'met' if ok else '**not met**'}: {text}")

    success = metric("hrl", "nominal", "lane_change_success_rate")
    if success is not None:
        check(
            success["estimate"] >= 0.99, f"`hrl` nominal success >= 99 %: {100 * success['estimate']:.1f} %"
        )
    collision = metric("hrl", "nominal", "collision_rate")
    if collision is not None:
        check(
            collision["estimate"] == 0.0, f"`hrl` nominal collisions 0: {100 * collision['estimate']:.1f} %"
        )
    if seed_cells:
        rates = {
            n: float(d["summary"]["metrics"]["lane_change_success_rate"]["estimate"])
            for n, d in seed_cells.items()
        }
        worst = min(rates, key=lambda n: rates[n])
        check(
            rates[worst] >= 0.97,
            f"every training seed of `hrl` >= 97 % nominal success: lowest `seed-{worst}` "
            f"{100 * rates[worst]:.1f} %",
        )
    dense = metric("hrl", "dense", "lane_change_success_rate")
    if dense is not None:
        check(dense["estimate"] >= 0.95, f"`hrl` dense success >= 95 %: {100 * dense['estimate']:.1f} %")
        for other in ("hrl-now", "gap-acceptance"):
            theirs = metric(other, "dense", "lane_change_success_rate")
            if theirs is None:
                continue
            check(
                dense["ci_low"] > theirs["ci_high"],
                f"`hrl` beats `{other}` on `dense` with 95 % intervals apart: "
                f"[{100 * dense['ci_low']:.1f}, {100 * dense['ci_high']:.1f}] % vs "
                f"[{100 * theirs['ci_low']:.1f}, {100 * theirs['ci_high']:.1f}] %",
            )
    comfort = (
        (
            "lateral_acceleration_above_iso_rate",
            0.005,
            "episodes with a peak lateral acceleration above 3 m/s^2",
            "%",
        ),
        ("peak_longitudinal_deceleration", 3.0, "mean per-episode peak deceleration", "m/s^2"),
        ("peak_longitudinal_jerk", 2.5, "mean per-episode peak longitudinal jerk (0.5 s)", "m/s^3"),
        (
            "hard_braking_undemanded_rate",
            0.0,
            "episodes with a 2 s deceleration above 3.5 m/s^2 the safety layer did not demand",
            "%",
        ),
    )
    for name, bound, text, unit in comfort:
        value = metric("hrl", "nominal", name)
        if value is None:
            continue
        shown = 100 * value["estimate"] if unit == "%" else value["estimate"]
        limit = 100 * bound if unit == "%" else bound
        check(value["estimate"] <= bound, f"`hrl` nominal {text} <= {limit:g} {unit}: {shown:.2f} {unit}")
    demanded = metric("hrl", "nominal", "hard_braking_demanded_rate")
    if demanded is not None:
        lines.append(
            f"- (counted separately) `hrl` nominal episodes with such braking demanded by the safety layer: "
            f"{demanded.get('successes', 0)} of {demanded.get('n', 0)}"
        )
    return lines


#: Evaluations per falsification run the safety-layer issue's target asks for.
FALSIFY_TARGET_BUDGET = 2000


def safety_targets(
    results: Mapping[tuple[str, str], Mapping[str, Any]],
    falsified: Mapping[tuple[str, str], Mapping[str, Any]],
) -> list[str]:
    """The safety targets of the safety-layer issue, each checked against the results (markdown lines)."""

    def est(agent: str, scenario: str, metric: str) -> float | None:
        data = results.get((agent, scenario))
        if data is None or metric not in data["summary"]["metrics"]:
            return None
        value = data["summary"]["metrics"][metric]["estimate"]
        return None if value is None else float(value)

    lines = []

    def check(ok: bool | None, text: str) -> None:
        mark = "n/a" if ok is None else ("met" if ok else "**not met**")
        lines.append(f"- {mark}: {text}")

    for scenario in STRESS_SCENARIOS:
        hrl = est("hrl", scenario, "collision_rate")
        mobil = est("idm-mobil", scenario, "collision_rate")
        if hrl is None:
            continue
        check(hrl <= 0.01, f"`hrl` collisions <= 1 % on `{scenario}`: {100 * hrl:.1f} %")
        if mobil is not None:
            check(
                hrl <= mobil,
                f"`hrl` collisions <= `idm-mobil`'s on `{scenario}`: {100 * hrl:.1f} % vs "
                f"{100 * mobil:.1f} %",
            )
    at_fault = []
    for s in SCENARIO_ORDER:
        rate = est("hrl", s, "at_fault_collision_rate")
        if rate is not None:
            at_fault.append(
                (
                    s,
                    round(
                        rate * int(results[("hrl", s)]["summary"]["metrics"]["at_fault_collision_rate"]["n"])
                    ),
                )
            )
    if at_fault:
        total = sum(n for _, n in at_fault)
        where = ", ".join(f"{n} on `{s}`" for s, n in at_fault if n) or "none"
        check(total == 0, f"0 at-fault collisions of `hrl` over all scenarios together: {total} ({where})")
    success = est("hrl", "nominal", "lane_change_success_rate")
    if success is not None:
        check(success >= 0.97, f"`hrl` nominal success >= 97 %: {100 * success:.1f} %")
        coll = est("hrl", "nominal", "collision_rate") or 0.0
        check(coll == 0.0, f"`hrl` nominal collisions 0: {100 * coll:.1f} %")
        lat = est("hrl", "nominal", "peak_lateral_acceleration")
        if lat is not None:
            check(lat <= 1.2, f"`hrl` nominal peak lateral acceleration mean <= 1.2 m/s^2: {lat:.2f} m/s^2")
    for (agent, scenario), d in falsified.items():
        if agent != "hrl":
            continue
        rate = d["at_fault_collisions"] / d["evaluations"]
        check(
            d["evaluations"] >= FALSIFY_TARGET_BUDGET,
            f"falsification of `hrl` on `{scenario}` with the target's budget of {FALSIFY_TARGET_BUDGET} "
            f"evaluations: {d['evaluations']}",
        )
        check(
            rate <= 0.01,
            f"falsification of `hrl` on `{scenario}`: at-fault collisions found <= 1 %: {100 * rate:.1f} %",
        )
        check(
            d["cases_reproduced"] == len(d["cases"]),
            f"every written case of `hrl` on `{scenario}` reproduces: {d['cases_reproduced']} of "
            f"{len(d['cases'])}",
        )
    return lines
