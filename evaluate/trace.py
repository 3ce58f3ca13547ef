"""Why an episode went as it did: the hierarchy's state, step by step, for one seeded episode.

    python -m evaluate.trace --scenario dense --seed 3000005                      # the shipped hrl-v0
    python -m evaluate.trace --bundle models/seeds/hrl/seed-1 --scenario dense --seed 3000005 --every 5
    python -m evaluate.trace --scenario cut-in --seed 3000012 --csv runs/trace.csv
    python -m evaluate.trace --agent hrl-now --scenario stalled-vehicle --seed 3000019

Steps an agent of ``lane-change-v0`` (:data:`TRACE_AGENTS`: ``hrl`` by default, with the shipped
bundle or ``--bundle``) through the episode reset with ``--seed`` on ``--scenario``, in exactly the
env and with exactly the policy ``python -m evaluate`` gives it
(:func:`evaluate.agents.build_agent`, the bundle's agent keys, the scenario's, then
``--env-config``), and prints, every ``--every`` control steps (default 10, one decision period), one row
(:data:`COLUMNS`): the time, the executor's phase, the decision and the gap it holds, the ego's
speed, the acceleration the module commanded and the one the ego applied after the safety layer
(with whether the guard bound it), the ego's leader and the chosen gap's rear and front car
(distance along the lane, centre to centre, and speed, from the safety layer's tracked scene),
whether the ego is inside the gap and, while it adjusts, which part of the start rule refuses the
lane change (:meth:`~highway_lc_hrl.safety.rules.SafetyRules.start_refusal`; empty once it admits
it). The last line gives the outcome. ``--csv`` writes every control step.
Use development seeds (3,000,000 + i), not the report's.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch as th

from evaluate.agents import SIMULATOR_ENV_IDS, EvalAgent, ModelNotFoundError, build_agent
from evaluate.core import ResetPolicyOnReset
from highway_lc_hrl.envs.scenarios import SCENARIOS
from highway_lc_hrl.hierarchy.bundle import BundleError
from highway_lc_hrl.recording import as_action_function
from highway_lc_hrl.safety.corridor import TrackedVehicle
from highway_lc_hrl.safety.gaps import CANDIDATES
from highway_lc_hrl.safety.settings import Phase

#: The agents a trace can follow: those acting on ``lane-change-v0``, whose executor it reads.
TRACE_AGENTS = ("hrl", "hrl-now", "td3", "gap-acceptance")

#: Columns of a row (units in brackets): distances are centre to centre along the lane, from the ego.
COLUMNS = (
    "step",
    "time [s]",
    "phase",
    "decision",
    "gap",
    "v_ego [m/s]",
    "command [m/s^2]",
    "applied [m/s^2]",
    "guard",
    "leader dx [m]",
    "leader v [m/s]",
    "rear dx [m]",
    "rear v [m/s]",
    "front dx [m]",
    "front v [m/s]",
    "in gap",
    "start refused by",
)


def _decision_name(decision: int, decision_space: str) -> str:
    if decision_space != "gaps":
        return "now" if decision else "not now"
    return "keep" if decision == 0 else CANDIDATES[decision - 1]


def _relative(other: TrackedVehicle | None, s_ego: float) -> tuple[float, float]:
    if other is None:
        return math.nan, math.nan
    return other.s - s_ego, other.v_lon


def trace_row(env: Any, action: Any) -> dict[str, Any]:
    """One row of :data:`COLUMNS` for the env's state after a step taken with ``action``.

    :param env: the unwrapped ``lane-change-v0`` env (after ``step``).
    :param action: the agent's action of that step (``{"decision", "acceleration"}``).
    """
    executor = env.executor
    ego_s = executor.ego_state.s
    leader, _ = executor.neighbours(executor.leader_lane)
    adjusting = executor.phase == Phase.ADJUSTING
    gap = executor.observed_gap()  # the chosen gap while adjusting, else the gap beside
    row = {
        "step": env.control_steps,
        "time [s]": round(env.time, 3),
        "phase": executor.phase.value,
        "decision": _decision_name(int(action["decision"]), executor.settings.decision_space),
        "gap": executor.gap_choice or "",
        "v_ego [m/s]": float(env.vehicle.speed),
        "command [m/s^2]": float(action["acceleration"][0]),
        "applied [m/s^2]": float(env.vehicle.acceleration_command),
        "guard": bool(env.guard_active),
    }
    for name, other in (("leader", leader), ("rear", gap.rear), ("front", gap.front)):
        dx, v = _relative(other, ego_s)
        row[f"{name} dx [m]"], row[f"{name} v [m/s]"] = dx, v
    row["in gap"] = bool(executor.in_chosen_gap()) if adjusting else ""
    row["start refused by"] = (env.start_refusal() or "") if adjusting else ""
    return row


def trace_episode(
    agent: EvalAgent, scenario: str, seed: int, env_config: dict[str, Any] | None = None
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Every control step of one episode as rows of :data:`COLUMNS`, and its last ``info``.

    :param agent: an agent of :data:`TRACE_AGENTS` (:func:`evaluate.agents.build_agent`); its env
        and policy are the ones ``python -m evaluate`` runs.
    :param scenario: a scenario of :data:`~highway_lc_hrl.envs.scenarios.SCENARIOS`.
    :param seed: the episode's reset seed.
    :param env_config: env keys over the scenario's (the observation merged key by key).
    :raises ValueError: for an unknown scenario, or an agent that does not act on ``lane-change-v0``.
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; choose from {sorted(SCENARIOS)}")
    if agent.env_id != SIMULATOR_ENV_IDS["highway-env"]:
        raise ValueError(
            f"agent {agent.name!r} acts on {agent.env_id}; a trace reads lane-change-v0's executor "
            f"(agents {', '.join(TRACE_AGENTS)})"
        )
    env = agent.make_env(scenario, overrides=env_config)
    policy = agent.make_policy(env)
    act = as_action_function(policy)
    wrapped = ResetPolicyOnReset(env, policy)
    try:
        obs, info = wrapped.reset(seed=seed)
        rows = []
        done = False
        while not done:
            action = act(obs)
            obs, _, terminated, truncated, info = wrapped.step(action)
            done = terminated or truncated
            rows.append(trace_row(env.unwrapped, action))
    finally:
        wrapped.close()
    return rows, info


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.2f}"
    return str(value)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m evaluate.trace",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--agent", default="hrl", choices=TRACE_AGENTS, help="the agent (default hrl)")
    parser.add_argument(
        "--bundle", default=None, help="the agent's bundle (default the shipped one; none for gap-acceptance)"
    )
    parser.add_argument("--scenario", default="nominal", choices=sorted(SCENARIOS))
    parser.add_argument(
        "--seed", type=int, default=3_000_000, help="the episode's reset seed (default 3000000)"
    )
    parser.add_argument("--every", type=int, default=10, help="print every N-th control step (default 10)")
    parser.add_argument("--csv", default=None, help="also write every control step to this CSV file")
    parser.add_argument("--env-config", default=None, help="JSON object of env keys over the scenario's")
    args = parser.parse_args(argv)
    if args.every < 1:
        parser.error(f"--every must be >= 1, got {args.every}")
    th.set_num_threads(1)
    try:
        overrides = json.loads(args.env_config) if args.env_config else None
        if overrides is not None and not isinstance(overrides, dict):
            raise ValueError(f"--env-config must be a JSON object, got {args.env_config!r}")
        rows, info = trace_episode(build_agent(args.agent, args.bundle), args.scenario, args.seed, overrides)
    except (ModelNotFoundError, BundleError, ValueError, TypeError) as exc:
        parser.error(str(exc))
    if args.csv:
        path = Path(args.csv)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    out = sys.stdout
    out.write("| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS) + "\n")
    for row in rows:
        if row["step"] % args.every == 0 or row is rows[-1]:
            out.write("| " + " | ".join(_cell(row[c]) for c in COLUMNS) + " |\n")
    out.write(
        f"\nlane change completed: {info['lane_change_completed']}, crashed: {info['crashed']}, "
        f"started: {info['lane_change_started']}, aborts: {info['lane_change_aborts']}, "
        f"time: {info['time']:.1f} s\n"
    )


if __name__ == "__main__":
    main()
