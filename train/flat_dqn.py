"""Train the flat DQN baseline: SB3 DQN end to end on ``flat-lane-change-v0`` (no hierarchy).

    python -m train.flat_dqn --seed 0 --preset fast --out runs/flat_dqn [--scenario nominal] [--install]

The baseline a user would try first: one DQN picks highway-env's discrete meta-actions (LANE_LEFT,
IDLE, LANE_RIGHT, FASTER, SLOWER) once per second for highway-env's ``MDPVehicle``, in the paper's
scenario, with the hierarchical agent's observation. Reward (``highway_lc_hrl.baselines.FLAT_KEYS``):
+10 when the lane change into the target lane completes, the project's ``collision_reward`` (-100)
on a crash, -0.2 per second. Hyperparameters: the ``flat_dqn`` stage of ``train/hyperparams/<preset>.yml``
(the same schema as the other stages). Seeds as every training script: env ``i`` is seeded
``1000 seed + i`` (evaluation uses 10^6 and up).

``--install`` copies the model to ``highway_lc_hrl/pretrained/flat-dqn-v0.zip`` with a sidecar
``flat-dqn-v0.json`` (command, env config, budget, wall time, versions, SHA-256): the shipped model
``python -m evaluate --agent flat-dqn`` loads.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from stable_baselines3 import DQN

from highway_lc_hrl.baselines import FlatLaneChangeEnv
from highway_lc_hrl.envs.config import merge_config
from highway_lc_hrl.envs.scenarios import SCENARIOS, scenario_config
from highway_lc_hrl.files import pretrained_path, sha256
from highway_lc_hrl.hierarchy.bundle import package_versions
from train.common import (
    EnvFactory,
    TrainArgs,
    args_from,
    argument_parser,
    learner_kwargs,
    make_vec_env,
    run_stage,
    settings_for,
    setup_torch,
)
from train.presets import STAGES, dqn_kwargs

INSTALL_NAME = "flat-dqn-v0"


def train_flat_dqn(args: TrainArgs, scenario: str = "nominal") -> Path:
    """Train the flat DQN; returns the saved model's path (``<out>/model.zip``).

    :param args: the run's arguments.
    :param scenario: the training scenario, a key of ``highway_lc_hrl.envs.scenarios.SCENARIOS``.
    """
    # 1. Settings: the preset's env keys, then the training scenario, over the env's defaults.
    setup_torch(args.seed)
    settings = settings_for(args, "flat_dqn")
    total_timesteps = args.total_timesteps or settings.total_timesteps
    config = FlatLaneChangeEnv.default_config()
    merge_config(config, settings.env_config)
    merge_config(config, scenario_config(scenario))

    # 2. Envs: n_envs seeded training envs (and an evaluation env on other seeds, if asked for).
    factory = EnvFactory(STAGES["flat_dqn"].gym_id, config)
    env = make_vec_env(factory, args.n_envs, args.seed, Path(args.out) / "monitor")

    # 3. The learner: SB3 DQN, absolute epsilon schedule.
    algo = dqn_kwargs(settings.algo, total_timesteps)
    model = DQN("MlpPolicy", env, **learner_kwargs(args), **algo)

    # 4. Learn, save the model and run.json.
    return run_stage(
        model,
        args,
        "flat_dqn",
        total_timesteps,
        factory,
        {
            "env_id": STAGES["flat_dqn"].env_id,
            "scenario": scenario,
            "env_overrides": settings.env_config,
            "env_config": config,
            "algorithm": "DQN",
            "hyperparameters": settings.algo,
        },
    )


def install(model: Path, out: Path, command: str) -> Path:
    """Copy a trained model and its record into the package (``pretrained/flat-dqn-v0.zip``).

    :param model: the trained model (``<out>/model.zip``).
    :param out: the run's directory (holds ``run.json``).
    :param command: the command line that made it (recorded in the sidecar).
    :returns: the installed zip; its sidecar ``flat-dqn-v0.json`` sits next to it.
    """
    record = json.loads((out / "run.json").read_text())
    target = pretrained_path(f"{INSTALL_NAME}.zip")
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model, target)
    sidecar = {
        "format": "highway_lc_hrl.flat_dqn",
        "env_id": record["env_id"],
        # The preset's env keys, and the complete training config (the evaluation takes the agent's
        # keys from it, see evaluate/agents.py AGENT_KEYS).
        "env_config": record["env_overrides"],
        "training_env_config": record["env_config"],
        "sha256": sha256(target),
        "metadata": {
            "command": command,
            "seed": record["args"]["seed"],
            "preset": record["args"]["preset"],
            "training_scenario": record["scenario"],
            "training_steps": record["total_timesteps"],
            "training_seconds": round(float(record["seconds"]), 1),
            "hyperparameters": record["hyperparameters"],
            "packages": package_versions(),
        },
    }
    target.with_suffix(".json").write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n")
    return target


def main() -> None:
    """Command line: ``python -m train.flat_dqn --seed 0 --preset fast [--install]``."""
    parser = argument_parser(__doc__ or "")
    parser.add_argument("--scenario", choices=sorted(SCENARIOS), default="nominal", help="training scenario")
    parser.add_argument("--install", action="store_true", help=f"install as pretrained/{INSTALL_NAME}.zip")
    ns = parser.parse_args()
    args = args_from(ns, default_out="runs/flat_dqn")
    path = train_flat_dqn(args, ns.scenario)
    print(f"saved {path}")
    if ns.install:
        command = f"python -m train.flat_dqn --seed {args.seed} --preset {args.preset}"
        if args.total_timesteps:
            command += f" --total-timesteps {args.total_timesteps}"
        if ns.scenario != "nominal":
            command += f" --scenario {ns.scenario}"
        if args.n_envs > 1:
            command += f" --n-envs {args.n_envs}"
        print(f"installed as {install(path, Path(args.out), command)}")


if __name__ == "__main__":
    main()
