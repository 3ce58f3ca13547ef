"""Train the flat DQN baseline: SB3 DQN end to end on ``flat-lane-change-v0`` (no hierarchy).

    python -m train.flat_dqn --seed 0 --preset fast --out runs/flat_dqn [--scenario nominal] [--install]

The baseline a user would try first: one DQN picks highway-env's discrete meta-actions (LANE_LEFT,
IDLE, LANE_RIGHT, FASTER, SLOWER) once per second for highway-env's ``MDPVehicle``, in the paper's
scenario, with the hierarchical agent's observation. Reward (``highway_lc_hrl.baselines.FLAT_KEYS``):
+10 when the lane change into the target lane completes, the project's ``collision_reward`` (-100)
on a crash, -0.2 per second. Hyperparameters: ``train/hyperparams/flat_dqn.yml``. Seeds as every
training script: env ``i`` is seeded ``1000 seed + i`` (evaluation uses 10^6 and up).

``--install`` copies the model to ``highway_lc_hrl/pretrained/flat-dqn-v0.zip`` with a sidecar
``flat-dqn-v0.json`` (command, env config, budget, wall time, versions, SHA-256): the shipped model
``python -m evaluate --agent flat-dqn`` loads.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml
from stable_baselines3 import DQN

import highway_lc_hrl
from highway_lc_hrl.baselines import FlatLaneChangeEnv
from highway_lc_hrl.envs.config import merge_config
from highway_lc_hrl.envs.scenarios import SCENARIOS, scenario_config
from highway_lc_hrl.hierarchy.agent import package_versions
from train.common import (
    HYPERPARAMS,
    Timer,
    TrainArgs,
    args_from,
    argument_parser,
    callbacks,
    configure_logger,
    make_vec_env,
    setup_torch,
    write_run_record,
)

PRESET_FILE = HYPERPARAMS / "flat_dqn.yml"
INSTALL_NAME = "flat-dqn-v0"


class FlatEnvFactory:
    """Picklable ``index -> flat-lane-change-v0`` with a fixed config."""

    def __init__(self, config: dict[str, Any]) -> None:
        self.config = config

    def __call__(self, index: int = 0) -> gym.Env:
        return gym.make("highway_lc_hrl.baselines:flat-lane-change-v0", config=self.config)


def flat_settings(preset: str) -> tuple[dict[str, Any], dict[str, Any], int]:
    """(env config overrides, DQN kwargs, total timesteps) of a preset of ``flat_dqn.yml``."""
    data = yaml.safe_load(PRESET_FILE.read_text())
    if preset not in data:
        raise ValueError(f"{PRESET_FILE} has no preset {preset!r}; choose from {sorted(data)}")
    section = data[preset]
    return dict(section.get("env") or {}), dict(section["algo"]), int(section["total_timesteps"])


def train_flat_dqn(args: TrainArgs, scenario: str = "nominal") -> Path:
    """Train the flat DQN; returns the saved model's path (``<out>/model.zip``)."""
    # 1. Settings: the preset's env overrides, then the training scenario.
    setup_torch(args.seed)
    env_overrides, algo_kwargs, preset_steps = flat_settings(args.preset)
    total_timesteps = args.total_timesteps or preset_steps
    config = FlatLaneChangeEnv.default_config()
    merge_config(config, env_overrides)
    merge_config(config, scenario_config(scenario))
    out = Path(args.out)

    # 2. Envs: n_envs seeded training envs (and an evaluation env on other seeds, if asked for).
    factory = FlatEnvFactory(config)
    env = make_vec_env(factory, args.n_envs, args.seed, out / "monitor")

    # 3. The learner: SB3 DQN, absolute epsilon schedule.
    algo = dict(algo_kwargs)
    exploration_steps = int(algo.pop("exploration_steps", total_timesteps // 2))
    algo["exploration_fraction"] = min(1.0, exploration_steps / total_timesteps)
    model = DQN("MlpPolicy", env, seed=args.seed, device=args.device, verbose=args.verbose, **algo)
    configure_logger(model, args, out, "flat_dqn")

    # 4. Learn, with the episode / loss logs.
    with Timer() as timer:
        model.learn(
            total_timesteps=total_timesteps,
            callback=callbacks(args, out, factory),
            progress_bar=args.progress_bar,
            tb_log_name="flat_dqn",
        )
    env.close()

    # 5. Save the model and what produced it.
    path = out / "model.zip"
    model.save(path)
    write_run_record(
        out,
        args,
        {
            "stage": "flat_dqn",
            "env_id": "flat-lane-change-v0",
            "scenario": scenario,
            "env_overrides": env_overrides,
            "env_config": config,
            "algorithm": "DQN",
            "hyperparameters": algo_kwargs,
            "total_timesteps": total_timesteps,
            "seconds": timer.seconds,
            "model": str(path),
        },
    )
    return path


def install(model: Path, out: Path, command: str) -> Path:
    """Copy a trained model and its record into the package (``pretrained/flat-dqn-v0.zip``)."""
    record = json.loads((out / "run.json").read_text())
    target_dir = Path(highway_lc_hrl.__file__).resolve().parent / "pretrained"
    target_dir.mkdir(parents=True, exist_ok=True)
    target = target_dir / f"{INSTALL_NAME}.zip"
    shutil.copyfile(model, target)
    sidecar = {
        "format": "highway_lc_hrl.flat_dqn",
        "env_id": "flat-lane-change-v0",
        # The preset's env keys, and the complete training config (the evaluation takes the agent's
        # keys from it, see evaluate/agents.py AGENT_KEYS).
        "env_config": record["env_overrides"],
        "training_env_config": record["env_config"],
        "sha256": hashlib.sha256(target.read_bytes()).hexdigest(),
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
