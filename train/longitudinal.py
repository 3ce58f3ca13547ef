"""Training of one longitudinal adjustment module with QuadraticQ (section III.B).

``python -m train.car_following`` and ``python -m train.gap_adjustment`` call :func:`train_module`:
same QuadraticQ structure (Fig. 3), different env and reward (R_C, eq. (8)-(10); R_A, eq. (11)-(13)).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import spaces
from stable_baselines3 import TD3
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise

from highway_lc_hrl import QuadraticQ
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
from train.presets import STAGES

ALGORITHMS = ("QuadraticQ", "TD3")


MODULE_STAGES = ("car_following", "gap_adjustment")


def train_module(
    stage: str, args: TrainArgs, algorithm: str = "QuadraticQ", callback: BaseCallback | None = None
) -> Path:
    """Train the ``stage`` module on its env; returns the saved model's path (``<out>/model.zip``).

    :param stage: ``car_following`` (on ``car-following-v0``) or ``gap_adjustment`` (on
        ``gap-adjustment-v0``): the preset section and the env (:data:`train.common.STAGES`).
    :param args: the run's arguments.
    :param algorithm: ``QuadraticQ`` (the paper's) or ``TD3`` (the baseline a user would pick instead).
    :param callback: one more SB3 callback for the learning (see :func:`train.common.run_stage`).
    :raises ValueError: for an unknown ``stage`` or ``algorithm``.
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    if stage not in MODULE_STAGES:
        raise ValueError(f"stage must be one of {MODULE_STAGES}, got {stage!r}")
    # 1. Settings: the preset's env config and QuadraticQ hyperparameters (section IV.B values).
    setup_torch(args.seed)
    settings = settings_for(args, stage, algorithm)
    args = stage_args(args, settings)
    total_timesteps = args.total_timesteps or settings.total_timesteps

    # 2. Envs: n_envs seeded training envs (and an evaluation env on other seeds, if asked for), each
    # episode under one of the preset's env profiles when the stage has them.
    factory = EnvFactory(STAGES[stage].gym_id, settings.env_config, profiles=settings.env_profiles)
    env = make_vec_env(factory, args.n_envs, args.seed, Path(args.out) / "monitor")

    # 3. The learner: QuadraticQ with the networks of Fig. 3 (or TD3 with Gaussian action noise).
    if algorithm == "QuadraticQ":
        model: QuadraticQ | TD3 = QuadraticQ("MlpPolicy", env, **learner_kwargs(args), **settings.algo)
    else:
        kwargs = dict(settings.algo)
        assert isinstance(env.action_space, spaces.Box)  # [m/s^2], eq. (3)
        sigma = float(kwargs.pop("action_noise_std", 0.1)) * float(env.action_space.high[0])
        model = TD3(
            "MlpPolicy",
            env,
            action_noise=NormalActionNoise(np.zeros(1), sigma * np.ones(1)),
            **learner_kwargs(args),
            **kwargs,
        )

    # 4. Learn (Fig. 6 logs, best model, checkpoints), save the model and run.json.
    return run_stage(
        model,
        args,
        stage,
        total_timesteps,
        factory,
        {
            "env_id": STAGES[stage].env_id,
            "env_config": settings.env_config,
            **({"env_profiles": settings.env_profiles} if settings.env_profiles else {}),
            "algorithm": algorithm,
            "hyperparameters": settings.algo,
        },
        callback,
    )


def main(stage: str, description: str) -> None:
    """Command line of one module stage (``python -m train.car_following`` / ``train.gap_adjustment``).

    :param stage: ``car_following`` or ``gap_adjustment``.
    :param description: the ``--help`` text.
    """
    parser = argument_parser(description)
    parser.add_argument("--algorithm", choices=ALGORITHMS, default="QuadraticQ")
    ns = parser.parse_args()
    args = args_from(ns, default_out=f"runs/{stage}")
    path = train_module(stage, args, ns.algorithm)
    print(f"saved {path}")
