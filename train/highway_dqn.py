"""Train highway-env's canonical DQN recipe on ``highway-fast-v0``: the peer of ``highway-lane-change-v0``.

    python -m train.highway_dqn --seed 0 --out models/highway-dqn/seed-0

What a highway-env user runs first: ``scripts/sb3_highway_dqn.py`` of the HighwayEnv repository,
SB3 DQN on highway-env's own ``highway-fast-v0`` with its own observation (``Kinematics``) and
actions (``DiscreteMetaAction``: LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER, one per second), and
its reward. Hyperparameters: the ``highway_dqn`` section of ``train/hyperparams/<preset>.yml``,
the recipe's values in both presets (MLP [256, 256], lr 5e-4, buffer 15,000, batch 32, gamma 0.8,
target update every 50 steps, 20,000 steps). Seeds as every training script: env ``i`` is seeded
``1000 seed + i``. Writes ``<out>/model.zip``, ``run.json`` and the logs (``logs/``), as every stage.
"""

from __future__ import annotations

from pathlib import Path

from stable_baselines3 import DQN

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


def train_highway_dqn(args: TrainArgs) -> Path:
    """Train the recipe; returns the saved model's path (``<out>/model.zip``).

    :param args: the run's arguments.
    """
    # 1. Settings: the preset's highway_dqn section (highway-fast-v0's own config, unchanged).
    setup_torch(args.seed)
    settings = settings_for(args, "highway_dqn", algorithm="DQN")
    args = stage_args(args, settings)
    total_timesteps = args.total_timesteps or settings.total_timesteps
    config = dict(settings.env_config)

    # 2. Envs: n_envs seeded highway-fast-v0 envs.
    factory = EnvFactory(STAGES["highway_dqn"].gym_id, config)
    env = make_vec_env(factory, args.n_envs, args.seed, Path(args.out) / "monitor")

    # 3. The learner: SB3 DQN with the recipe's hyperparameters.
    model = DQN("MlpPolicy", env, **learner_kwargs(args), **dqn_kwargs(settings.algo, total_timesteps))

    # 4. Learn, save the model and run.json.
    return run_stage(
        model,
        args,
        "highway_dqn",
        total_timesteps,
        factory,
        {
            "env_id": STAGES["highway_dqn"].env_id,
            "env_overrides": config,
            "algorithm": "DQN",
            "hyperparameters": settings.algo,
            "recipe": "HighwayEnv scripts/sb3_highway_dqn.py",
        },
    )


def main() -> None:
    """Command line: ``python -m train.highway_dqn --seed 0 --out models/highway-dqn/seed-0``."""
    parser = argument_parser(__doc__ or "")
    ns = parser.parse_args()
    args = args_from(ns, default_out="runs/highway_dqn")
    print(f"saved {train_highway_dqn(args)}")


if __name__ == "__main__":
    main()
