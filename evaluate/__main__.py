"""Evaluate one agent on one scenario.

    python -m evaluate --agent hrl --episodes 500 --seed 1000000 --scenario nominal \
        --out runs/eval/hrl-nominal --record 2
    python -m evaluate --simulator sumo --agent hrl --episodes 20   # SUMO's traffic (extra 'sumo')

Writes ``<out>/metrics.json`` (aggregate with 95 % intervals, env config, seeds, model checksum),
``<out>/episodes.csv`` (one row per episode) and, with ``--record K``, ``<out>/videos/*.mp4`` (the
first K episodes, real time); prints the summary row (the report's columns) and the full markdown
table of every metric with its 95 % interval. Episode i is reset with seed ``--seed + i``;
keep seeds >= 1000000 (training uses ``1000 s + i``). Agents and scenarios: see
``docs/paper-mapping.md`` (section "Evaluation").

Run it from the repository root (``evaluate`` is a script package of the checkout, not part of the
installed ``highway_lc_hrl``). Every argument, the model (bundle) and the output directory (created
and checked writable) are validated before the first episode runs; a bad one exits with status 2
and a one-line message on stderr, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from evaluate.agents import AGENTS, SIMULATORS, SUMO_AGENTS, ModelNotFoundError, build_agent
from evaluate.core import EVAL_SEED, command_line, evaluate, stderr_progress
from evaluate.report_tables import LEGEND, scenario_table
from highway_lc_hrl.envs.scenarios import SCENARIOS
from highway_lc_hrl.files import prepare_output_dir
from highway_lc_hrl.hierarchy.bundle import BundleError, check_keep_budget
from highway_lc_hrl.metrics import format_markdown_table


class _OneLineErrorParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr (no usage block), exit status 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message`` on one line and exit with status 2.

        :param message: the error (newlines are folded into spaces).
        """
        line = " ".join(str(message).split())
        self.exit(2, f"{self.prog}: error: {line} (see --help)\n")


#: ``--keep-budget`` not given: the bundle's own.
_BUNDLE_DEFAULT = object()


def _keep_budget(text: str) -> float | None:
    """``--keep-budget``: seconds >= 0, or ``none``."""
    if text.strip().lower() == "none":
        return None
    try:
        return check_keep_budget(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds >= 0 or 'none', got {text!r}") from None


def parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    p = _OneLineErrorParser(
        prog="python -m evaluate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--agent", required=True, choices=AGENTS, help="the agent to evaluate")
    p.add_argument("--episodes", type=int, default=100, help="number of episodes (default 100)")
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"seed of episode 0 (default {EVAL_SEED})")
    p.add_argument("--scenario", default="nominal", choices=sorted(SCENARIOS), help="default nominal")
    p.add_argument(
        "--noise-std",
        type=float,
        default=None,
        help="sensor-noise level, in units of each feature's scale (sensor-noise only; default 0.02)",
    )
    p.add_argument("--out", default=None, help="output directory (default runs/eval/<agent>-<scenario>)")
    p.add_argument("--record", type=int, default=0, metavar="K", help="record mp4s of the first K episodes")
    p.add_argument(
        "--bundle",
        default=None,
        help="model of hrl / td3 (bundle directory) or flat-dqn (zip); default the shipped one",
    )
    p.add_argument(
        "--env-config", default=None, metavar="JSON", help="env config overrides, e.g. '{\"duration\": 20}'"
    )
    p.add_argument(
        "--simulator",
        default="highway-env",
        choices=SIMULATORS,
        help="whose traffic: highway-env's (default) or SUMO's (sumo-lane-change-v0, extra 'sumo'; "
        f"agents {', '.join(SUMO_AGENTS)})",
    )
    p.add_argument(
        "--keep-budget",
        type=_keep_budget,
        default=_BUNDLE_DEFAULT,
        metavar="SECONDS",
        help="hrl and td3: how long per episode the agent may keep the lane before it must choose a "
        "gap (a number >= 0, or 'none' for no budget); default the bundle's (its manifest)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return p


def main(argv: Sequence[str] | None = None) -> dict:
    """Run the CLI; returns the metrics.json content."""
    p = parser()
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0 (episode i is reset with seed + i), got {args.seed}")
    if args.record < 0:
        p.error(f"--record must be >= 0, got {args.record}")
    if args.record > args.episodes:
        p.error(f"--record {args.record} exceeds --episodes {args.episodes}")
    if args.noise_std is not None:
        if args.scenario != "sensor-noise":
            p.error("--noise-std applies to --scenario sensor-noise only")
        if not args.noise_std >= 0.0:
            p.error(f"--noise-std must be >= 0, got {args.noise_std}")
    overrides = None
    if args.env_config is not None:
        try:
            overrides = json.loads(args.env_config)
        except json.JSONDecodeError as exc:
            p.error(f"--env-config is not valid JSON: {exc}")
        if not isinstance(overrides, dict):
            p.error("--env-config must be a JSON object")
    if args.seed < EVAL_SEED:
        print(
            f"warning: --seed {args.seed} < {EVAL_SEED}: these seeds may overlap the training seeds "
            "(1000 s + i)",
            file=sys.stderr,
        )
    try:
        agent = build_agent(args.agent, args.bundle, args.simulator)
        agent.env_config(args.scenario, args.noise_std, overrides)  # validates the overrides early
        if args.keep_budget is not _BUNDLE_DEFAULT:
            if args.agent not in ("hrl", "td3"):
                raise ValueError(
                    f"--keep-budget applies to the agents with a learned decision layer (hrl, td3), "
                    f"not {args.agent!r}"
                )
            agent.set_keep_budget(args.keep_budget)  # type: ignore[attr-defined]
    except (ModelNotFoundError, BundleError, ValueError, TypeError, OSError) as exc:
        p.error(str(exc))
    suffix = "-sumo" if args.simulator == "sumo" else ""
    default_out = str(Path("runs/eval") / f"{args.agent}-{args.scenario}{suffix}")
    try:
        # Before any episode: an unwritable --out must not throw a run away ("" is not the cwd).
        out = prepare_output_dir(args.out if args.out is not None else default_out)
    except ValueError as exc:
        p.error(f"--out: {exc}")
    command = command_line("python -m evaluate", argv)
    data = evaluate(
        agent,
        args.scenario,
        args.episodes,
        out=out,
        seed=args.seed,
        noise_std=args.noise_std,
        overrides=overrides,
        record=args.record,
        command=command,
        progress=None if args.quiet else stderr_progress(f"{args.agent}/{args.scenario}"),
    )
    seeds = data["seeds"]
    print(
        f"## {args.agent} on {args.scenario}: {args.episodes} episodes, seeds {seeds['first']}-"
        f"{seeds['last']}, {data['seconds']} s\n"
    )
    print(scenario_table({args.agent: data}, [args.agent]))
    print(LEGEND + "\n")
    print(format_markdown_table(data["summary"]))
    print(f"wrote {out / 'metrics.json'} and {out / 'episodes.csv'}")
    for video in data.get("videos", []):
        print(f"wrote {video}")
    return data


if __name__ == "__main__":
    main()
