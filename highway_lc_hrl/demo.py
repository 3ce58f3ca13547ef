"""The main job: the shipped pretrained agent on seeded ``lane-change-v0`` episodes, with a video.

    python -m highway_lc_hrl.demo [--episodes 50] [--seed 1000000] [--video-dir videos/demo]

Runs :meth:`HierarchicalAgent.pretrained` (the DQN decision layer over the two QuadraticQ modules)
on ``--episodes`` episodes seeded ``seed, seed + 1, ...`` (evaluation seeds, disjoint from the
training seeds), prints a table (collision rate, lane-change success rate, mean time to complete,
peak lateral acceleration, ...) and writes one real-time mp4 of the first episode.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from highway_lc_hrl.hierarchy import HierarchicalAgent
from highway_lc_hrl.metrics import EpisodeMetrics, aggregate, run_episode

#: Metrics the demo prints, with their labels.
SUMMARY = (
    ("collision_rate", "collision rate"),
    ("lane_change_success_rate", "lane-change success rate (completed, no collision)"),
    ("aborts", "aborts per episode"),
    ("time_to_complete", "time to complete the lane change [s]"),
    ("lane_change_duration", "lane-change manoeuvre duration [s]"),
    ("peak_lateral_acceleration", "peak lateral acceleration [m/s^2]"),
    ("peak_lateral_jerk", "peak lateral jerk, 0.5 s average [m/s^3]"),
    ("lateral_acceleration_above_iso_rate", "episodes with lateral acceleration above 3 m/s^2"),
    ("peak_longitudinal_deceleration", "peak deceleration [m/s^2]"),
    ("peak_longitudinal_jerk", "peak longitudinal jerk, 0.5 s average [m/s^3]"),
    ("peak_deceleration_2s", "peak deceleration, 2 s average [m/s^2]"),
    ("hard_braking_undemanded_rate", "episodes with undemanded hard braking (2 s above 3.5 m/s^2)"),
    ("mean_speed", "mean speed [m/s]"),
)


@dataclass
class DemoArgs:
    """:param episodes: evaluated episodes. :param seed: seed of the first one.
    :param video_dir: where the mp4 goes. :param bundle: a bundle directory instead of the shipped one."""

    episodes: int = 50
    seed: int = 1_000_000
    video_dir: str = "videos/demo"
    bundle: str | None = None


def _rows(summary: dict) -> list[tuple[str, str]]:
    rows = []
    metrics = summary["metrics"]
    for key, label in SUMMARY:
        entry = metrics.get(key)
        if entry is None or entry.get("estimate") is None:
            rows.append((label, "n/a"))
            continue
        if entry["kind"] == "rate":
            text = (
                f"{100 * entry['estimate']:.1f} % ({entry['successes']}/{entry['n']}; 95 % CI "
                f"{100 * entry['ci_low']:.1f}-{100 * entry['ci_high']:.1f} %)"
            )
        else:
            ci = f"{entry['ci_low']:.2f}-{entry['ci_high']:.2f}"
            text = f"{entry['estimate']:.2f} (95 % CI {ci}; n={entry['n']})"
        rows.append((label, text))
    return rows


def main(args: DemoArgs) -> list[EpisodeMetrics]:
    """Run the demo; returns the per-episode metrics."""
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    import torch

    torch.set_num_threads(1)
    from highway_lc_hrl.recording import record_episodes

    start = time.perf_counter()
    agent = HierarchicalAgent.load(args.bundle) if args.bundle else HierarchicalAgent.pretrained()
    source = args.bundle or str(HierarchicalAgent.pretrained_path())
    env = agent.make_env(config={"record_trajectory": True})
    episodes = []
    for i in range(args.episodes):
        agent.reset()
        episodes.append(run_episode(env, agent, seed=args.seed + i))
    env.close()
    summary = aggregate(episodes)

    print(f"HierarchicalAgent from {source}")
    print(f"trained with: {agent.metadata.get('command', 'unknown')}")
    print(f"{args.episodes} lane-change-v0 episodes, seeds {args.seed}-{args.seed + args.episodes - 1}\n")
    print("| metric | value |\n|---|---|")
    for label, text in _rows(summary):
        print(f"| {label} | {text} |")

    video_env = agent.make_env(render_mode="rgb_array")
    agent.reset()
    paths = record_episodes(
        video_env, agent, Path(args.video_dir), episodes=1, seed=args.seed, name_prefix="hrl-lane-change"
    )
    video_env.close()
    print(f"\nvideo of episode seed {args.seed}: {paths[0]}")
    print(f"done in {time.perf_counter() - start:.1f} s")
    return episodes


def _parse() -> DemoArgs:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=DemoArgs.episodes)
    p.add_argument("--seed", type=int, default=DemoArgs.seed)
    p.add_argument("--video-dir", default=DemoArgs.video_dir)
    p.add_argument("--bundle", default=None, help="a bundle directory instead of the shipped agent")
    ns = p.parse_args()
    return DemoArgs(episodes=ns.episodes, seed=ns.seed, video_dir=ns.video_dir, bundle=ns.bundle)


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main(_parse())
