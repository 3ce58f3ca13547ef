"""Falsification: a cross-entropy search for the scenario parameters that make an agent collide.

    python -m evaluate.falsify --agent hrl --scenario cut-in --budget 2000 --seed 5000000 \
        --out runs/falsify/hrl-cut-in

The search space is the scenario's own randomness made explicit (:func:`search_space`): the initial
speeds, the gap's length and offset, and each configured stress event's time and magnitude, each
in its configured range. One *evaluation* is one episode: the parameters become an env config
(``initial_condition`` and the events' ranges collapsed to the drawn point), episode ``i`` is reset
with seed ``--seed + i`` (which still draws what the parameters leave free: other traffic, which
events a ``mixed`` episode runs). Its *criticality score* is lower for worse outcomes:
``-2`` an at-fault collision, ``-1`` another collision, else the episode's minimum time to
collision clipped to [0, 10] s.

The cross-entropy method (CEM): the parameters are scaled to [0, 1]; a Gaussian with diagonal
covariance (mean 0.5, standard deviation 0.3 per dimension at the start) is sampled, each sample
clipped to the box (a truncated Gaussian by clipping); after each batch of ``--batch`` evaluations
the mean and standard deviation are refitted to the elite (the ``--elite-fraction``, default 10 %,
with the lowest scores), smoothed as ``0.7 new + 0.3 old``, the standard deviation floored at 0.02.
The budget counts evaluations.

Writes ``<out>/falsification.json`` (summary, per-batch statistics, every case),
``<out>/evaluations.csv`` (one row per evaluation) and ``<out>/cases/case-<i>.json`` for every
collision (the cases of an earlier run in the same ``<out>`` are removed first): agent, scenario,
env config overrides and seed, replayable with ``python -m evaluate.falsify --replay <case.json>``
or ``python -m evaluate --agent A --scenario S --seed SEED --episodes 1 --env-config
'<overrides>'``. With ``--verify`` (default) every case is replayed at the end and the report says
how many reproduce their collision; ``--record K`` writes mp4s of the first K cases.
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaluate.agents import AGENTS, EvalAgent, ModelNotFoundError, build_agent
from evaluate.core import ResetPolicyOnReset, record_videos, source_fingerprint
from highway_lc_hrl.envs.events import STRESS_EVENTS
from highway_lc_hrl.envs.scenario import feasible_distance
from highway_lc_hrl.envs.scenarios import SCENARIOS
from highway_lc_hrl.hierarchy.bundle import BundleError
from highway_lc_hrl.metrics import EpisodeMetrics, run_episode

#: Default seed of evaluation 0 (disjoint from training and from ``python -m evaluate``'s default).
FALSIFY_SEED = 5_000_000
#: Bounds of the event magnitudes searched [unit of the key].
MAGNITUDES: dict[str, tuple[float, float]] = {
    "deceleration": (4.0, 8.0),  # [m/s^2]
    "acceleration": (1.0, 3.0),  # [m/s^2]
    "time_headway": (0.3, 1.0),  # [s]
}
#: Score bounds: at-fault collision, other collision, and the TTC clip [s].
AT_FAULT_SCORE, COLLISION_SCORE, TTC_CLIP = -2.0, -1.0, 10.0


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: a config path and its range.

    :param path: ``("initial_condition", "ego_speed")`` or ``("cut_in", "time_range")``, ...
    :param low: lower bound [unit of the key].
    :param high: upper bound.
    """

    path: tuple[str, str]
    low: float
    high: float

    @property
    def name(self) -> str:
        """``section.key``."""
        return ".".join(self.path)


def search_space(config: Mapping[str, Any]) -> list[Dimension]:
    """The searched parameters of a complete scenario config (see the module docstring)."""
    v_low, v_high = (float(v) for v in config["initial_speed_range"])
    dims = [
        Dimension(("initial_condition", "ego_speed"), v_low, v_high),
        Dimension(("initial_condition", "target_leader_speed"), v_low, v_high),
        Dimension(("initial_condition", "target_follower_speed"), v_low, v_high),
        Dimension(("initial_condition", "gap_length"), *(float(v) for v in config["gap_length_range"])),
        Dimension(("initial_condition", "gap_offset"), *(float(v) for v in config["gap_offset_range"])),
    ]
    if config["stalled_vehicle"] is None:
        dims.insert(1, Dimension(("initial_condition", "leader_speed"), v_low, v_high))
    for event in STRESS_EVENTS:
        value = config[event]
        if value is None:
            continue
        for key, item in sorted(value.items()):
            if key.endswith("_range"):
                low, high = (float(v) for v in item)
                if high > low:
                    dims.append(Dimension((event, key), low, high))
            elif key in MAGNITUDES:
                dims.append(Dimension((event, key), *MAGNITUDES[key]))
    return dims


def overrides_for(dims: Sequence[Dimension], unit: np.ndarray, config: Mapping[str, Any]) -> dict[str, Any]:
    """The env config overrides of a point of the unit box.

    Ranges collapse to the point (``[p, p]``). The gap length is raised to the feasibility distance
    of its two speeds (as the sampler does), so that no case starts with a forced crash in the gap.
    """
    out: dict[str, Any] = {}
    for dim, u in zip(dims, unit.tolist(), strict=True):
        value = dim.low + float(u) * (dim.high - dim.low)
        section, key = dim.path
        if section not in out:
            out[section] = {} if section == "initial_condition" else copy.deepcopy(dict(config[section]))
        out[section][key] = [value, value] if key.endswith("_range") else value
    ic = out.get("initial_condition", {})
    if {"gap_length", "target_leader_speed", "target_follower_speed"} <= set(ic):
        minimum = feasible_distance(
            ic["target_follower_speed"],
            ic["target_leader_speed"],
            5.0,
            float(config["minimum_distance"]),
            float(config["feasibility_deceleration"]),
        )
        ic["gap_length"] = max(ic["gap_length"], minimum)
    return out


def score(metrics: EpisodeMetrics) -> float:
    """Criticality of one episode: lower is worse (see the module docstring)."""
    if metrics.collision:
        return AT_FAULT_SCORE if metrics.at_fault_collision else COLLISION_SCORE
    ttc = metrics.min_ttc
    return TTC_CLIP if not math.isfinite(ttc) else min(max(ttc, 0.0), TTC_CLIP)


def evaluate_case(agent: EvalAgent, scenario: str, overrides: Mapping[str, Any], seed: int) -> EpisodeMetrics:
    """One episode of ``agent`` on ``scenario`` with ``overrides``, reset with ``seed``."""
    env = agent.make_env(scenario, None, overrides)
    policy = agent.make_policy(env)
    wrapped = ResetPolicyOnReset(env, policy)
    try:
        return run_episode(wrapped, policy, seed=seed, per_frame=True)
    finally:
        wrapped.close()


def falsify(
    agent: EvalAgent,
    scenario: str,
    budget: int,
    seed: int,
    out: Path,
    batch: int = 100,
    elite_fraction: float = 0.1,
    verify: bool = True,
    record: int = 0,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the search and write its outputs (see the module docstring); returns the summary."""
    config = agent.env_config(scenario)
    dims = search_space(config)
    rng = np.random.default_rng(seed)
    mean = np.full(len(dims), 0.5)
    std = np.full(len(dims), 0.3)
    rows: list[dict[str, Any]] = []
    batches: list[dict[str, Any]] = []
    cases: list[dict[str, Any]] = []
    (out / "cases").mkdir(parents=True, exist_ok=True)
    for stale in (out / "cases").glob("case-*.json"):  # a rerun's cases replace the last run's
        stale.unlink()
    started = time.perf_counter()
    done = 0
    while done < budget:
        size = min(batch, budget - done)
        samples = np.clip(rng.normal(mean, std, size=(size, len(dims))), 0.0, 1.0)
        scores = np.empty(size)
        for j in range(size):
            i = done + j
            overrides = overrides_for(dims, samples[j], config)
            metrics = evaluate_case(agent, scenario, overrides, seed + i)
            scores[j] = score(metrics)
            row = {
                "evaluation": i,
                "seed": seed + i,
                "score": scores[j],
                "collision": metrics.collision,
                "at_fault_collision": metrics.at_fault_collision,
                "collision_role": metrics.collision_role,
                "collision_kind": metrics.collision_kind,
                "lane_change_success": metrics.lane_change_success,
                "min_ttc": metrics.min_ttc,
                **{
                    d.name: d.low + float(u) * (d.high - d.low) for d, u in zip(dims, samples[j], strict=True)
                },
            }
            rows.append(row)
            if metrics.collision:
                case = {
                    "agent": agent.name,
                    "scenario": scenario,
                    "seed": seed + i,
                    "env_config": overrides,
                    "at_fault": metrics.at_fault_collision,
                    "role": metrics.collision_role,
                    "kind": metrics.collision_kind,
                    "evaluation": i,
                    "file": f"cases/case-{i:05d}.json",
                }
                (out / case["file"]).write_text(json.dumps(case, indent=2) + "\n")
                cases.append(case)
        elite_count = max(2, math.ceil(elite_fraction * size))
        elite = samples[np.argsort(scores, kind="stable")[:elite_count]]
        mean = 0.7 * elite.mean(axis=0) + 0.3 * mean
        std = np.maximum(0.7 * elite.std(axis=0) + 0.3 * std, 0.02)
        done += size
        batches.append(
            {
                "evaluations": done,
                "collisions": int(sum(r["collision"] for r in rows[-size:])),
                "at_fault_collisions": int(sum(r["at_fault_collision"] for r in rows[-size:])),
                "mean_score": float(scores.mean()),
                "elite_score": float(np.sort(scores)[elite_count - 1]),
            }
        )
        if progress:
            b = batches[-1]
            print(
                f"{agent.name}/{scenario}: {done}/{budget} evaluations, batch collisions {b['collisions']} "
                f"(at fault {b['at_fault_collisions']}), elite score <= {b['elite_score']:.2f}",
                file=sys.stderr,
            )
    with (out / "evaluations.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    reproduced = None
    if verify:
        reproduced = sum(replay(c, agent)["reproduced"] for c in cases)
    videos = []
    for case in cases[:record]:
        videos += [
            str(p)
            for p in record_videos(
                agent,
                scenario,
                1,
                out / "videos" / f"case-{case['evaluation']:05d}",
                case["seed"],
                None,
                case["env_config"],
            )
        ]
    collisions = sum(r["collision"] for r in rows)
    at_fault = sum(r["at_fault_collision"] for r in rows)
    summary = {
        "agent": agent.name,
        "scenario": scenario,
        "budget": budget,
        "seed": seed,
        "batch": batch,
        "elite_fraction": elite_fraction,
        "distribution": "diagonal Gaussian on the unit box, clipped; mean 0.5, std 0.3 at start; "
        "refit to the elite, smoothing 0.7, std floor 0.02",
        "dimensions": [{"name": d.name, "low": d.low, "high": d.high} for d in dims],
        "evaluations": len(rows),
        "collisions": collisions,
        "at_fault_collisions": at_fault,
        "collision_rate": collisions / len(rows),
        "at_fault_collision_rate": at_fault / len(rows),
        "cases_reproduced": reproduced,
        "cases": cases,
        "batches": batches,
        "videos": videos,
        "seconds": round(time.perf_counter() - started, 1),
        "source": source_fingerprint(),
    }
    (out / "falsification.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def replay(case: Mapping[str, Any], agent: EvalAgent | None = None) -> dict[str, Any]:
    """Replay a case; ``reproduced`` when the episode collides again (with the same fault)."""
    agent = agent or build_agent(str(case["agent"]), None)
    metrics = evaluate_case(agent, str(case["scenario"]), case["env_config"], int(case["seed"]))
    return {
        "collision": metrics.collision,
        "at_fault": metrics.at_fault_collision,
        "reproduced": bool(metrics.collision and metrics.at_fault_collision == bool(case["at_fault"])),
    }


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> Any:  # one line, exit 2 (as python -m evaluate)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    p = _Parser(
        prog="python -m evaluate.falsify",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--agent", choices=AGENTS, help="the agent to falsify")
    p.add_argument("--scenario", default="cut-in", choices=sorted(SCENARIOS), help="default cut-in")
    p.add_argument("--budget", type=int, default=2000, help="number of evaluations (episodes), default 2000")
    p.add_argument(
        "--seed", type=int, default=FALSIFY_SEED, help=f"seed of evaluation 0 (default {FALSIFY_SEED})"
    )
    p.add_argument("--out", default=None, help="output directory (default runs/falsify/<agent>-<scenario>)")
    p.add_argument("--batch", type=int, default=100, help="evaluations per CEM iteration (default 100)")
    p.add_argument(
        "--elite-fraction", type=float, default=0.1, help="elite fraction of a batch (default 0.1)"
    )
    p.add_argument("--no-verify", action="store_true", help="do not replay the cases at the end")
    p.add_argument("--record", type=int, default=0, metavar="K", help="mp4s of the first K cases")
    p.add_argument("--bundle", default=None, help="model of hrl / td3 / flat-dqn; default the shipped one")
    p.add_argument("--replay", default=None, metavar="CASE", help="replay one case.json and report")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return p


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run the CLI; returns the summary (or the replay's result)."""
    p = parser()
    args = p.parse_args(argv)
    if args.replay is not None:
        try:
            case = json.loads(Path(args.replay).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            p.error(f"--replay {args.replay}: {exc}")
        result = replay(case)
        print(json.dumps(result))
        return result
    if args.agent is None:
        p.error("--agent is required (or --replay CASE)")
    if args.budget < 1:
        p.error(f"--budget must be >= 1, got {args.budget}")
    if args.batch < 2:
        p.error(f"--batch must be >= 2, got {args.batch}")
    if not 0.0 < args.elite_fraction <= 0.5:
        p.error(f"--elite-fraction must be in (0, 0.5], got {args.elite_fraction}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if args.record < 0:
        p.error(f"--record must be >= 0, got {args.record}")
    out = Path(args.out) if args.out is not None else Path("runs/falsify") / f"{args.agent}-{args.scenario}"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        p.error(f"--out {out}: not writable ({exc})")
    try:
        agent = build_agent(args.agent, args.bundle)
    except (ModelNotFoundError, BundleError, ValueError) as exc:
        p.error(str(exc))
    summary = falsify(
        agent,
        args.scenario,
        args.budget,
        args.seed,
        out,
        batch=args.batch,
        elite_fraction=args.elite_fraction,
        verify=not args.no_verify,
        record=args.record,
        progress=not args.quiet,
    )
    print(
        f"{args.agent} on {args.scenario}: {summary['evaluations']} evaluations, "
        f"{summary['collisions']} collisions ({100 * summary['collision_rate']:.1f} %), "
        f"{summary['at_fault_collisions']} at fault ({100 * summary['at_fault_collision_rate']:.1f} %); "
        f"cases reproduced: {summary['cases_reproduced']}; wrote {out / 'falsification.json'}"
    )
    return summary


if __name__ == "__main__":
    main()
