"""Train the hierarchy for highway-env's own highway: a decision layer on ``highway-lane-change-v0``
over the longitudinal modules of an existing bundle, written as a bundle of its own.

    python -m train.highway --seed 0 --out models/highway/seed-0 [--bundle highway_lc_hrl/pretrained/hrl-v0]

1. The modules: the car-following and gap-adjustment parts of ``--bundle`` (default the shipped
   ``hrl-v0``, trained on the paper's scenario), frozen, unchanged.
2. The decision layer: :func:`train.decision.train_decision` on ``highway-lane-change-decision-v0``
   (7 decisions: keep, or the gap behind / beside / ahead on either side), the preset's
   ``highway_decision`` section (the learner and budget of highway-env's DQN recipe), into
   ``<out>/decision/``.
3. The bundle: ``<out>/bundle/`` (a :class:`~highway_lc_hrl.hierarchy.HierarchicalAgent` acting in
   ``highway-lane-change-v0``, its ``env_id`` in the manifest), loadable with
   ``HierarchicalAgent.load``.
"""

from __future__ import annotations

import json
import shlex
import sys
from dataclasses import replace
from pathlib import Path

from highway_lc_hrl.files import pretrained_path
from highway_lc_hrl.hierarchy import HierarchicalAgent
from highway_lc_hrl.hierarchy.bundle import ALGORITHMS, load_parts, part_file, read_manifest
from train.common import TrainArgs, args_from, argument_parser, settings_for
from train.decision import train_decision

HIGHWAY_ENV_ID = "highway_lc_hrl:highway-lane-change-v0"


def train_highway(args: TrainArgs, bundle: Path, command: str = "") -> Path:
    """Train the decision layer over ``bundle``'s modules and write the highway bundle.

    :param args: the run's arguments (``out`` holds ``decision/`` and ``bundle/``).
    :param bundle: the bundle whose car-following and gap-adjustment modules drive.
    :param command: the command line, for the bundle's record.
    :return: the bundle directory.
    :raises BundleError: for a bad ``bundle``.
    """
    manifest = read_manifest(bundle)
    modules = {name: part_file(bundle, manifest, name) for name in ("car_following", "gap_adjustment")}
    algorithm = manifest["parts"]["car_following"]["algorithm"]
    out = Path(args.out)
    decision_args = replace(args, out=str(out / "decision"))
    path = train_decision(
        decision_args,
        str(modules["car_following"]),
        str(modules["gap_adjustment"]),
        algorithm,
        stage="highway_decision",
    )
    record = json.loads((out / "decision" / "run.json").read_text())
    _, car_following, gap_adjustment = load_parts(bundle, manifest)
    decision = ALGORITHMS["DQN"].load(path, device="cpu")
    settings = settings_for(args, "highway_decision")
    agent = HierarchicalAgent(
        decision,
        car_following,
        gap_adjustment,
        env_config=settings.agent_env_config,  # the stage's env config with its bundle_env over it
        keep_budget=settings.keep_budget,
        metadata={
            "command": command,
            "seed": args.seed,
            "preset": args.preset,
            "modules_from": str(bundle),
            "training_steps": {"decision": record["total_timesteps"]},
            "training_seconds": {"decision": round(float(record["seconds"]), 1)},
        },
        env_id=HIGHWAY_ENV_ID,
    )
    return agent.save(out / "bundle")


def main() -> None:
    """Command line: ``python -m train.highway --seed 0 --out models/highway/seed-0``."""
    parser = argument_parser(__doc__ or "")
    parser.add_argument(
        "--bundle", default=None, help="the bundle whose modules drive (default the shipped hrl-v0)"
    )
    ns = parser.parse_args()
    args = args_from(ns, default_out="runs/highway")
    bundle = Path(ns.bundle) if ns.bundle else pretrained_path("hrl-v0")
    command = "python -m train.highway " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    print(f"wrote {train_highway(args, bundle, command)}")


if __name__ == "__main__":
    main()
