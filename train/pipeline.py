"""The whole training of the paper, in its order: the two modules, then the decision layer over them.

    python -m train.pipeline --seed 0 --preset fast --out runs/pipeline [--install]

Section IV.B: "We first train the longitudinal adjustment module under car-following and
lane-changing situations, and then train the decision-making layer while holding the parameter in
the controller layer fixed." Writes ``<out>/car_following``, ``<out>/gap_adjustment``,
``<out>/decision`` (each with its logs) and the agent bundle ``<out>/bundle``; ``--install`` copies
the bundle into the package (``highway_lc_hrl/pretrained/hrl-v0``), which is how the shipped
pretrained agent is made. ``--total-timesteps`` scales every stage's preset budget to that many
steps each (for quick runs).
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

from stable_baselines3 import DQN

from highway_lc_hrl.hierarchy import HierarchicalAgent
from highway_lc_hrl.hierarchy.agent import ALGORITHMS
from train.common import Timer, args_from, argument_parser, stage_settings
from train.decision import train_decision
from train.longitudinal import train_module


def main() -> None:
    parser = argument_parser(__doc__ or "")
    parser.add_argument(
        "--install", action="store_true", help="copy the bundle into highway_lc_hrl/pretrained"
    )
    parser.add_argument(
        "--module-algorithm",
        choices=("QuadraticQ", "TD3"),
        default="QuadraticQ",
        help="learner of the two modules (TD3: the baseline agent)",
    )
    parser.add_argument(
        "--install-name", default=None, help="name of the installed bundle (default hrl-v0, td3-v0)"
    )
    ns = parser.parse_args()
    args = args_from(ns, default_out="runs/pipeline")
    out = Path(args.out)
    seconds: dict[str, float] = {}
    steps: dict[str, int] = {}

    # 1-2. The adjustment modules (independent of each other).
    paths = {}
    for stage, env_id in (("car_following", "car-following-v0"), ("gap_adjustment", "gap-adjustment-v0")):
        with Timer() as timer:
            paths[stage] = train_module(
                stage, env_id, replace(args, out=str(out / stage)), ns.module_algorithm
            )
        seconds[stage] = round(timer.seconds, 1)
        steps[stage] = args.total_timesteps or stage_settings(args.preset, stage)[2]

    # 3. The decision layer over the frozen modules.
    with Timer() as timer:
        decision_path = train_decision(
            replace(args, out=str(out / "decision")),
            str(paths["car_following"]),
            str(paths["gap_adjustment"]),
            ns.module_algorithm,
        )
    seconds["decision"] = round(timer.seconds, 1)
    steps["decision"] = args.total_timesteps or stage_settings(args.preset, "decision")[2]

    # 4. The bundle.
    env_config, _, _ = stage_settings(args.preset, "decision")
    module_class = ALGORITHMS[ns.module_algorithm]
    agent = HierarchicalAgent(
        DQN.load(decision_path, device="cpu"),
        module_class.load(paths["car_following"], device="cpu"),
        module_class.load(paths["gap_adjustment"], device="cpu"),
        env_config=env_config,
        metadata={
            "command": f"python -m train.pipeline --seed {args.seed} --preset {args.preset}"
            + (f" --total-timesteps {args.total_timesteps}" if args.total_timesteps else "")
            + (f" --n-envs {args.n_envs}" if args.n_envs > 1 else "")
            + (f" --module-algorithm {ns.module_algorithm}" if ns.module_algorithm != "QuadraticQ" else ""),
            "module_algorithm": ns.module_algorithm,
            "seed": args.seed,
            "preset": args.preset,
            "training_steps": steps,
            "training_seconds": seconds,
        },
    )
    bundle = agent.save(out / "bundle")
    print(f"bundle written to {bundle}; stage times [s]: {seconds}")
    if ns.install:
        default_name = "hrl-v0" if ns.module_algorithm == "QuadraticQ" else "td3-v0"
        target = HierarchicalAgent.pretrained_path(ns.install_name or default_name)
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(bundle, target)
        print(f"installed as {target}")


if __name__ == "__main__":
    main()
