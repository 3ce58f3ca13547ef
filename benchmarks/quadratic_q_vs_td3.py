"""QuadraticQ against SB3's TD3 on the same task, with the same budget and seeds.

For each seed, both algorithms are trained one after the other (so that they share the machine's load),
then evaluated greedily (``deterministic=True``) on a separately seeded env. The table reports the final
evaluation return (mean +- std over seeds of the per-seed mean over ``--eval-episodes``) and the wall time
of ``learn()``, with the ratios QuadraticQ / TD3. On a shared machine absolute times are noisy: read the
ratio, measured side by side in one run.

Hyperparameters come from rl-zoo3 style yaml files: QuadraticQ's from
``train/hyperparams/zoo_quadratic_q.yml`` and TD3's from rl-zoo3's own ``hyperparams/td3.yml`` (its tuned
entry, e.g. ``Pendulum-v1``: gamma 0.98, learning_starts 10000, Gaussian action noise 0.1, net [400, 300]).
For an env without a TD3 entry (``car-following-v0``), TD3 runs with SB3's defaults plus Gaussian action
noise of 0.1 (the zoo's usual choice), and the table says so. ``--timesteps`` overrides both budgets.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/quadratic_q_vs_td3.py --env Pendulum-v1 --timesteps 20000 \
        --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
import yaml
from stable_baselines3 import TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from torch import nn

import highway_lc_hrl  # noqa: F401  (registers the package's envs)
from highway_lc_hrl import QuadraticQ

REPO = Path(__file__).resolve().parents[1]
QQ_CONF = REPO / "train" / "hyperparams" / "zoo_quadratic_q.yml"
#: Keys of rl-zoo3 yaml entries that are not constructor arguments and that this script does not emulate.
UNSUPPORTED_ZOO_KEYS = ("normalize", "n_envs", "env_wrapper", "vec_env_wrapper", "frame_stack", "callback")


def default_td3_conf() -> Path | None:
    """rl-zoo3's TD3 hyperparameter file, if rl-zoo3 is installed.

    :return: its path, or None
    """
    try:
        import rl_zoo3
    except ImportError:
        return None
    path = Path(rl_zoo3.__file__).parent / "hyperparams" / "td3.yml"
    return path if path.is_file() else None


@dataclass
class BenchmarkArgs:
    """Command-line arguments.

    :param env: gymnasium env id (with a bounded Box action space)
    :param timesteps: training budget per run [env steps]; None: the QuadraticQ yaml's ``n_timesteps``
    :param seeds: seeds, one run of each algorithm per seed
    :param eval_episodes: greedy evaluation episodes per run
    :param qq_conf: rl-zoo3 style yaml with QuadraticQ's hyperparameters
    :param td3_conf: rl-zoo3 style yaml with TD3's (default: rl-zoo3's own td3.yml)
    :param qq_params: overrides of QuadraticQ's hyperparameters, ``key:value`` (value parsed as yaml)
    :param td3_params: overrides of TD3's hyperparameters, ``key:value``
    :param threads: torch threads
    :param json_out: optional path for the raw results (per seed)
    """

    env: str = "Pendulum-v1"
    timesteps: int | None = None
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    eval_episodes: int = 10
    qq_conf: Path = QQ_CONF
    td3_conf: Path | None = field(default_factory=default_td3_conf)
    qq_params: dict[str, Any] = field(default_factory=dict)
    td3_params: dict[str, Any] = field(default_factory=dict)
    threads: int = 1
    json_out: Path | None = None

    @classmethod
    def parse(cls, argv: list[str] | None = None) -> BenchmarkArgs:
        """Parse the command line.

        :param argv: arguments (default: ``sys.argv[1:]``)
        :return: the arguments
        """
        defaults = cls()
        parser = argparse.ArgumentParser(
            description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
        )
        parser.add_argument("--env", default=defaults.env)
        parser.add_argument("--timesteps", type=int, default=defaults.timesteps)
        parser.add_argument("--seeds", type=int, nargs="+", default=defaults.seeds)
        parser.add_argument("--eval-episodes", type=int, default=defaults.eval_episodes)
        parser.add_argument("--qq-conf", type=Path, default=defaults.qq_conf)
        parser.add_argument("--td3-conf", type=Path, default=defaults.td3_conf)
        parser.add_argument("--qq-params", nargs="+", default=[], metavar="KEY:VALUE")
        parser.add_argument("--td3-params", nargs="+", default=[], metavar="KEY:VALUE")
        parser.add_argument("--threads", type=int, default=defaults.threads)
        parser.add_argument("--json-out", type=Path, default=None)
        ns = parser.parse_args(argv)
        args = cls(
            env=ns.env,
            timesteps=ns.timesteps,
            seeds=list(ns.seeds),
            eval_episodes=ns.eval_episodes,
            qq_conf=ns.qq_conf,
            td3_conf=ns.td3_conf,
            qq_params=_parse_overrides(parser, ns.qq_params),
            td3_params=_parse_overrides(parser, ns.td3_params),
            threads=ns.threads,
            json_out=ns.json_out,
        )
        if args.timesteps is not None and args.timesteps <= 0:
            parser.error(f"--timesteps must be positive, got {args.timesteps}")
        if args.eval_episodes <= 0:
            parser.error(f"--eval-episodes must be positive, got {args.eval_episodes}")
        return args


def _parse_overrides(parser: argparse.ArgumentParser, items: list[str]) -> dict[str, Any]:
    """Parse ``key:value`` overrides (as rl-zoo3's ``-params``), values read as yaml scalars.

    :param parser: for error messages
    :param items: the strings
    :return: the overrides
    """
    overrides: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition(":")
        if not sep or not key:
            parser.error(f"override {item!r} is not of the form key:value")
        overrides[key] = yaml.safe_load(value)
    return overrides


@dataclass
class Preset:
    """Constructor keyword arguments for one algorithm, from a zoo entry.

    :param kwargs: keyword arguments (action noise excluded: it is built per run)
    :param n_timesteps: the entry's budget [env steps]
    :param noise: ``(type, std)`` of the action noise, or None
    :param source: where the values come from (printed with the table)
    """

    kwargs: dict[str, Any]
    n_timesteps: int | None
    noise: tuple[str, float] | None
    source: str


def load_preset(conf: Path | None, env_id: str, fallback: Preset | None = None) -> Preset:
    """Read an rl-zoo3 hyperparameter entry and turn it into constructor arguments.

    :param conf: the yaml file (None: use ``fallback``)
    :param env_id: the entry's key
    :param fallback: preset used when the file has no entry for ``env_id``
    :return: the preset
    """
    entries: dict[str, Any] = {}
    if conf is not None:
        with open(conf) as f:
            entries = yaml.safe_load(f) or {}
    if env_id not in entries:
        if fallback is None:
            raise ValueError(f"no hyperparameters for {env_id!r} in {conf}")
        return fallback
    entry = dict(entries[env_id])
    bad = [key for key in UNSUPPORTED_ZOO_KEYS if key in entry]
    if bad:
        raise ValueError(f"{conf}:{env_id}: keys {bad} are not supported by this benchmark")
    entry.pop("policy", None)
    n_timesteps = int(float(entry.pop("n_timesteps"))) if "n_timesteps" in entry else None
    noise = None
    if "noise_type" in entry:
        noise = (str(entry.pop("noise_type")), float(entry.pop("noise_std")))
    if isinstance(entry.get("policy_kwargs"), str):
        # The zoo evaluates this string too; only dict() and torch.nn are in scope here.
        entry["policy_kwargs"] = eval(entry["policy_kwargs"], {"__builtins__": {}, "dict": dict, "nn": nn})
    if isinstance(entry.get("train_freq"), list):
        entry["train_freq"] = tuple(entry["train_freq"])
    for key in ("learning_rate", "gamma", "tau"):
        if key in entry:
            entry[key] = float(entry[key])
    return Preset(entry, n_timesteps, noise, f"{_display_path(conf)} [{env_id}]")


def _display_path(path: Path | None) -> str:
    """A short, machine-independent name for a config file.

    :param path: the file
    :return: its path relative to the repository or to site-packages
    """
    if path is None:
        return "-"
    resolved = path.resolve()
    if resolved.is_relative_to(REPO / ".venv") or "site-packages" in resolved.parts:
        parts = resolved.parts
        return "/".join(parts[parts.index("site-packages") + 1 :]) if "site-packages" in parts else str(path)
    if resolved.is_relative_to(REPO):
        return str(resolved.relative_to(REPO))
    return str(path)


def make_noise(noise: tuple[str, float] | None, n_actions: int) -> Any:
    """Build the SB3 action noise named in a zoo entry.

    :param noise: ``(type, std)``, type ``"normal"`` or ``"ornstein-uhlenbeck"``
    :param n_actions: action dimension
    :return: the noise object, or None
    """
    if noise is None:
        return None
    kind, std = noise
    if "normal" in kind:
        return NormalActionNoise(np.zeros(n_actions), std * np.ones(n_actions))
    if "ornstein-uhlenbeck" in kind:
        return OrnsteinUhlenbeckActionNoise(np.zeros(n_actions), std * np.ones(n_actions))
    raise ValueError(f"unknown noise_type {kind!r}")


@dataclass
class RunResult:
    """One training run.

    :param algo: algorithm name
    :param seed: seed
    :param eval_return: mean greedy return over the evaluation episodes
    :param eval_std: its std over episodes
    :param wall_time: duration of ``learn()`` [s]
    """

    algo: str
    seed: int
    eval_return: float
    eval_std: float
    wall_time: float


def run_one(
    algo_cls: type[BaseAlgorithm], preset: Preset, args: BenchmarkArgs, seed: int, steps: int
) -> RunResult:
    """Train and evaluate one algorithm with one seed.

    :param algo_cls: ``QuadraticQ`` or ``TD3``
    :param preset: its hyperparameters
    :param args: benchmark arguments
    :param seed: seed of the model and training env
    :param steps: training budget [env steps]
    :return: the result
    """
    env = Monitor(gym.make(args.env))
    action_space = env.action_space
    assert isinstance(action_space, gym.spaces.Box)
    noise = make_noise(preset.noise, int(np.prod(action_space.shape)))
    model = algo_cls("MlpPolicy", env, seed=seed, action_noise=noise, verbose=0, **preset.kwargs)
    start = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - start
    eval_env = Monitor(gym.make(args.env))
    eval_env.reset(seed=10_000 + seed)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
    env.close()
    eval_env.close()
    return RunResult(algo_cls.__name__, seed, float(mean), float(std), wall)


def _mean_std(values: list[float]) -> tuple[float, float]:
    return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def table(results: list[RunResult], steps: int, args: BenchmarkArgs, presets: dict[str, Preset]) -> str:
    """Markdown summary: per algorithm, then the QuadraticQ / TD3 ratios.

    :param results: all runs
    :param steps: training budget [env steps]
    :param args: benchmark arguments
    :param presets: hyperparameters per algorithm name
    :return: the table, with a header line naming the setting
    """
    lines = [
        f"{args.env}, {steps} training steps, seeds {args.seeds}, {args.eval_episodes} greedy evaluation "
        "episodes per run",
        "",
        "| algorithm | eval return (mean ± std over seeds) | learn() wall time [s] | env steps/s |",
        "|---|---:|---:|---:|",
    ]
    summary: dict[str, tuple[float, float]] = {}
    for name in ("QuadraticQ", "TD3"):
        runs = [r for r in results if r.algo == name]
        ret, ret_sd = _mean_std([r.eval_return for r in runs])
        wall, wall_sd = _mean_std([r.wall_time for r in runs])
        summary[name] = (ret, wall)
        lines.append(
            f"| {name} | {ret:.1f} ± {ret_sd:.1f} | {wall:.1f} ± {wall_sd:.1f} | {steps / wall:.0f} |"
        )
    (qq_ret, qq_wall), (td3_ret, td3_wall) = summary["QuadraticQ"], summary["TD3"]
    ret_ratio = f"{qq_ret / td3_ret:.2f}" if td3_ret != 0 else "n/a"
    lines.append(f"| QuadraticQ / TD3 | {ret_ratio} | {qq_wall / td3_wall:.2f} | {td3_wall / qq_wall:.2f} |")
    lines += [
        "",
        "Per seed (eval return, wall time [s]): "
        + "; ".join(f"{r.algo} s{r.seed}: {r.eval_return:.1f}, {r.wall_time:.1f}" for r in results),
        "",
        "A return ratio > 1 means a *more negative* return when returns are negative (as on Pendulum-v1).",
        "Hyperparameters: " + "; ".join(f"{name} from {p.source}" for name, p in presets.items()) + ".",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> str:
    """Run the benchmark and print the table.

    :param argv: command-line arguments
    :return: the table
    """
    args = BenchmarkArgs.parse(argv)
    th.set_num_threads(args.threads)
    td3_fallback = Preset({}, None, ("normal", 0.1), "SB3 defaults + normal action noise 0.1 (no zoo entry)")
    presets = {
        "QuadraticQ": load_preset(args.qq_conf, args.env),
        "TD3": load_preset(args.td3_conf, args.env, fallback=td3_fallback),
    }
    for name, overrides in (("QuadraticQ", args.qq_params), ("TD3", args.td3_params)):
        if overrides:
            presets[name].kwargs.update(overrides)
            presets[name].source += " with " + ", ".join(f"{k}={v!r}" for k, v in overrides.items())
    steps = args.timesteps or presets["QuadraticQ"].n_timesteps
    if steps is None:
        raise ValueError("no --timesteps and no n_timesteps in the QuadraticQ entry")
    results: list[RunResult] = []
    for seed in args.seeds:
        for name, algo_cls in (("QuadraticQ", QuadraticQ), ("TD3", TD3)):
            result = run_one(algo_cls, presets[name], args, seed, steps)
            results.append(result)
            print(
                f"# {name} seed {seed}: return {result.eval_return:.1f} ± {result.eval_std:.1f}, "
                f"{result.wall_time:.1f} s",
                file=sys.stderr,
                flush=True,
            )
    text = table(results, steps, args, presets)
    print(text)
    if args.json_out is not None:
        payload = {
            "args": {k: str(v) for k, v in asdict(args).items()},
            "steps": steps,
            "runs": [asdict(r) for r in results],
        }
        args.json_out.write_text(json.dumps(payload, indent=2))
    return text


if __name__ == "__main__":
    main()
