"""highway-env's own highway: our hierarchy against highway-env's DQN recipe and its IDM + MOBIL.

    python -m evaluate.highway --workers 2 --episodes 100

Three agents, the same initial traffic (episode i reset with seed ``--seed + i``; a seed gives the
same scene in ``highway-fast-v0`` and ``highway-lane-change-v0``, tested), each over its training
seeds:

- ``hrl-highway``: our hierarchy on ``highway-lane-change-v0`` (bundles
  ``models/highway/seed-*/bundle``, ``python -m train.highway``): a DQN decision layer (keep, or a gap
  on either side) over the shipped longitudinal modules, quintic + Pure Pursuit, the safety layer;
- ``highway-dqn``: highway-env's canonical recipe (``scripts/sb3_highway_dqn.py``, models
  ``models/highway-dqn/seed-*/model.zip``, ``python -m train.highway_dqn``) on ``highway-fast-v0``
  with its own observation and meta-actions;
- ``idm-mobil``: ``highway-fast-v0`` with the ego replaced by highway-env's ``IDMVehicle`` (IDM +
  MOBIL, desired speed the top of ``reward_speed_range``, 30 m/s); no training.

Per episode, from every simulation frame of the ego (:func:`episode_metrics`): collision and fault
(:class:`~highway_lc_hrl.safety.fault.CollisionWitness`, the same rule for every agent), mean speed,
distance, lane changes to each side (the ego's nearest lane changing), peak lateral acceleration
``v dtheta/dt`` and its 0.5 s moving-average jerk, and highway-env's own return ``sum_t r_t dt`` (its
reward per second of driving, so that a 1 Hz and a 10 Hz env compare). Writes
``runs/highway/<agent>/seed-<k>/episodes.csv`` and the section "highway-env's highway" of
``docs/results.md`` between its markers.

Each (agent, training seed) cell is cached beside its episodes (``cell.json``): a rerun reuses a
cell made with the same model (its SHA-256), episodes, evaluation seed, highway-env version and
code (the package's and the evaluators' sources), and runs the others; ``--fresh`` runs them all.
So a comparison interrupted, or extended by a new training seed, only runs what it lacks.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import json
import math
import multiprocessing
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from highway_env.envs.highway_env import HighwayEnvFast
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle

from evaluate.core import EVAL_SEED, command_line
from highway_lc_hrl.evaluation.stats import mean_confidence_interval, wilson_interval
from highway_lc_hrl.safety.fault import CollisionWitness
from highway_lc_hrl.vehicle.telemetry import moving_average_jerk

AGENTS: tuple[str, ...] = ("hrl-highway", "highway-dqn", "idm-mobil")
SECTION_START = "<!-- highway:start -->"
SECTION_END = "<!-- highway:end -->"
#: Lateral acceleration [m/s^2] of ISO 11270's comfort bound.
ISO_LATERAL = 3.0


class _FrameRoad(Road):
    """highway-env's ``Road`` calling ``frame_hook()`` (when set) after every ``step``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.frame_hook: Any = None

    def step(self, dt: float) -> None:
        super().step(dt)
        if self.frame_hook is not None:
            self.frame_hook()


class RecordedHighwayFast(HighwayEnvFast):
    """``highway-fast-v0`` unchanged but for a per-frame hook on its road (``road.frame_hook``, set
    after each reset), and (``idm_mobil``) the ego replaced by highway-env's ``IDMVehicle`` with MOBIL
    at the same pose.

    :param idm_mobil: drive the ego by IDM + MOBIL (desired speed: the top of ``reward_speed_range``).
    """

    def __init__(self, idm_mobil: bool = False, **kwargs: Any) -> None:
        self.idm_mobil = idm_mobil
        super().__init__(**kwargs)

    def _create_road(self) -> None:
        # HighwayEnv._create_road, with the hooked road class
        self.road = _FrameRoad(
            network=RoadNetwork.straight_road_network(self.config["lanes_count"], speed_limit=30),
            np_random=self.np_random,
            record_history=self.config["show_trajectories"],
        )

    def _create_vehicles(self) -> None:
        super()._create_vehicles()
        if not self.idm_mobil:
            return
        old = self.controlled_vehicles[0]
        ego = IDMVehicle(
            self.road,
            old.position,
            heading=old.heading,
            speed=old.speed,
            target_speed=float(self.config["reward_speed_range"][1]),
            enable_lane_change=True,
        )
        self.road.vehicles[self.road.vehicles.index(old)] = ego
        self.controlled_vehicles[0] = ego


@dataclass
class HighwayEpisode:
    """One episode's metrics (see the module docstring)."""

    agent: str
    training_seed: int
    seed: int
    collision: bool
    at_fault: bool
    duration: float  # [s]
    distance: float  # [m]
    mean_speed: float  # [m/s]
    lane_changes_left: int
    lane_changes_right: int
    peak_lateral_acceleration: float  # [m/s^2]
    peak_lateral_jerk: float  # [m/s^3]
    highway_env_return: float  # [reward s]


def episode_metrics(
    agent: str,
    training_seed: int,
    seed: int,
    frames: Sequence[tuple[float, float, float, float, int]],
    collision: bool,
    at_fault: bool,
    highway_env_return: float,
) -> HighwayEpisode:
    """An episode's metrics from its ego frames ``(t [s], x [m], heading [rad], speed [m/s], lane)``."""
    t = np.array([f[0] for f in frames])
    x = np.array([f[1] for f in frames])
    heading = np.unwrap(np.array([f[2] for f in frames]))
    speed = np.array([f[3] for f in frames])
    lanes = [f[4] for f in frames]
    left = sum(1 for a, b in itertools.pairwise(lanes) if b < a)
    right = sum(1 for a, b in itertools.pairwise(lanes) if b > a)
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    a_lat = np.full(len(t), math.nan)
    if len(t) > 1:
        a_lat[1:] = speed[1:] * np.diff(heading) / np.diff(t)
    peak_a = float(np.nanmax(np.abs(a_lat))) if len(t) > 1 else math.nan
    jerk = moving_average_jerk(t, a_lat) if len(t) > 2 else np.array([math.nan])
    peak_j = float(np.nanmax(np.abs(jerk))) if np.isfinite(jerk).any() else math.nan
    return HighwayEpisode(
        agent,
        training_seed,
        seed,
        collision,
        at_fault,
        duration,
        float(x[-1] - x[0]),
        float(np.trapezoid(speed, t) / duration) if duration > 0 else float(speed[0]),
        left,
        right,
        peak_a,
        peak_j,
        highway_env_return,
    )


def _lane(vehicle: Any) -> int:
    return int(vehicle.lane_index[2])


class _EgoRecorder:
    """Called after every simulation frame: the ego's frame and the fault witness's tracking."""

    def __init__(self, base: Any) -> None:
        self.base = base
        self.frames: list[tuple[float, float, float, float, int]] = []
        self.witness = CollisionWitness(base.road, base.vehicle)
        self.frequency = float(base.config["simulation_frequency"])

    def __call__(self, *_: Any) -> None:
        ego = self.base.vehicle
        now = len(self.frames) / self.frequency
        self.frames.append((now, float(ego.position[0]), float(ego.heading), float(ego.speed), _lane(ego)))
        self.witness.observe(now)


def run_agent(
    agent: str, training_seed: int, model: str | None, episodes: int, seed: int
) -> list[HighwayEpisode]:
    """Every episode of one agent (one training seed), in this process."""
    import torch

    torch.set_num_threads(1)
    results = []
    if agent == "hrl-highway":
        from highway_lc_hrl.hierarchy import HierarchicalAgent

        assert model is not None
        hrl = HierarchicalAgent.load(model)
        env = hrl.make_env()
        base = env.unwrapped
        policy: Any = hrl
        period = 1.0 / float(base.config["policy_frequency"])
    else:
        env = RecordedHighwayFast(idm_mobil=agent == "idm-mobil")
        base = env
        period = 1.0 / float(base.config["policy_frequency"])
        if agent == "highway-dqn":
            from stable_baselines3 import DQN

            assert model is not None
            dqn = DQN.load(model, device="cpu")
            policy = dqn
        else:
            policy = None
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        if agent == "hrl-highway":
            policy.reset()
        recorder = _EgoRecorder(base)
        recorder()
        if agent == "hrl-highway":
            handle = base.add_frame_callback(recorder)
        else:
            base.road.frame_hook = recorder
        total = 0.0
        done = False
        while not done:
            if policy is None:
                action: Any = 1  # IDLE: the IDM + MOBIL ego ignores it
            elif agent == "hrl-highway":
                action = policy.predict(obs)[0]
            else:
                action = int(np.asarray(policy.predict(obs, deterministic=True)[0]).reshape(-1)[0])
            obs, reward, terminated, truncated, info = env.step(action)
            step_reward = info["highway_env_reward"] if agent == "hrl-highway" else float(reward)
            total += float(step_reward) * period
            done = terminated or truncated
        if agent == "hrl-highway":
            base.remove_frame_callback(handle)
        else:
            base.road.frame_hook = None
        collision = recorder.witness.collision
        results.append(
            episode_metrics(
                agent,
                training_seed,
                seed + i,
                recorder.frames,
                bool(base.vehicle.crashed),
                bool(collision is not None and collision.at_fault),
                total,
            )
        )
    env.close()
    return results


def write_csv(path: Path, rows: Sequence[HighwayEpisode]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fields = list(asdict(rows[0]))
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow(asdict(row))


#: Version of ``cell.json``; a cell of another version is run again.
CELL_FORMAT = 1
_FIELD_TYPES = {"bool": lambda text: text == "True", "int": int, "float": float, "str": str}


def read_csv(path: Path) -> list[HighwayEpisode]:
    """The episodes :func:`write_csv` wrote."""
    fields = {f.name: _FIELD_TYPES[str(f.type)] for f in dataclasses.fields(HighwayEpisode)}
    with path.open(newline="") as f:
        return [
            HighwayEpisode(**{name: fields[name](value) for name, value in row.items()})  # type: ignore[arg-type]
            for row in csv.DictReader(f)
        ]


def cell_identity(
    agent: str, training_seed: int, model: str | None, episodes: int, seed: int
) -> dict[str, Any]:
    """What a cached cell must have been made with to be reused (the model by content, not path)."""
    import highway_env

    from evaluate.core import source_fingerprint
    from highway_lc_hrl.files import sha256
    from highway_lc_hrl.hierarchy.bundle import bundle_sha256

    if model is None:
        model_sha256 = None
    elif agent == "hrl-highway":
        model_sha256 = bundle_sha256(model)  # the manifest and its parts, not the training logs
    else:
        model_sha256 = sha256(model)
    return {
        "format": CELL_FORMAT,
        "agent": agent,
        "training_seed": training_seed,
        "model_sha256": model_sha256,
        "episodes": episodes,
        "seed": seed,
        "highway_env": highway_env.__version__,
        "source_sha256": source_fingerprint(),
        "evaluator_sha256": sha256(Path(__file__)),
    }


def cached_cell(directory: Path, identity: Mapping[str, Any]) -> tuple[list[HighwayEpisode], float] | None:
    """The episodes and run time [s] of the cell in ``directory`` if it was made as ``identity``."""
    record, episodes = directory / "cell.json", directory / "episodes.csv"
    if not (record.is_file() and episodes.is_file()):
        return None
    try:
        data = json.loads(record.read_text())
    except json.JSONDecodeError:
        return None
    if any(data.get(key) != value for key, value in identity.items()):
        return None
    rows = read_csv(episodes)
    if len(rows) != identity["episodes"]:
        return None
    return rows, float(data["seconds"])


def write_cell(
    directory: Path,
    identity: Mapping[str, Any],
    model: str | None,
    rows: list[HighwayEpisode],
    seconds: float,
) -> None:
    """The cell's episodes.csv and cell.json (``identity``, the model path, the run time [s])."""
    write_csv(directory / "episodes.csv", rows)
    record = {**identity, "model": model, "seconds": round(seconds, 1)}
    (directory / "cell.json").write_text(json.dumps(record, indent=2) + "\n")


def _timed_run(
    agent: str, training_seed: int, model: str | None, episodes: int, seed: int
) -> tuple[list[HighwayEpisode], float]:
    start = time.perf_counter()
    rows = run_agent(agent, training_seed, model, episodes, seed)
    return rows, time.perf_counter() - start


def _models(agent: str, root: Path) -> dict[int, str | None]:
    if agent == "idm-mobil":
        return {0: None}
    pattern = "seed-*/bundle/manifest.json" if agent == "hrl-highway" else "seed-*/model.zip"
    found: dict[int, str | None] = {}
    for path in sorted(root.glob(pattern)):
        directory = path.parent.parent if agent == "hrl-highway" else path.parent
        model = path.parent if agent == "hrl-highway" else path
        found[int(directory.name.split("-", 1)[1])] = str(model)
    return found


def summary(rows: Sequence[HighwayEpisode]) -> dict[str, Any]:
    """The table's quantities for a set of episodes."""
    n = len(rows)
    km = sum(max(r.distance, 0.0) for r in rows) / 1000.0
    peaks = [r.peak_lateral_acceleration for r in rows if math.isfinite(r.peak_lateral_acceleration)]
    jerks = [r.peak_lateral_jerk for r in rows if math.isfinite(r.peak_lateral_jerk)]
    crashes = sum(r.collision for r in rows)
    low, high = wilson_interval(crashes, n)
    return {
        "episodes": n,
        "collision": {"rate": crashes / n, "low": low, "high": high},
        "at_fault": sum(r.at_fault for r in rows) / n,
        "speed": mean_confidence_interval([r.mean_speed for r in rows]).mean,
        "distance": float(np.mean([r.distance for r in rows])),
        "left_per_km": sum(r.lane_changes_left for r in rows) / km if km > 0 else math.nan,
        "right_per_km": sum(r.lane_changes_right for r in rows) / km if km > 0 else math.nan,
        "peak_lateral_acceleration": float(np.mean(peaks)) if peaks else math.nan,
        "lateral_above_iso": sum(p > ISO_LATERAL for p in peaks) / n,
        "peak_lateral_jerk": float(np.mean(jerks)) if jerks else math.nan,
        "highway_env_return": mean_confidence_interval([r.highway_env_return for r in rows]).mean,
    }


def _cells_text(cells: tuple[int, int, float] | None) -> str:
    if cells is None:
        return ""
    run, reused, cell_seconds = cells
    return (
        f" ({run} cells run, {reused} reused from the cache; the cells' own run times sum to "
        f"{cell_seconds:.0f} s)"
    )


def _rate(value: float) -> str:
    return f"{100 * value:.1f}"


def section(
    results: Mapping[str, Mapping[int, Sequence[HighwayEpisode]]],
    command: str,
    seconds: float,
    cells: tuple[int, int, float] | None = None,
) -> str:
    """The markdown section (between its markers)."""
    header = (
        "| agent | training seeds | episodes | collision % | at-fault % | speed [m/s] | distance [m] | "
        "LC left / km | LC right / km | peak a_lat [m/s^2] | a_lat > 3 % | peak lat. jerk [m/s^3] | "
        "highway-env return |"
    )
    lines = [
        SECTION_START,
        "## highway-env's highway",
        "",
        f"> Generated by `{command}` in {seconds:.0f} s{_cells_text(cells)}; do not edit by hand, rerun "
        "the command. Per-episode data under `runs/highway/<agent>/seed-<k>/episodes.csv`.",
        "",
        "The same initial traffic for every agent (highway-env's `highway-fast-v0` scene for the seed): "
        "`hrl-highway`, our hierarchy on `highway-lane-change-v0` (`python -m train.highway`: a decision "
        "layer trained with the learner and budget of highway-env's recipe, over the shipped longitudinal "
        "modules); `highway-dqn`, highway-env's canonical recipe (`scripts/sb3_highway_dqn.py`, "
        "`python -m train.highway_dqn`) on `highway-fast-v0`; `idm-mobil`, highway-env's IDM + MOBIL as "
        "the ego. Every metric comes from the ego's simulation frames (10 Hz for ours, 5 Hz for "
        "highway-fast-v0), the fault rule is `highway_lc_hrl.safety.fault` for all (`CollisionWitness`), "
        "and the highway-env return is its reward integrated over time (`sum r dt`, at most 30 in a "
        "30 s episode). Rows: pooled over the training seeds, then each seed.",
        "",
        header,
        "|" + "---|" * 13,
    ]

    def row(name: str, seeds: str, rows: Sequence[HighwayEpisode]) -> str:
        s = summary(rows)
        low, high = s["collision"]["low"], s["collision"]["high"]
        return (
            f"| {name} | {seeds} | {s['episodes']} | {_rate(s['collision']['rate'])} "
            f"[{_rate(low)}, {_rate(high)}] | {_rate(s['at_fault'])} | {s['speed']:.2f} | "
            f"{s['distance']:.0f} | {s['left_per_km']:.2f} | {s['right_per_km']:.2f} | "
            f"{s['peak_lateral_acceleration']:.2f} | {_rate(s['lateral_above_iso'])} | "
            f"{s['peak_lateral_jerk']:.2f} | {s['highway_env_return']:.2f} |"
        )

    for agent, by_seed in results.items():
        pooled = [r for rows in by_seed.values() for r in rows]
        lines.append(row(f"`{agent}`", ", ".join(str(k) for k in sorted(by_seed)), pooled))
        if len(by_seed) > 1:
            for seed_k, rows in sorted(by_seed.items()):
                lines.append(row("", f"seed {seed_k}", rows))
    lines += ["", SECTION_END]
    return "\n".join(lines) + "\n"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m evaluate.highway",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--agents", nargs="+", default=list(AGENTS), choices=AGENTS)
    p.add_argument("--episodes", type=int, default=100, help="episodes per training seed (default 100)")
    p.add_argument("--seed", type=int, default=EVAL_SEED, help=f"seed of episode 0 (default {EVAL_SEED})")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--hrl-models", default="models/highway", help="seed-<k>/bundle directories")
    p.add_argument("--dqn-models", default="models/highway-dqn", help="seed-<k>/model.zip files")
    p.add_argument("--out", default="runs/highway", help="episodes and cell cache (default runs/highway)")
    p.add_argument("--fresh", action="store_true", help="run every cell, reusing none from --out")
    p.add_argument("--doc", default="docs/results.md")
    return p


def main(argv: Sequence[str] | None = None) -> dict[str, dict[int, list[HighwayEpisode]]]:
    """Run the CLI; returns the episodes by agent and training seed."""
    from evaluate.simulators import write_section

    p = parser()
    args = p.parse_args(argv)
    if args.episodes < 1 or args.workers < 1:
        p.error("--episodes and --workers must be >= 1")
    roots = {"hrl-highway": Path(args.hrl_models), "highway-dqn": Path(args.dqn_models)}
    jobs = []
    for agent in args.agents:
        models = _models(agent, roots.get(agent, Path(".")))
        if not models:
            p.error(f"no models of {agent} under {roots[agent]} (see python -m evaluate.highway --help)")
        jobs += [(agent, k, m) for k, m in models.items()]
    command = command_line("python -m evaluate.highway", argv)
    start = time.perf_counter()
    results: dict[str, dict[int, list[HighwayEpisode]]] = {a: {} for a in args.agents}
    out = Path(args.out)
    identities = {(a, k): cell_identity(a, k, m, args.episodes, args.seed) for a, k, m in jobs}
    cell_seconds = 0.0
    to_run = []
    for agent, k, model in jobs:
        cached = None if args.fresh else cached_cell(out / agent / f"seed-{k}", identities[agent, k])
        if cached is None:
            to_run.append((agent, k, model))
        else:
            results[agent][k], seconds = cached
            cell_seconds += seconds
    print(f"{len(jobs) - len(to_run)} cells cached, {len(to_run)} to run", file=sys.stderr)

    def finish(agent: str, k: int, model: str | None, rows: list[HighwayEpisode], seconds: float) -> None:
        nonlocal cell_seconds
        results[agent][k] = rows
        cell_seconds += seconds
        write_cell(out / agent / f"seed-{k}", identities[agent, k], model, rows, seconds)
        print(f"{agent}/seed-{k}: {len(rows)} episodes, {seconds:.0f} s", file=sys.stderr)

    if args.workers == 1:
        for agent, k, model in to_run:
            finish(agent, k, model, *_timed_run(agent, k, model, args.episodes, args.seed))
    elif to_run:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=args.workers, mp_context=context) as pool:
            futures = {
                pool.submit(_timed_run, agent, k, model, args.episodes, args.seed): (agent, k, model)
                for agent, k, model in to_run
            }
            for future in as_completed(futures):
                finish(*futures[future], *future.result())
    ordered = {a: dict(sorted(results[a].items())) for a in args.agents}
    cells = (len(to_run), len(jobs) - len(to_run), cell_seconds)
    text = section(ordered, command, time.perf_counter() - start, cells)
    write_section(Path(args.doc), text, SECTION_START, SECTION_END)
    print(text)
    return ordered


if __name__ == "__main__":
    main()
