"""Train the flat DQN baseline: SB3 DQN end to end on ``flat-lane-change-v0`` (no hierarchy).

    python -m train.flat_dqn --seed 0 --preset fast --out runs/flat_dqn [--scenario nominal] [--install]

The baseline a user would try first: one DQN picks highway-env's discrete meta-actions (LANE_LEFT,
IDLE, LANE_RIGHT, FASTER, SLOWER) once per second for highway-env's ``MDPVehicle``, in the paper's
scenario, with the hierarchical agent's observation. Reward (``highway_lc_hrl.baselines.FLAT_KEYS``):
+10 when the lane change into the target lane completes, the project's ``collision_reward`` (-100)
on a crash, -0.2 per second. Hyperparameters: the ``flat_dqn`` stage of ``train/hyperparams/<preset>.yml``
(the same schema as the other stages). Seeds as every training script: env ``i`` is seeded
``1000 seed + i`` (evaluation uses 10^6 and up).

``--install`` installs the model as the bundle ``highway_lc_hrl/pretrained/flat-dqn-v0/`` (the
layout of every shipped model: ``policy.zip`` and a ``manifest.json`` with the command, env config,
budget, wall time, versions and SHA-256; :func:`install`): the shipped model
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
from highway_lc_hrl.files import pretrained_path
from highway_lc_hrl.hierarchy.bundle import FLAT_FORMAT, FLAT_PARTS, write_manifest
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
    stage_args,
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
    args = stage_args(args, settings)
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


def install(model: Path, out: Path, command: str, target: Path | None = None) -> Path:
    """Install a trained model and its record as a bundle (``pretrained/flat-dqn-v0/``).

    The bundle has the layout of every shipped model (:mod:`highway_lc_hrl.hierarchy.bundle`,
    format ``FLAT_FORMAT``): the model zip, copied byte for byte as ``policy.zip``, and a
    ``manifest.json`` with its SHA-256, the complete training env config (the evaluation takes the
    agent's keys from it, see ``evaluate/agents.py`` ``AGENT_KEYS``), the package versions and the
    training record (command, seed, preset, scenario, budget, wall time, hyperparameters).

    :param model: the trained model (``<out>/model.zip``).
    :param out: the run's directory (holds ``run.json``).
    :param command: the command line that made it (recorded in the manifest).
    :param target: the bundle directory; default ``pretrained/flat-dqn-v0``.
    :returns: the bundle directory.
    """
    record = json.loads((out / "run.json").read_text())
    directory = target if target is not None else pretrained_path(INSTALL_NAME)
    directory.mkdir(parents=True, exist_ok=True)
    policy = directory / f"{FLAT_PARTS[0]}.zip"
    shutil.copyfile(model, policy)
    metadata = {
        "command": command,
        "env_id": record["env_id"],
        "env_overrides": record["env_overrides"],
        "seed": record["args"]["seed"],
        "preset": record["args"]["preset"],
        "training_scenario": record["scenario"],
        "training_steps": record["total_timesteps"],
        "training_seconds": round(float(record["seconds"]), 1),
        "hyperparameters": record["hyperparameters"],
    }
    return write_manifest(
        directory, {FLAT_PARTS[0]: (policy, "DQN")}, record["env_config"], metadata, FLAT_FORMAT
    )


def main() -> None:
    """Command line: ``python -m train.flat_dqn --seed 0 --preset fast [--install]``."""
    parser = argument_parser(__doc__ or "")
    parser.add_argument("--scenario", choices=sorted(SCENARIOS), default="nominal", help="training scenario")
    parser.add_argument(
        "--install", action="store_true", help=f"install as the bundle pretrained/{INSTALL_NAME}/"
    )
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
        if args.n_envs is not None:
            command += f" --n-envs {args.n_envs}"
        print(f"installed as {install(path, Path(args.out), command)}")


if __name__ == "__main__":
    main()
