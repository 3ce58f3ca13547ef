"""Fig. 5 rendering: role colours, the reference overlay, headless frames, no shared state touched."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.graphics import EnvViewer
from highway_env.road.graphics import WorldSurface
from highway_env.vehicle.graphics import VehicleGraphics

import highway_lc_hrl  # noqa: F401  (registers the envs)
from highway_lc_hrl.envs import LaneChangeBaseEnv
from highway_lc_hrl.envs.rendering import LaneChangeViewer

WIDTH, HEIGHT = 400, 100
#: Ego in the middle of the screen; 3 px/m shows +-66 m around it: the whole scene below.
CONFIG: dict[str, Any] = {
    "initial_gap": "beside",
    "screen_width": WIDTH,
    "screen_height": HEIGHT,
    "scaling": 3.0,
    "centering_position": [0.5, 0.5],
    "vehicles_count": 3,  # leader, target leader, target follower
    # A gap that is safe at once (gap-adjustment-v0 starts the lane change at the first step).
    "initial_condition": {
        "ego_speed": 30.0,
        "leader_speed": 30.0,
        "leader_distance": 50.0,
        "target_leader_speed": 30.0,
        "target_follower_speed": 30.0,
        "gap_length": 90.0,
        "gap_offset": 0.0,
    },
}


def _make(env_id: str, **overrides: Any) -> gym.Env:
    return gym.make(f"highway_lc_hrl:{env_id}", render_mode="rgb_array", config={**CONFIG, **overrides})


def _mask(frame: np.ndarray, kind: str) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    if kind == "red":  # ego (200, 0, 0), headlights (255, 0, 0)
        return (r >= 150) & (g <= 60) & (b <= 60)
    if kind == "green":  # gap (0, 170, 0), headlights (0, 250, 0)
        return (g >= 130) & (r <= 60) & (b <= 60)
    if kind == "blue":  # traffic (0, 60, 220), headlights (0, 88, 255)
        return (b >= 150) & (r <= 60) & (g <= 120)
    if kind == "amber":  # reference (255, 190, 0)
        return (r >= 220) & (g >= 150) & (g <= 230) & (b <= 60)
    if kind == "magenta":  # target point (255, 0, 255)
        return (r >= 220) & (g <= 60) & (b >= 220)
    raise ValueError(kind)


def _count(frame: np.ndarray, kind: str) -> int:
    return int(_mask(frame, kind).sum())


def _render(env: gym.Env) -> np.ndarray:
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    return frame


def _base(env: gym.Env) -> Any:
    """The lane-change env under gym.make's wrappers (typed Any: its attributes are dynamic)."""
    return env.unwrapped


def _pixel(env: gym.Env, vehicle: Any) -> tuple[int, int]:
    x, y = _base(env).viewer.sim_surface.vec2pix(vehicle.position)
    return int(x), int(y)


def _count_near(frame: np.ndarray, kind: str, centre: tuple[int, int], half: tuple[int, int]) -> int:
    x, y = centre
    box = _mask(frame, kind)[max(0, y - half[1]) : y + half[1] + 1, max(0, x - half[0]) : x + half[0] + 1]
    return int(box.sum())


# Half extent of a drawn car's box on screen [px]: (LENGTH / 2 + tyre, WIDTH / 2 + margin) at 3 px/m.
CAR = (12, 6)


_HEADLESS_FRAME = (
    "import json, os\n"
    "import gymnasium as gym\n"
    "env = gym.make('highway_lc_hrl:lane-change-v0', render_mode='rgb_array',\n"
    "               config={'screen_width': 200, 'screen_height': 80})\n"
    "env.reset(seed=0)\n"
    "frame = env.render()\n"
    "print(json.dumps({'mean': float(frame.mean()), 'shape': list(frame.shape),\n"
    "                  'driver': os.environ.get('SDL_VIDEODRIVER')}))\n"
)


@pytest.mark.parametrize("driver", [None, "dummy"])
def test_headless_frames_are_drawn_without_a_display(driver: str | None) -> None:
    # A fresh process without a display: the package must render offscreen by itself, and must not
    # select SDL's dummy driver (with it highway-env's viewer draws nothing: the control case).
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    if driver is not None:
        env["SDL_VIDEODRIVER"] = driver
    result = subprocess.run(
        [sys.executable, "-c", _HEADLESS_FRAME],
        cwd=Path(__file__).resolve().parents[1],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    frame = json.loads(result.stdout.strip().splitlines()[-1])
    assert frame["shape"] == [80, 200, 3]
    if driver is None:
        assert frame["driver"] is None  # the package left SDL's driver alone
        assert frame["mean"] > 50  # the road and vehicles are drawn
    else:
        assert frame["mean"] == 0.0  # the hazard the package avoids: an all-black frame


def test_lane_change_frame_shows_fig5_colours_at_the_right_vehicles() -> None:
    env = _make("lane-change-v0")
    env.reset(seed=0)
    frame = _render(env)
    base = _base(env)
    assert isinstance(base.viewer, LaneChangeViewer)
    assert frame.shape == (HEIGHT, WIDTH, 3) and frame.dtype == np.uint8
    assert frame.mean() > 50 and frame.std() > 10  # not black, not blank

    # The ego is red and drawn at the screen centre (centering_position [0.5, 0.5]).
    ego = _pixel(env, base.vehicle)
    assert ego == (WIDTH // 2, HEIGHT // 2)
    red = _count(frame, "red")
    assert red > 30
    assert _count_near(frame, "red", ego, CAR) == red  # every red pixel is the ego
    ys, xs = np.nonzero(_mask(frame, "red"))
    assert abs(xs.mean() - ego[0]) <= 2 and abs(ys.mean() - ego[1]) <= 2

    # The selected gap (target leader, target follower) is green; the leader (other traffic) blue.
    green = _count(frame, "green")
    near_gap = [
        _count_near(frame, "green", _pixel(env, v), CAR) for v in (base.target_leader, base.target_follower)
    ]
    assert min(near_gap) > 30 and sum(near_gap) == green
    blue = _count(frame, "blue")
    assert _count_near(frame, "blue", _pixel(env, base.leader), CAR) == blue > 30
    for vehicle in (base.target_leader, base.target_follower, base.vehicle):
        assert _count_near(frame, "blue", _pixel(env, vehicle), CAR) == 0
    # No reference is drawn while lane keeping.
    assert _count(frame, "amber") == 0 and _count(frame, "magenta") == 0
    env.close()


def test_more_traffic_is_blue_and_the_gap_stays_green() -> None:
    env = _make("lane-change-v0", vehicles_count=8, screen_width=800)  # +-133 m
    env.reset(seed=3)
    frame = _render(env)
    base = _base(env)
    surface = base.viewer.sim_surface
    others = [
        v
        for v in base.road.vehicles
        if v not in (base.vehicle, base.target_leader, base.target_follower)
        and surface.is_visible(v.position, 0)
    ]
    assert len(others) >= 2
    for vehicle in others:
        assert _count_near(frame, "blue", _pixel(env, vehicle), CAR) > 30
        assert _count_near(frame, "green", _pixel(env, vehicle), CAR) == 0
    assert _count(frame, "green") > 60
    env.close()


def test_reference_drawn_during_the_lane_change_only() -> None:
    env = _make("gap-adjustment-v0")
    env.reset(seed=0)
    base = _base(env)
    before = _render(env)
    assert base.vehicle.reference is None
    assert _count(before, "amber") == 0 and _count(before, "magenta") == 0

    env.step(np.array([0.0], dtype=np.float32))  # the gap is safe: the lane change starts
    assert base.phase == "executing" and base.vehicle.reference is not None
    during = _render(env)
    assert _count(during, "amber") > 100
    assert _count(during, "magenta") > 5
    # The amber pixels follow the reference: its waypoints on screen are amber (or under a car).
    surface = base.viewer.sim_surface
    on_path = 0
    waypoints = base.vehicle.reference.waypoints(30)
    for x, y in (surface.vec2pix(p) for p in waypoints):
        if 0 <= x < WIDTH and 0 <= y < HEIGHT:
            on_path += bool(_mask(during, "amber")[max(0, y - 1) : y + 2, max(0, x - 1) : x + 2].any())
    assert on_path >= 10
    # Vehicles keep their colours over the line.
    assert _count(during, "red") > 30 and _count(during, "green") > 60

    terminated = truncated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.array([0.0], dtype=np.float32))
    assert base.lane_change_completed and base.vehicle.reference is None
    after = _render(env)
    assert _count(after, "amber") == 0 and _count(after, "magenta") == 0
    env.close()


def test_overlays_can_be_switched_off() -> None:
    env = _make("gap-adjustment-v0")
    env.reset(seed=0)
    env.step(np.array([0.0], dtype=np.float32))
    base = _base(env)
    base.viewer = LaneChangeViewer(base, show_reference=False, show_target_point=False)
    frame = _render(env)
    assert _count(frame, "amber") == 0 and _count(frame, "magenta") == 0 and _count(frame, "red") > 30
    env.close()


def _class_state() -> dict[str, Any]:
    def attributes(cls: type) -> dict[str, Any]:
        # Data attributes by value (a list edited in place shows), functions by identity.
        plain = (classmethod, staticmethod, property)
        return {
            k: v if callable(v) or isinstance(v, plain) else copy.deepcopy(v)
            for k, v in vars(cls).items()
            if not k.startswith("__")
        }

    return {
        "agent_display": EnvViewer.agent_display,
        "env_viewer": attributes(EnvViewer),
        "vehicle_graphics": attributes(VehicleGraphics),
        "world_surface": attributes(WorldSurface),
        "initial_centering": (id(WorldSurface.INITIAL_CENTERING), list(WorldSurface.INITIAL_CENTERING)),
        "abstract_metadata": copy.deepcopy(AbstractEnv.metadata),
        "base_metadata": copy.deepcopy(LaneChangeBaseEnv.metadata),
    }


def _render_a_lane_change(**overrides: Any) -> gym.Env:
    env = _make("gap-adjustment-v0", **overrides)
    env.reset(seed=0)
    for _ in range(3):
        _render(env)
        env.step(np.array([0.5], dtype=np.float32))
    _render(env)
    return env


def test_rendering_leaves_highway_env_class_state_and_vehicles_alone() -> None:
    before = _class_state()
    env = _render_a_lane_change(show_trajectories=True)
    base = _base(env)
    assert all("color" not in vars(v) for v in base.road.vehicles)  # coloured at draw time
    # The viewer's centering list is its own, not the config's nor WorldSurface's.
    assert base.viewer.sim_surface.centering_position is not base.config["centering_position"]
    env.close()
    assert _class_state() == before


def test_class_state_is_pristine_after_rendering_in_a_fresh_interpreter() -> None:
    # Other tests of the session may already have rendered: compare with a clean process.
    script = (
        "import sys; sys.path.insert(0, 'tests'); import test_rendering as t\n"
        "before = t._class_state(); t._render_a_lane_change(show_trajectories=True).close()\n"
        "after = t._class_state()\n"
        "print('SAME' if after == before else f'CHANGED {before} -> {after}')\n"
    )
    root = Path(__file__).resolve().parents[1]
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=root, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "SAME", result.stdout


def test_two_envs_render_side_by_side_without_interference() -> None:
    def frames_alone() -> list[np.ndarray]:
        env = _make("gap-adjustment-v0")
        env.reset(seed=0)
        out = [_render(env)]
        for _ in range(3):
            env.step(np.array([0.0], dtype=np.float32))
            out.append(_render(env))
        env.close()
        return out

    alone = frames_alone()
    a = _make("gap-adjustment-v0")
    b = _make("lane-change-v0", screen_width=200, screen_height=60, scaling=5.0)
    a.reset(seed=0)
    b.reset(seed=5)
    together = [_render(a)]
    first_b = _render(b)
    assert first_b.shape == (60, 200, 3)
    for i in range(3):
        a.step(np.array([0.0], dtype=np.float32))
        b.step({"decision": 0, "acceleration": np.array([0.0], dtype=np.float32)})
        if i == 1:
            b.close()  # highway-env's viewer close calls pygame.quit(): the other env must still render
        together.append(_render(a))
    for x, y in zip(alone, together, strict=True):
        np.testing.assert_array_equal(x, y)
    assert _count(together[-1], "amber") > 100  # a's lane change, unaffected by b
    a.close()


@pytest.mark.parametrize("bad", [0, 1])
def test_viewer_rejects_too_few_reference_points(bad: int) -> None:
    env = _make("lane-change-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="reference_points"):
        LaneChangeViewer(_base(env), reference_points=bad)
    env.close()


def test_runtime_dir_is_provided_only_when_missing(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import os

    from highway_lc_hrl.envs.rendering import _ensure_runtime_dir

    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    _ensure_runtime_dir()
    made = os.environ["XDG_RUNTIME_DIR"]
    assert os.path.isdir(made) and (os.stat(made).st_mode & 0o777) == 0o700
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    _ensure_runtime_dir()
    assert os.environ["XDG_RUNTIME_DIR"] == str(tmp_path)
