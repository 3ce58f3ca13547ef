"""One evaluation: an agent on a scenario for N seeded episodes -> metrics.json, episodes.csv, videos.

Episode ``i`` is reset with seed ``seed + i``. The default first seed, 1_000_000, keeps evaluation
disjoint from training: the training scripts seed env ``i`` of a run with ``--seed s`` at
``1000 s + i`` (and its evaluation env at ``1000 s + 999``), below 10^6 for any ``s < 999``.
Every agent and scenario uses the same seeds, so the initial scenes are paired across agents.

Safety is sampled after every simulation frame (``per_frame=True``), comfort comes from the ego's
per-frame telemetry (``record_trajectory=True``): the same resolution for every agent.
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym

from evaluate.agents import EvalAgent
from highway_lc_hrl.files import sha256_of_files
from highway_lc_hrl.metrics import EpisodeMetrics, aggregate, json_safe, run_episode, write_csv
from highway_lc_hrl.recording import record_episodes

#: First evaluation seed; training seeds are below it.
EVAL_SEED = 1_000_000
#: Format of metrics.json (bumped when its meaning changes; the report's cache checks it).
FORMAT_VERSION = 3


def command_line(prog: str, argv: Sequence[str] | None) -> str:
    """The command that ran, for the records: ``prog`` and the arguments (``sys.argv[1:]`` when
    ``argv`` is None), shell-quoted."""
    return " ".join([prog, *(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))])


def source_fingerprint() -> str:
    """SHA-256 of the Python sources that determine an evaluation's numbers (not the models):
    the package ``highway_lc_hrl/`` and ``evaluate/agents.py`` / ``evaluate/core.py``.

    Stored in every ``metrics.json``: the report does not reuse a cached result made by other code.
    """
    import highway_lc_hrl

    package = Path(highway_lc_hrl.__file__).resolve().parent
    here = Path(__file__).resolve().parent
    files = [(f"highway_lc_hrl/{f.relative_to(package)}", f) for f in sorted(package.rglob("*.py"))]
    files += [(f"evaluate/{name}", here / name) for name in ("agents.py", "core.py")]
    return sha256_of_files(files)


class ResetPolicyOnReset(gym.Wrapper):
    """Calls ``policy.reset()`` at every ``env.reset`` (the hierarchical agent holds its decision)."""

    def __init__(self, env: gym.Env, policy: Any) -> None:
        super().__init__(env)
        self.policy = policy

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()
        return self.env.reset(**kwargs)


def run_episodes(
    agent: EvalAgent,
    scenario: str,
    episodes: int,
    seed: int = EVAL_SEED,
    noise_std: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[EpisodeMetrics]:
    """Run ``episodes`` seeded episodes and return their metrics.

    :param agent: the agent.
    :param scenario: a scenario name.
    :param episodes: number of episodes, >= 1.
    :param seed: seed of the first episode; episode ``i`` gets ``seed + i``.
    :param noise_std: sensor noise of ``sensor-noise`` (default: the scenario's).
    :param overrides: env config keys to change after the scenario's.
    :param progress: called with (episodes done, episodes) after each episode.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    env = agent.make_env(scenario, noise_std, overrides)
    policy = agent.make_policy(env)
    wrapped = ResetPolicyOnReset(env, policy)
    results = []
    try:
        for i in range(episodes):
            results.append(run_episode(wrapped, policy, seed=seed + i, per_frame=True))
            if progress is not None:
                progress(i + 1, episodes)
    finally:
        wrapped.close()
    return results


def record_videos(
    agent: EvalAgent,
    scenario: str,
    count: int,
    out_dir: Path,
    seed: int = EVAL_SEED,
    noise_std: float | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> list[Path]:
    """mp4s of the first ``count`` evaluation episodes (same seeds), real time.

    :return: the video paths (``<agent>-<scenario>-episode-<i>.mp4``, episode i has seed ``seed + i``).
    """
    env = agent.make_env(scenario, noise_std, overrides, render_mode="rgb_array")
    policy = agent.make_policy(env)
    wrapped = ResetPolicyOnReset(env, policy)
    try:
        return record_episodes(
            wrapped, policy, out_dir, episodes=count, seed=seed, name_prefix=f"{agent.name}-{scenario}"
        )
    finally:
        wrapped.close()


def evaluate(
    agent: EvalAgent,
    scenario: str,
    episodes: int,
    out: Path | None = None,
    seed: int = EVAL_SEED,
    noise_std: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    record: int = 0,
    command: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Evaluate, aggregate and (with ``out``) write ``metrics.json``, ``episodes.csv`` and videos.

    :return: the ``metrics.json`` content: agent, scenario, seeds, env config, the :func:`aggregate`
        summary, wall time, versions, command.
    """
    if record < 0:
        raise ValueError(f"record must be >= 0, got {record!r}")
    config = agent.env_config(scenario, noise_std, overrides)
    start = time.perf_counter()
    results = run_episodes(agent, scenario, episodes, seed, noise_std, overrides, progress)
    seconds = time.perf_counter() - start
    from highway_lc_hrl.hierarchy.bundle import package_versions

    data: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        "agent": agent.name,
        "agent_info": agent.info,
        "scenario": scenario,
        "noise_std": noise_std,
        "env_id": agent.env_id,
        "simulator": agent.simulator,
        "episodes": episodes,
        "seeds": {"first": seed, "last": seed + episodes - 1, "rule": "episode i is reset with seed + i"},
        "sampling": {"safety": "every simulation frame", "comfort": "per-frame ego telemetry"},
        "overrides": dict(overrides or {}),
        "env_config": config,
        "summary": aggregate(results),
        "seconds": round(seconds, 2),
        "seconds_per_episode": round(seconds / episodes, 4),
        "versions": package_versions(),
        "source_sha256": source_fingerprint(),
        "command": command,
    }
    data = json_safe(data)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "episodes.csv", results)
        if record > 0:
            videos = record_videos(agent, scenario, record, out / "videos", seed, noise_std, overrides)
            data["videos"] = [str(p) for p in videos]
        (out / "metrics.json").write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    return data


def stderr_progress(label: str) -> Callable[[int, int], None]:
    """A progress callback printing ``label: done/total`` to stderr about every 10 %."""
    start = time.perf_counter()

    def report(done: int, total: int) -> None:
        step = max(1, total // 10)
        if done % step == 0 or done == total:
            elapsed = time.perf_counter() - start
            eta = elapsed / done * (total - done)
            print(f"{label}: {done}/{total} episodes, {elapsed:.0f} s, ~{eta:.0f} s left", file=sys.stderr)

    return report
