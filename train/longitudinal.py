"""Training of one longitudinal adjustment module with QuadraticQ (section III.B).

``python -m train.car_following`` and ``python -m train.gap_adjustment`` call :func:`train_module`:
same QuadraticQ structure (Fig. 3), different env and reward (R_C, eq. (8)-(10); R_A, eq. (11)-(13)).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import TD3
from stable_baselines3.common.noise import NormalActionNoise

import highway_lc_hrl  # noqa: F401  (registers the envs)
from highway_lc_hrl import QuadraticQ
from train.common import (
    Timer,
    TrainArgs,
    args_from,
    argument_parser,
    callbacks,
    configure_logger,
    make_vec_env,
    setup_torch,
    stage_settings,
    write_run_record,
)


class _EnvFactory:
    """Picklable ``index -> env`` for SubprocVecEnv."""

    def __init__(self, env_id: str, config: dict[str, Any]) -> None:
        self.env_id = env_id
        self.config = config

    def __call__(self, index: int = 0) -> gym.Env:
        return gym.make(f"highway_lc_hrl:{self.env_id}", config=self.config)


ALGORITHMS = ("QuadraticQ", "TD3")


def train_module(stage: str, env_id: str, args: TrainArgs, algorithm: str = "QuadraticQ") -> Path:
    """Train the ``stage`` module on ``env_id``; returns the saved model's path (``<out>/model.zip``).

    :param stage: ``car_following`` or ``gap_adjustment`` (the preset section).
    :param env_id: the registered env id it learns on.
    :param args: the run's arguments.
    :param algorithm: ``QuadraticQ`` (the paper's) or ``TD3`` (the baseline a user would pick instead).
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    # 1. Settings: the preset's env config and QuadraticQ hyperparameters (section IV.B values).
    setup_torch(args.seed)
    env_config, algo_kwargs, preset_steps = stage_settings(args.preset, stage, algorithm)
    total_timesteps = args.total_timesteps or preset_steps
    out = Path(args.out)

    # 2. Envs: n_envs seeded training envs, one evaluation env on other seeds.
    factory = _EnvFactory(env_id, env_config)
    env = make_vec_env(factory, args.n_envs, args.seed, out / "monitor")

    # 3. The learner: QuadraticQ with the networks of Fig. 3 (or TD3 with Gaussian action noise).
    if algorithm == "QuadraticQ":
        model: QuadraticQ | TD3 = QuadraticQ(
            "MlpPolicy", env, seed=args.seed, device=args.device, verbose=args.verbose, **algo_kwargs
        )
    else:
        kwargs = dict(algo_kwargs)
        sigma = float(kwargs.pop("action_noise_std", 0.1)) * float(env.action_space.high[0])
        model = TD3(
            "MlpPolicy",
            env,
            action_noise=NormalActionNoise(np.zeros(1), sigma * np.ones(1)),
            seed=args.seed,
            device=args.device,
            verbose=args.verbose,
            **kwargs,
        )
    configure_logger(model, args, out, stage)

    # 4. Learn, with Fig. 6 logs, evaluation (best model) and checkpoints.
    with Timer() as timer:
        model.learn(
            total_timesteps=total_timesteps,
            callback=callbacks(args, out, factory),
            progress_bar=args.progress_bar,
            tb_log_name=stage,
        )
    env.close()

    # 5. Save the final model and what produced it.
    path = out / "model.zip"
    model.save(path)
    write_run_record(
        out,
        args,
        {
            "stage": stage,
            "env_id": env_id,
            "env_config": env_config,
            "algorithm": algorithm,
            "hyperparameters": algo_kwargs,
            "total_timesteps": total_timesteps,
            "seconds": timer.seconds,
            "model": str(path),
        },
    )
    return path


def main(stage: str, env_id: str, description: str) -> None:
    parser = argument_parser(description)
    parser.add_argument("--algorithm", choices=ALGORITHMS, default="QuadraticQ")
    ns = parser.parse_args()
    args = args_from(ns, default_out=f"runs/{stage}")
    path = train_module(stage, env_id, args, ns.algorithm)
    print(f"saved {path}")
