"""Train the decision layer: DQN on ``lane-change-decision-v0`` over the two frozen modules.

    python -m train.decision --car-following runs/car_following/model.zip \
        --gap-adjustment runs/gap_adjustment/model.zip --seed 0 --preset fast --out runs/decision

Section III.A: a Q-network with two fully connected layers decides every ``decision_period``
control steps; the macro step is a semi-Markov transition whose bootstrap discount gamma^k the
:class:`~highway_lc_hrl.hierarchy.SMDPReplayBuffer` hands to SB3's DQN. The epsilon schedule of
section IV.B (1 -> 0.1) runs over an absolute number of learner steps (``exploration_steps``).
The learner sees the rewards times the preset's ``reward_scale`` (SB3's DQN uses a Huber loss,
whose unit gradient beyond errors of 1 makes a +100 lane-change reward propagate very slowly); the
logs keep the unscaled rewards.
"""

from __future__ import annotations

from pathlib import Path

from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from highway_lc_hrl.hierarchy import SMDPReplayBuffer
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


def train_decision(
    args: TrainArgs,
    car_following: str,
    gap_adjustment: str,
    module_algorithm: str = "QuadraticQ",
    callback: BaseCallback | None = None,
    stage: str = "decision",
) -> Path:
    """Train the DQN decision layer; returns the saved model's path (``<out>/model.zip``).

    :param args: the run's arguments.
    :param car_following: path of the frozen car-following module (``.zip``).
    :param gap_adjustment: path of the frozen gap-adjustment module (``.zip``).
    :param module_algorithm: the modules' class (``QuadraticQ`` or ``TD3``).
    :param callback: one more SB3 callback for the learning (see :func:`train.common.run_stage`).
    :param stage: ``decision`` (``lane-change-decision-v0``, the paper's task) or
        ``highway_decision`` (``highway-lane-change-decision-v0``, :mod:`train.highway`).
    :raises FileNotFoundError: when a module file does not exist, naming its option.
    """
    # 1. Settings.
    if stage not in ("decision", "highway_decision"):
        raise ValueError(f"stage must be 'decision' or 'highway_decision', got {stage!r}")
    setup_torch(args.seed)
    settings = settings_for(args, stage)
    args = stage_args(args, settings)
    total_timesteps = args.total_timesteps or settings.total_timesteps
    modules = {"car_following": car_following, "gap_adjustment": gap_adjustment}
    for name, path in modules.items():
        if not Path(path).is_file():
            raise FileNotFoundError(f"--{name.replace('_', '-')} {path!r}: no such model file")

    # 2. Envs: the SMDP over the frozen modules, each episode under one of the preset's env profiles
    #    (if any); the learner sees reward_scale times the rewards.
    factory = EnvFactory(
        STAGES[stage].gym_id, settings.env_config, modules, module_algorithm, settings.env_profiles
    )
    env = make_vec_env(
        factory, args.n_envs, args.seed, Path(args.out) / "monitor", reward_scale=settings.reward_scale
    )

    # 3. The learner: SB3 DQN, two hidden layers, SMDP discounts, absolute epsilon schedule.
    algo = dqn_kwargs(settings.algo, total_timesteps)
    model = DQN(
        "MlpPolicy",
        env,
        replay_buffer_class=SMDPReplayBuffer,
        replay_buffer_kwargs={"gamma": float(algo.get("gamma", 0.99))},
        **learner_kwargs(args),
        **algo,
    )

    # 4. Learn, save the model and run.json.
    return run_stage(
        model,
        args,
        stage,
        total_timesteps,
        factory,
        {
            "env_id": STAGES[stage].env_id,
            "env_config": settings.env_config,
            "env_profiles": settings.env_profiles,
            "algorithm": "DQN",
            "hyperparameters": {**settings.algo, "reward_scale": settings.reward_scale},
            "modules": modules,
        },
        callback,
    )


def main() -> None:
    """Command line: ``python -m train.decision --car-following A.zip --gap-adjustment B.zip``."""
    parser = argument_parser(__doc__ or "")
    parser.add_argument("--car-following", required=True, help="car-following module (.zip)")
    parser.add_argument("--gap-adjustment", required=True, help="gap-adjustment module (.zip)")
    parser.add_argument("--module-algorithm", default="QuadraticQ", help="algorithm of the two modules")
    ns = parser.parse_args()
    args = args_from(ns, default_out="runs/decision")
    path = train_decision(args, ns.car_following, ns.gap_adjustment, ns.module_algorithm)
    print(f"saved {path}")


if __name__ == "__main__":
    main()
