"""Rendering of the lane-change scene in the colours of the paper's Fig. 5.

:class:`LaneChangeViewer` is the viewer :meth:`LaneChangeBaseEnv.render
<highway_lc_hrl.envs.base.LaneChangeBaseEnv.render>` creates. It draws, in this order:

1. the road (highway-env's ``RoadGraphics``);
2. the ego's current quintic reference (``ego.reference``, a lane change or an abort) as an amber
   polyline on the road, under the vehicles; nothing when the ego is lane keeping;
3. the vehicles: the ego red, the selected gap's target leader and target follower green, every
   other vehicle blue (Fig. 5: "the red cars are ego vehicles, the green cars are vehicles
   associated with the selected gap, and the blue cars are normal vehicles controlled by IDM");
4. during a lane change or an abort, the Pure Pursuit target point (``ego.target_point``, the point
   of the reference the steering aims at) as a small magenta disc.

Colours are chosen at draw time by a per-viewer subclass of highway-env's ``VehicleGraphics`` whose
``get_color`` looks up the vehicle's role; neither the vehicles (no ``vehicle.color`` is written) nor
any class-level state of highway-env (``EnvViewer.agent_display``, ``VehicleGraphics`` attributes,
``WorldSurface.INITIAL_CENTERING``, ``AbstractEnv.metadata``) is modified.

Headless use: ``render_mode="rgb_array"`` renders offscreen through SDL's offscreen driver. Do not
set ``SDL_VIDEODRIVER=dummy``: highway-env's viewer then disables itself and every frame is black.
"""

from __future__ import annotations

import os
import tempfile
from typing import Any, ClassVar

import numpy as np
import pygame
from highway_env.envs.common.graphics import EnvViewer, ObservationGraphics
from highway_env.road.graphics import RoadGraphics
from highway_env.vehicle.graphics import VehicleGraphics

#: An RGB colour, each channel in 0..255.
RGB = tuple[int, int, int]

#: Roles a drawn vehicle can have.
ROLES: tuple[str, ...] = ("ego", "gap", "traffic")


class LaneChangeViewer(EnvViewer):
    """highway-env viewer drawing the scene as in Fig. 5 (see the module docstring).

    :param env: the lane-change env to draw (reads ``env.vehicle``, ``env.target_leader``,
        ``env.target_follower``, ``env.road``, ``env.config``).
    :param config: viewer config (``screen_width``, ``screen_height`` [px], ``scaling`` [px/m],
        ``centering_position`` [fraction of the screen], ``offscreen_rendering``, ...); default
        ``env.config``.
    :param show_reference: draw the ego's quintic reference during a lane change or an abort.
    :param show_target_point: draw the Pure Pursuit target point during a lane change or an abort.
    :param reference_points: number of waypoints of the drawn reference polyline, >= 2.
    """

    #: Ego vehicle (Fig. 5: red).
    EGO_COLOR: ClassVar[RGB] = (200, 0, 0)
    #: Target leader and target follower, the selected gap (Fig. 5: green).
    GAP_COLOR: ClassVar[RGB] = (0, 170, 0)
    #: Every other vehicle, IDM traffic (Fig. 5: blue).
    TRAFFIC_COLOR: ClassVar[RGB] = (0, 60, 220)
    #: The quintic reference path of a running lane change or abort.
    REFERENCE_COLOR: ClassVar[RGB] = (255, 190, 0)
    #: The Pure Pursuit target point.
    TARGET_POINT_COLOR: ClassVar[RGB] = (255, 0, 255)
    #: Drawn width of the reference polyline [m] (at least 2 px).
    REFERENCE_WIDTH: ClassVar[float] = 0.4
    #: Radius of the target point disc [m] (at least 2 px).
    TARGET_POINT_RADIUS: ClassVar[float] = 0.5

    #: The env drawn: a :class:`~highway_lc_hrl.envs.base.LaneChangeBaseEnv` (typed ``Any`` to keep
    #: ``base`` -> ``rendering`` free of an import cycle).
    env: Any

    def __init__(
        self,
        env: Any,
        config: dict | None = None,
        *,
        show_reference: bool = True,
        show_target_point: bool = True,
        reference_points: int = 60,
    ) -> None:
        if int(reference_points) < 2:
            raise ValueError(f"reference_points must be >= 2, got {reference_points!r}")
        _ensure_runtime_dir()
        super().__init__(env, config)
        # EnvViewer hands the surface the config's list (or WorldSurface.INITIAL_CENTERING itself),
        # which its key handler then edits in place: give this viewer its own copy.
        self.sim_surface.centering_position = list(self.sim_surface.centering_position)
        self.show_reference = bool(show_reference)
        self.show_target_point = bool(show_target_point)
        self.reference_points = int(reference_points)
        self.vehicle_graphics: type[VehicleGraphics] = _role_coloured_graphics(self)

    # ------------------------------------------------------------------ colours
    def role(self, vehicle: Any) -> str:
        """The Fig. 5 role of a vehicle: ``"ego"``, ``"gap"`` (target leader or follower) or ``"traffic"``."""
        env = self.env
        if vehicle is env.vehicle:
            return "ego"
        if vehicle is getattr(env, "target_leader", None) or vehicle is getattr(env, "target_follower", None):
            return "gap"
        return "traffic"

    def role_color(self, role: str) -> RGB:
        """The colour of a role (see :data:`ROLES`)."""
        if role == "ego":
            return self.EGO_COLOR
        if role == "gap":
            return self.GAP_COLOR
        if role == "traffic":
            return self.TRAFFIC_COLOR
        raise ValueError(f"unknown role {role!r}; roles: {ROLES}")

    def vehicle_color(self, vehicle: Any, transparent: bool = False) -> tuple[int, ...]:
        """The colour a vehicle is drawn in: its role's colour, with alpha 30 when ``transparent``
        (history trails, as highway-env draws them)."""
        color = self.role_color(self.role(vehicle))
        return (*color, 30) if transparent else color

    # ------------------------------------------------------------------ drawing
    def display(self) -> None:
        """Draw road, reference, vehicles and target point on ``sim_surface`` (and the window if any).

        Follows :meth:`EnvViewer.display` (road, road objects, agent display, traffic, observation,
        window blit), with the vehicles drawn in the Fig. 5 colours and the overlays added.
        """
        if not self.enabled:
            return
        env = self.env
        surface = self.sim_surface
        offscreen = self.offscreen
        surface.move_display_window_to(self.window_position())
        RoadGraphics.display(env.road, surface)
        if self.show_reference:
            self.draw_reference(surface)
        if self.vehicle_trajectory:
            self.vehicle_graphics.display_trajectory(self.vehicle_trajectory, surface, offscreen=offscreen)
        RoadGraphics.display_road_objects(env.road, surface, offscreen=offscreen)
        if EnvViewer.agent_display:  # read only: set by an agent through set_agent_display
            EnvViewer.agent_display(self.agent_surface, surface)
            if not offscreen:
                width, height = self.config["screen_width"], self.config["screen_height"]
                self.screen.blit(self.agent_surface, (0, height) if width > height else (width, 0))
        self.draw_vehicles(surface)
        if self.show_target_point:
            self.draw_target_point(surface)
        ObservationGraphics.display(env.observation_type, surface)
        if not offscreen:
            self.screen.blit(surface, (0, 0))
            if env.config["real_time_rendering"]:
                self.clock.tick(env.config["simulation_frequency"])
            pygame.display.flip()
        if self.SAVE_IMAGES and self.directory:
            pygame.image.save(surface, str(self.directory / f"highway-env_{self.frame}.png"))
            self.frame += 1

    def draw_vehicles(self, surface: Any) -> None:
        """Draw every vehicle of the road (and its history trail if ``show_trajectories``)."""
        road = self.env.road
        graphics = self.vehicle_graphics
        if road.record_history:
            frequency = int(self.env.config["simulation_frequency"])
            for vehicle in road.vehicles:
                graphics.display_history(vehicle, surface, simulation=frequency, offscreen=self.offscreen)
        for vehicle in road.vehicles:
            graphics.display(vehicle, surface, offscreen=self.offscreen)

    def reference_pixels(self, surface: Any) -> list[tuple[int, int]]:
        """The ego's current reference as pixel points of ``surface``; empty when lane keeping.

        :param surface: the ``WorldSurface`` to map world positions [m] to [px].
        """
        ego = self.env.vehicle
        reference = getattr(ego, "reference", None) if ego is not None else None
        if reference is None:
            return []
        waypoints = np.asarray(reference.waypoints(self.reference_points), dtype=float)
        return [surface.vec2pix(point) for point in waypoints]

    def draw_reference(self, surface: Any) -> None:
        """Draw the ego's quintic reference (lane change or abort) as a polyline, if one runs."""
        points = self.reference_pixels(surface)
        if len(points) >= 2:
            width = max(2, surface.pix(self.REFERENCE_WIDTH))
            pygame.draw.lines(surface, self.REFERENCE_COLOR, False, points, width)

    def draw_target_point(self, surface: Any) -> None:
        """Draw the ego's Pure Pursuit target point during a lane change or an abort (when it lies on
        the drawn reference), if it is on screen."""
        ego = self.env.vehicle
        if ego is None or getattr(ego, "reference", None) is None:
            return
        point = getattr(ego, "target_point", None)
        if point is None or not surface.is_visible(point):
            return
        radius = max(2, surface.pix(self.TARGET_POINT_RADIUS))
        pygame.draw.circle(surface, self.TARGET_POINT_COLOR, surface.vec2pix(point), radius)


def _ensure_runtime_dir() -> None:
    """Give SDL a private ``XDG_RUNTIME_DIR`` when the session has none (headless machines, CI).

    Without one, pygame's display init prints "error: XDG_RUNTIME_DIR is invalid or not set" on
    every render, though offscreen rendering works. An existing value is never changed.
    """
    if not os.environ.get("XDG_RUNTIME_DIR"):
        os.environ["XDG_RUNTIME_DIR"] = tempfile.mkdtemp(prefix="highway_lc_hrl-xdg-")


def _role_coloured_graphics(viewer: LaneChangeViewer) -> type[VehicleGraphics]:
    """A ``VehicleGraphics`` subclass, private to ``viewer``, whose ``get_color`` is the viewer's.

    ``VehicleGraphics.display`` picks the colour through ``cls.get_color``; overriding it in a
    subclass colours at draw time without writing ``vehicle.color`` or any class attribute of
    highway-env.
    """

    class RoleColouredGraphics(VehicleGraphics):
        @classmethod
        def get_color(cls, vehicle: Any, transparent: bool = False) -> tuple[int, ...]:
            return viewer.vehicle_color(vehicle, transparent)

    return RoleColouredGraphics
