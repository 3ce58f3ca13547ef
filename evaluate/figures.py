"""The paper's figures, regenerated: ``python -m evaluate.figures [--bundle DIR] [--out docs/figures]``.

- ``fig6_training.png`` (Fig. 6): training loss and episode reward against learner steps, one column
  per training stage (car following, gap adjustment, decision), from the training logs
  (``episodes.csv``, ``losses.csv``) that ``train/`` writes. Looked up in ``--logs DIR`` or in the
  bundle: ``<dir>/<stage>/logs/`` (a ``train.pipeline --out`` directory), ``<dir>/logs/<stage>/``,
  ``<dir>/training_logs/<stage>/`` or ``<dir>/<stage>/``.
- ``fig7_adjustment.png`` (Fig. 7): the car-following module on ``car-following-v0`` from the
  paper's typical initial condition (leader at 35.5 m/s, ego at 17 m/s, 68 m apart): ego and
  leader speed, and the distance with the desired distance of eq. (6), against time.
- ``fig8_lane_change.png`` (Fig. 8): the agent's first completed lane change on ``nominal`` from
  ``--seed`` on: (a) longitudinal velocity and yaw acceleration against time, (b) the x-y
  trajectory of the ego's centre with the quintic reference it tracked.
- ``fig9_lane_change_comparison.png`` (not in the paper): lateral offset and lateral acceleration
  against time since the lane-change start, for the first completed lane change of each available
  agent (same search from ``--seed``), with the ISO 11270 limit.

Every trace comes from the per-frame ego telemetry (``record_trajectory=True``).
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import FuncFormatter

from evaluate.agents import AGENTS, EvalAgent, ModelNotFoundError, build_agent, merged_config
from evaluate.core import EVAL_SEED, ResetPolicyOnReset
from highway_lc_hrl.envs.config import TYPICAL_INITIAL_CONDITION
from highway_lc_hrl.metrics import ISO_LATERAL_ACCELERATION

STAGES = ("car_following", "gap_adjustment", "decision")
STAGE_TITLES = {
    "car_following": "car-following module",
    "gap_adjustment": "gap-adjustment module",
    "decision": "decision layer (DQN)",
}
FIGURES = ("fig6", "fig7", "fig8", "fig9")
DPI = 120


def _save(fig: Any, out: Path) -> Path:
    """Lay out, write ``out`` (PNG at :data:`DPI`, creating its directory) and close the figure."""
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out


# ============================================================================ Fig. 6


def find_training_logs(root: Path) -> dict[str, Path]:
    """Stage -> the directory holding its ``episodes.csv`` (see the module docstring)."""
    found: dict[str, Path] = {}
    for stage in STAGES:
        for candidate in (
            root / stage / "logs",
            root / "logs" / stage,
            root / "training_logs" / stage,
            root / stage,
        ):
            if (candidate / "episodes.csv").is_file():
                found[stage] = candidate
                break
    return found


def read_csv_columns(path: Path) -> dict[str, np.ndarray]:
    """Numeric columns of a CSV file with a header (empty arrays when it has no rows)."""
    if not path.is_file():
        return {}
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
        names = rows[0].keys() if rows else []
    return {name: np.array([float(r[name]) for r in rows], dtype=np.float64) for name in names}


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (shorter at the start), same length as ``values``."""
    if values.size == 0:
        return values
    window = max(1, min(window, values.size))
    cumulative = np.cumsum(np.insert(values, 0, 0.0))
    out = np.empty_like(values)
    for i in range(values.size):
        lo = max(0, i + 1 - window)
        out[i] = (cumulative[i + 1] - cumulative[lo]) / (i + 1 - lo)
    return out


def plot_training(logs: Mapping[str, Path], out: Path) -> Path:
    """Fig. 6: loss (top) and episode reward (bottom) against learner steps, one column per stage.

    :param logs: stage -> directory with ``episodes.csv`` (and ``losses.csv``).
    :param out: the PNG to write.
    :raises ValueError: without any stage.
    """
    stages = [s for s in STAGES if s in logs]
    if not stages:
        raise ValueError("no training logs (episodes.csv) found")
    fig, axes = plt.subplots(2, len(stages), figsize=(4.2 * len(stages), 6.0), squeeze=False)
    for column, stage in enumerate(stages):
        losses = read_csv_columns(logs[stage] / "losses.csv")
        episodes = read_csv_columns(logs[stage] / "episodes.csv")
        ax = axes[0][column]
        if losses and losses["loss"].size:
            steps, loss = losses["timesteps"], losses["loss"]
            ax.plot(steps, loss, color="tab:blue", alpha=0.3, lw=0.8, label="loss")
            ax.plot(steps, moving_average(loss, 20), color="tab:blue", lw=1.6, label="moving average (20)")
            if np.all(loss > 0):
                ax.set_yscale("log")
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no loss logged", ha="center", va="center", transform=ax.transAxes)
        ax.set_title(STAGE_TITLES[stage])
        ax.set_xlabel("learner steps")
        ax.set_ylabel("training loss")
        ax.grid(alpha=0.3)
        ax = axes[1][column]
        if episodes and episodes["episode_return"].size:
            steps, ret = episodes["timesteps"], episodes["episode_return"]
            ax.plot(steps, ret, ".", color="tab:orange", alpha=0.35, ms=3, label="episode")
            ax.plot(steps, moving_average(ret, 50), color="tab:red", lw=1.6, label="moving average (50)")
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no episode logged", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel("learner steps")
        ax.set_ylabel("episode reward")
        ax.grid(alpha=0.3)
    thousands = FuncFormatter(lambda x, _: f"{x / 1000:g}k" if x else "0")
    for ax in axes.flat:
        ax.xaxis.set_major_formatter(thousands)
    fig.suptitle("Fig. 6: training loss and episode reward")
    return _save(fig, out)


# ============================================================================ Fig. 7


def adjustment_trace(agent: Any, seed: int = EVAL_SEED, steps: int = 200) -> dict[str, np.ndarray]:
    """The car-following module from the typical initial condition, on ``car-following-v0``.

    :param agent: a :class:`~highway_lc_hrl.hierarchy.HierarchicalAgent`.
    :param seed: reset seed (places the other traffic).
    :param steps: control steps to run (fewer if the episode ends).
    :return: ``t`` [s], ``v_ego``, ``v_leader`` [m/s], ``distance`` (centre to centre) and
        ``desired_distance`` (eq. (6)) [m], ``acceleration`` [m/s^2].
    """
    import gymnasium as gym

    config = merged_config(agent.env_config, TYPICAL_INITIAL_CONDITION)
    env = gym.make("highway_lc_hrl:car-following-v0", config=config)
    obs, info = env.reset(seed=seed)
    base: Any = env.unwrapped
    rows: list[tuple[float, ...]] = []

    def sample(info: Mapping[str, Any], acceleration: float) -> None:
        ego, leader = base.vehicle, base.leader  # the true states, not the (range-limited) sensors
        rows.append(
            (
                float(base.time),
                float(ego.speed),
                float(leader.speed),
                float(leader.position[0] - ego.position[0]),
                float(info["rewards"]["desired_following_distance"]),
                acceleration,
            )
        )

    sample(info, 0.0)
    for _ in range(steps):
        a = float(agent.car_following(obs))
        obs, _, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        sample(info, a)
        if terminated or truncated:
            break
    env.close()
    data = np.array(rows)
    names = ("t", "v_ego", "v_leader", "distance", "desired_distance", "acceleration")
    return {name: data[:, i] for i, name in enumerate(names)}


def adjustment_summary(trace: Mapping[str, np.ndarray], tolerance: float = 1.0) -> str:
    """The issue's Fig. 7 target in one sentence: when the speed difference first falls below
    ``tolerance`` [m/s], the smallest distance, and the largest speed overshoot (ego faster than the
    leader, which would close the distance) after that.

    :param trace: :func:`adjustment_trace`'s output.
    :param tolerance: speed-difference threshold [m/s].
    """
    t, dv = trace["t"], trace["v_ego"] - trace["v_leader"]
    matched = np.flatnonzero(np.abs(dv) < tolerance)
    when = f"from t = {t[matched[0]]:.1f} s" if matched.size else f"never within {t[-1]:.1f} s"
    overshoot = float(np.max(dv[matched[0] :])) if matched.size else float("nan")
    return (
        f"|v_ego - v_leader| < {tolerance:g} m/s {when}; distance {trace['distance'][0]:.1f} m at the start, "
        f"{np.min(trace['distance']):.1f} m at least, {trace['distance'][-1]:.1f} m after {t[-1]:.1f} s "
        f"(eq. (6) desired distance {trace['desired_distance'][-1]:.1f} m); largest speed overshoot after "
        f"the match {overshoot:+.2f} m/s."
    )


def plot_adjustment(trace: Mapping[str, np.ndarray], out: Path) -> Path:
    """Fig. 7: speeds (top) and distance (bottom) against time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.0, 5.5), sharex=True)
    t = trace["t"]
    top.plot(t, trace["v_ego"], color="tab:red", label="ego")
    top.plot(t, trace["v_leader"], color="tab:blue", ls="--", label="leader")
    top.set_ylabel("speed [m/s]")
    top.legend()
    top.grid(alpha=0.3)
    bottom.plot(t, trace["distance"], color="tab:green", label="distance to the leader (centre to centre)")
    bottom.plot(t, trace["desired_distance"], color="k", ls=":", label="desired distance d_ego, eq. (6)")
    bottom.set_xlabel("time [s] (control step 0.1 s)")
    bottom.set_ylabel("distance [m]")
    bottom.legend()
    bottom.grid(alpha=0.3)
    fig.suptitle(
        "Fig. 7: adjustment step, typical initial condition\n(leader 35.5 m/s, ego 17 m/s, 68 m apart)"
    )
    return _save(fig, out)


# ============================================================================ Fig. 8 and 9


def lane_change_trace(
    agent: EvalAgent, seed: int = EVAL_SEED, max_episodes: int = 50, scenario: str = "nominal"
) -> dict[str, Any] | None:
    """The first completed, collision-free lane change of an agent from ``seed`` on.

    :return: ``seed``, ``start`` / ``end`` [s] (the manoeuvre), the telemetry arrays
        (:meth:`EgoTelemetry.as_arrays`), ``reference`` (planned quintic waypoints, (n, 2) [m], or
        ``None`` for highway-env's controllers), ``origin_y`` / ``target_y`` (lane centres [m]);
        ``None`` if no episode of ``max_episodes`` completes a lane change.
    """
    env = agent.make_env(scenario)
    policy = agent.make_policy(env)
    wrapped = ResetPolicyOnReset(env, policy)
    try:
        for i in range(max_episodes):
            obs, _ = wrapped.reset(seed=seed + i)
            base: Any = wrapped.unwrapped
            reference = None
            done = False
            while not done:
                obs, _, terminated, truncated, _ = wrapped.step(_action(policy, obs))
                done = terminated or truncated
                ref = getattr(base.vehicle, "reference", None)
                if reference is None and ref is not None and base.phase == "executing":
                    reference = np.asarray(ref.waypoints(200), dtype=np.float64)
            ego = base.vehicle
            if base.lane_change_completed and not ego.crashed:
                lane_width = float(base.config["lane_width"])
                return {
                    "seed": seed + i,
                    "start": float(ego.lane_change_start_time),
                    "end": float(ego.lane_change_end_time),
                    "telemetry": ego.telemetry.as_arrays(),
                    "reference": reference,
                    "origin_y": float(base.config["ego_lane"]) * lane_width,
                    "target_y": float(base.config["target_lane"]) * lane_width,
                }
    finally:
        wrapped.close()
    return None


def _action(policy: Any, observation: Any) -> Any:
    predict = getattr(policy, "predict", None)
    if callable(predict):
        return predict(observation, deterministic=True)[0]
    return policy(observation)


def _window(trace: Mapping[str, Any], before: float = 2.0, after: float = 2.0) -> np.ndarray:
    t = trace["telemetry"]["t"]
    mask: np.ndarray = (t >= trace["start"] - before) & (t <= trace["end"] + after)
    return mask


def plot_lane_change(trace: Mapping[str, Any], out: Path, agent_name: str = "hrl") -> Path:
    """Fig. 8: (a) longitudinal velocity and yaw acceleration, (b) x-y trajectory with the reference."""
    a = trace["telemetry"]
    w = _window(trace)
    t = a["t"][w]
    fig = plt.figure(figsize=(11.0, 5.5))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.0, 1.25])
    ax_v = fig.add_subplot(grid[0, 0])
    ax_yaw = fig.add_subplot(grid[1, 0], sharex=ax_v)
    ax_xy = fig.add_subplot(grid[:, 1])
    for ax in (ax_v, ax_yaw):
        ax.axvspan(trace["start"], trace["end"], color="0.9", label="lane change")
        ax.grid(alpha=0.3)
    ax_v.plot(t, a["longitudinal_speed"][w], color="tab:red")
    ax_v.set_ylabel("longitudinal velocity [m/s]")
    ax_v.set_title("(a) lane change kinematics")
    ax_v.legend(loc="best", fontsize=8)
    ax_yaw.plot(t, a["yaw_acceleration"][w], color="tab:purple")
    ax_yaw.set_ylabel("yaw acceleration [rad/s$^2$]")
    ax_yaw.set_xlabel("time [s]")
    ax_xy.plot(a["x"][w], a["y"][w], color="tab:red", lw=2.0, label="ego centre")
    reference = trace.get("reference")
    if reference is not None:
        ax_xy.plot(reference[:, 0], reference[:, 1], "k--", lw=1.2, label="quintic reference (planned)")
    for y, name in ((trace["origin_y"], "lane of origin"), (trace["target_y"], "target lane")):
        ax_xy.axhline(y, color="0.6", ls=":", lw=1.0)
        ax_xy.text(float(a["x"][w][0]), y, f" {name} centre", va="bottom", fontsize=8, color="0.4")
    ax_xy.invert_yaxis()  # as on screen: y points down, lane 0 is the leftmost
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m] (downwards, as on screen)")
    ax_xy.set_title("(b) lane change trajectory")
    ax_xy.legend(loc="best", fontsize=8)
    ax_xy.grid(alpha=0.3)
    fig.suptitle(
        f"Fig. 8: {agent_name} lane change (nominal, seed {trace['seed']}, "
        f"{trace['end'] - trace['start']:.1f} s from start to settle)"
    )
    return _save(fig, out)


def plot_lane_change_comparison(traces: Mapping[str, Mapping[str, Any]], out: Path) -> Path:
    """Lateral offset from the lane of origin and lateral acceleration against time since the start."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True)
    styles = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)))
    for index, (name, trace) in enumerate(traces.items()):
        style = styles[index % len(styles)]
        a = trace["telemetry"]
        w = _window(trace, before=1.0, after=1.0)
        t = a["t"][w] - trace["start"]
        offset = np.abs(a["y"][w] - trace["origin_y"])
        lateral = a["lateral_acceleration"][w]
        peak = float(np.nanmax(np.abs(lateral))) if np.any(np.isfinite(lateral)) else math.nan
        label = (
            f"{name} (seed {trace['seed']}, {trace['end'] - trace['start']:.1f} s, peak {peak:.1f} m/s$^2$)"
        )
        top.plot(t, offset, ls=style, lw=1.6, label=label)
        bottom.plot(t, lateral, ls=style, lw=1.6, label=name)
    top.set_ylabel("lateral offset [m]")
    top.legend(fontsize=8)
    top.grid(alpha=0.3)
    for sign in (-1, 1):
        bottom.axhline(sign * ISO_LATERAL_ACCELERATION, color="k", ls=":", lw=1.0)
    bottom.text(0.0, ISO_LATERAL_ACCELERATION, " ISO 11270 limit", va="bottom", fontsize=8)
    bottom.set_ylim(-8.0, 8.0)
    bottom.set_ylabel("lateral acceleration [m/s$^2$]")
    bottom.set_xlabel("time since the lane-change start [s]")
    bottom.grid(alpha=0.3)
    fig.suptitle(
        "Lane changes compared (nominal, first completed lane change of each agent)\n"
        "top: offset from the lane of origin; bottom: vehicle-frame lateral acceleration, axis cut at 8"
    )
    return _save(fig, out)


# ============================================================================ driver


def generate(
    out: Path,
    bundle: str | Path | None = None,
    logs: str | Path | None = None,
    seed: int = EVAL_SEED,
    figures: Sequence[str] = FIGURES,
    models: Mapping[str, str | Path | None] | None = None,
    lane_change_agent: str = "hrl",
) -> dict[str, str]:
    """Make the figures; returns figure -> PNG path, or a sentence saying why it was not made.

    :param out: output directory.
    :param bundle: the hierarchical agent's bundle (default the shipped ``hrl-v0``).
    :param logs: directory of the training logs for Fig. 6 (default: looked up in the bundle).
    :param seed: first seed of the searches of Fig. 7-9.
    :param figures: which of :data:`FIGURES`.
    :param models: agent -> model for Fig. 9 (default the shipped ones; missing ones are left out).
    :param lane_change_agent: the agent of Fig. 8 (``hrl`` by default; its model is ``bundle`` for
        ``hrl``, ``models[name]`` otherwise).
    """
    unknown = set(figures) - set(FIGURES)
    if unknown:
        raise ValueError(f"unknown figures {sorted(unknown)}; choose from {list(FIGURES)}")
    results: dict[str, str] = {}
    models = {**dict(models or {}), "hrl": bundle}
    agents: dict[str, EvalAgent] = {}
    missing: dict[str, str] = {}

    def agent(name: str) -> EvalAgent | None:
        """The agent ``name`` (built once), or ``None`` when its model is missing."""
        if name not in agents and name not in missing:
            try:
                agents[name] = build_agent(name, models.get(name))
            except ModelNotFoundError as exc:
                missing[name] = str(exc)
        return agents.get(name)

    if "fig6" in figures:
        hrl = agent("hrl") if logs is None else None
        root = Path(logs) if logs is not None else (Path(hrl.info["model"]) if hrl is not None else None)
        found = find_training_logs(root) if root is not None else {}
        if found:
            results["fig6"] = str(plot_training(found, out / "fig6_training.png"))
        elif root is None:
            results["fig6"] = f"not made: {missing['hrl']}"
        else:
            results["fig6"] = f"not made: no training logs (episodes.csv) under {str(root)!r}"
    if "fig7" in figures:
        hrl = agent("hrl")
        if hrl is None:
            results["fig7"] = f"not made: {missing['hrl']}"
        else:
            hierarchical: Any = getattr(hrl, "agent", None)
            trace7 = adjustment_trace(hierarchical, seed)
            results["fig7"] = str(plot_adjustment(trace7, out / "fig7_adjustment.png"))
            results["fig7_summary"] = adjustment_summary(trace7)
    traces: dict[str, dict[str, Any]] = {}
    if "fig8" in figures:
        chosen = agent(lane_change_agent)
        trace = lane_change_trace(chosen, seed) if chosen is not None else None
        if chosen is None:
            results["fig8"] = f"not made: {missing[lane_change_agent]}"
        elif trace is None:
            results["fig8"] = f"not made: {lane_change_agent} completed no lane change in 50 nominal episodes"
        else:
            traces[lane_change_agent] = trace
            results["fig8"] = str(plot_lane_change(trace, out / "fig8_lane_change.png", lane_change_agent))
    if "fig9" in figures:
        for name in AGENTS:
            if name == "hrl-now":  # the hrl agent's own executor and modules: nothing new to show
                continue
            other = agent(name) if name not in traces else None
            if other is not None:
                other_trace = lane_change_trace(other, seed)
                if other_trace is not None:
                    traces[name] = other_trace
        results["fig9"] = (
            str(plot_lane_change_comparison(traces, out / "fig9_lane_change_comparison.png"))
            if traces
            else "not made: no agent completed a lane change in 50 nominal episodes"
        )
    return results


def main(argv: Sequence[str] | None = None) -> dict[str, str]:
    """Run the CLI; returns figure -> path or reason."""
    p = argparse.ArgumentParser(
        prog="python -m evaluate.figures",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--bundle", default=None, help="hierarchical agent bundle (default the shipped hrl-v0)")
    p.add_argument("--logs", default=None, help="training logs directory for Fig. 6 (default: in the bundle)")
    p.add_argument("--out", default="docs/figures", help="output directory (default docs/figures)")
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"first seed (default {EVAL_SEED})")
    p.add_argument("--figures", nargs="+", default=list(FIGURES), choices=FIGURES, help="which figures")
    p.add_argument(
        "--lane-change-agent", default="hrl", choices=AGENTS, help="the agent of Fig. 8 (default hrl)"
    )
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    results = generate(
        Path(args.out),
        args.bundle,
        args.logs,
        args.seed,
        args.figures,
        lane_change_agent=args.lane_change_agent,
    )
    for name, result in results.items():
        print(f"{name}: {result}")
    return results


if __name__ == "__main__":
    main()
