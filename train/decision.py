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
from typing import Any

import gymnasium as gym
from stable_baselines3 import DQN

from highway_lc_hrl.hierarchy import LaneChangeDecisionEnv, LongitudinalModule, SMDPReplayBuffer
from train.common import (
    Timer,
    TrainArgs,
    args_from,
    argument_parser,
    callbacks,
    configure_logger,
    load_preset,
    make_vec_env,
    setup_torch,
    stage_settings,
    write_run_record,
)


class DecisionEnvFactory:
    """Picklable ``index -> lane-change-decision-v0`` with the frozen modules loaded from disk."""

    def __init__(
        self, config: dict[str, Any], car_following: str, gap_adjustment: str, algorithm: str = "QuadraticQ"
    ) -> None:
        self.config = config
        self.car_following = car_following
        self.gap_adjustment = gap_adjustment
        self.algorithm = algorithm

    def __call__(self, index: int = 0) -> gym.Env:
        from highway_lc_hrl.hierarchy.agent import ALGORITHMS

        cls = ALGORITHMS[self.algorithm]
        return LaneChangeDecisionEnv(
            config=self.config,
            car_following_policy=LongitudinalModule(cls.load(self.car_following, device="cpu")),
            gap_adjustment_policy=LongitudinalModule(cls.load(self.gap_adjustment, device="cpu")),
        )


def train_decision(
    args: TrainArgs, car_following: str, gap_adjustment: str, module_algorithm: str = "QuadraticQ"
) -> Path:
    """Train the DQN decision layer; returns the saved model's path (``<out>/model.zip``)."""
    # 1. Settings.
    setup_torch(args.seed)
    env_config, algo_kwargs, preset_steps = stage_settings(args.preset, "decision")
    total_timesteps = args.total_timesteps or preset_steps
    out = Path(args.out)
    for name, path in (("--car-following", car_following), ("--gap-adjustment", gap_adjustment)):
        if not Path(path).is_file():
            raise FileNotFoundError(f"{name} {path!r}: no such model file")

    # 2. Envs: the SMDP over the frozen modules.
    factory = DecisionEnvFactory(env_config, car_following, gap_adjustment, module_algorithm)
    reward_scale = float(load_preset(args.preset)["decision"].get("reward_scale", 1.0))
    env = make_vec_env(factory, args.n_envs, args.seed, out / "monitor", reward_scale=reward_scale)

    # 3. The learner: SB3 DQN, two hidden layers, SMDP discounts, absolute epsilon schedule.
    algo = dict(algo_kwargs)
    exploration_steps = int(algo.pop("exploration_steps", 300_000))
    algo["exploration_fraction"] = (
        exploration_steps / total_timesteps
    )  # > 1: epsilon still decaying at the end
    gamma = float(algo.get("gamma", 0.99))
    model = DQN(
        "MlpPolicy",
        env,
        replay_buffer_class=SMDPReplayBuffer,
        replay_buffer_kwargs={"gamma": gamma},
        seed=args.seed,
        device=args.device,
        verbose=args.verbose,
        **algo,
    )
    configure_logger(model, args, out, "decision")

    # 4. Learn.
    with Timer() as timer:
        model.learn(
            total_timesteps=total_timesteps,
            callback=callbacks(args, out, factory),
            progress_bar=args.progress_bar,
            tb_log_name="decision",
        )
    env.close()

    # 5. Save.
    path = out / "model.zip"
    model.save(path)
    write_run_record(
        out,
        args,
        {
            "stage": "decision",
            "env_id": "lane-change-decision-v0",
            "env_config": env_config,
            "algorithm": "DQN",
            "hyperparameters": {**algo_kwargs, "reward_scale": reward_scale},
            "total_timesteps": total_timesteps,
            "modules": {"car_following": car_following, "gap_adjustment": gap_adjustment},
            "seconds": timer.seconds,
            "model": str(path),
        },
    )
    return path


def main() -> None:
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
