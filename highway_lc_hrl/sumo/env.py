"""``sumo-lane-change-v0``: ``lane-change-v0`` with its traffic driven by SUMO's models.

The same config keys, scenario sampler, ego, executor, safety layer, observation, action, rewards,
stress events and ``info`` keys as ``lane-change-v0`` (it subclasses
:class:`~highway_lc_hrl.envs.lane_change.LaneChangeEnv`), so any agent of ``lane-change-v0`` (the
shipped hierarchy, its ablations, the rule-based gap acceptance) drives here unchanged. What
differs is who moves the other vehicles:

- the road (:class:`~highway_lc_hrl.sumo.road.SumoRoad`) co-simulates with SUMO through libsumo
  (:mod:`highway_lc_hrl.sumo.bridge`): SUMO runs the straight road (:mod:`highway_lc_hrl.sumo.network`,
  built by SUMO's ``netconvert``) with the same vehicles, placed where the shared sampler puts them
  for the seed, and drives them with its car-following and lane-change models (config ``sumo``,
  :mod:`highway_lc_hrl.sumo.traffic`); the ego stays highway-env's (quintic + Pure Pursuit),
  mirrored into SUMO every frame;
- the stress events script SUMO's vehicles by TraCI commands (imposed speeds, ``tau``, lane-change
  requests; :class:`~highway_lc_hrl.sumo.road.SumoVehicle`);
- a collision is either ours (highway-env's footprint test) or SUMO's (``getCollisions``); every
  collision SUMO reports, among its own vehicles too, is in ``info["sumo_collisions"]``.

SUMO's randomness (Krauss's dawdling, LC2013) is seeded from the env's generator without drawing
from it, so a seed gives the same initial scene and events as in ``lane-change-v0`` and the same
SUMO episode every time. libsumo runs one simulation per process: the env reset last drives it,
an env reset before raises a clear error at its next step until it is reset again
(:class:`~highway_lc_hrl.sumo.bridge.SumoSession`); run envs side by side in separate processes.

Extra config key: ``sumo`` (:data:`~highway_lc_hrl.sumo.traffic.SUMO_DEFAULTS`), merged key by key.
``fast_simulation`` must stay ``True`` (the road is a :class:`~highway_lc_hrl.road.FastRoad`) and
``other_vehicles_type`` and ``traffic_time_headway_range`` at their defaults (the traffic is SUMO's).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypedDict, cast

from highway_lc_hrl.envs.config import default_config
from highway_lc_hrl.envs.config_types import LaneChangeConfig
from highway_lc_hrl.envs.lane_change import LaneChangeEnv
from highway_lc_hrl.envs.scenario import CUT_IN, EGO, STALLED, Scenario, VehicleSpec
from highway_lc_hrl.envs.scene import road_extent
from highway_lc_hrl.road import straight_road_network
from highway_lc_hrl.sumo.bridge import SumoSession
from highway_lc_hrl.sumo.network import FrameMap, build_network, rounded_extent
from highway_lc_hrl.sumo.road import SumoRoad, SumoVehicle
from highway_lc_hrl.sumo.traffic import (
    EGO_ID,
    LANE_CHANGE_MODES,
    STALLED_ID,
    SUMO_DEFAULTS,
    Departure,
    route_file,
    validate_sumo_config,
)

#: SUMO lane speed [m/s] when config ``speed_limit`` is None (no limit).
UNLIMITED_SPEED = 100.0


class SumoSettings(TypedDict):
    """Config ``sumo`` (:data:`~highway_lc_hrl.sumo.traffic.SUMO_DEFAULTS`)."""

    car_following: str
    lane_changing: str
    lane_change_duration: float


class SumoLaneChangeConfig(LaneChangeConfig):
    """The config of ``sumo-lane-change-v0``: ``lane-change-v0``'s and ``sumo``."""

    sumo: SumoSettings


class SumoLaneChangeEnv(LaneChangeEnv):
    """``lane-change-v0`` on SUMO's traffic (see the module docstring).

    :param config: highway-env style config dict (``lane-change-v0``'s keys plus ``sumo``).
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
    :raises RuntimeError: at the first reset, when SUMO is not installed; at a step, when another
        SUMO env of this process was reset since this one (libsumo's one simulation per process).
    """

    road: SumoRoad
    config: SumoLaneChangeConfig

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        self.session: SumoSession | None = None
        self._files = Path(tempfile.mkdtemp(prefix="highway-lc-hrl-sumo-"))
        self._sumo_ids = 0
        super().__init__(config, render_mode)

    @classmethod
    def default_config(cls) -> dict:
        """``lane-change-v0``'s keys plus ``sumo``."""
        config = default_config()
        config["sumo"] = dict(SUMO_DEFAULTS)
        return config

    def configure(self, config: dict | None) -> None:
        """As ``lane-change-v0``; ``sumo`` is merged key by key and checked first.

        :raises ValueError: for a bad key (nothing is changed then).
        """
        config = dict(config or {})
        base: Mapping[str, Any] = self.pending_config if self.pending_config is not None else self.config
        if "sumo" in config:
            update = config["sumo"]
            if not isinstance(update, Mapping):
                raise ValueError(
                    f"config 'sumo' must be a dict with keys {sorted(SUMO_DEFAULTS)}, got {update!r}"
                )
            config["sumo"] = validate_sumo_config({**base["sumo"], **update})
        if not config.get("fast_simulation", base["fast_simulation"]):
            raise ValueError(
                "config 'fast_simulation' must be true in sumo-lane-change-v0 (a FastRoad co-simulates)"
            )
        traffic = config.get("other_vehicles_type", base["other_vehicles_type"])
        if traffic != default_config()["other_vehicles_type"]:
            raise ValueError(
                "config 'other_vehicles_type' cannot be set in sumo-lane-change-v0: the traffic is SUMO's "
                f"(config 'sumo', keys {sorted(SUMO_DEFAULTS)}), got {traffic!r}"
            )
        headways = config.get("traffic_time_headway_range", base["traffic_time_headway_range"])
        if headways is not None:
            raise ValueError(
                "config 'traffic_time_headway_range' must be None in sumo-lane-change-v0: SUMO's car-"
                f"following models keep their own time headways (config 'sumo'), got {headways!r}"
            )
        super().configure(config)

    # ------------------------------------------------------------------ the scene
    def _create_road(self, scenario: Scenario) -> None:
        """The road of ``lane-change-v0`` over an extent rounded out to 500 m (shared SUMO networks),
        and its SUMO network."""
        config = self.episode_config
        start, end = rounded_extent(*road_extent(config, scenario))
        lanes, width = config["lanes_count"], float(config["lane_width"])
        limit = config["speed_limit"]
        if self.session is None:
            self.session = SumoSession(self)
        self.road = SumoRoad(
            self.session,
            FrameMap(lanes, width, start),
            network=straight_road_network(lanes, width, end - start, limit, x_start=start),
            np_random=self.np_random,
            record_history=config["show_trajectories"],
            neighbour_vehicles_connected_lanes=config["neighbour_vehicles_connected_lanes"],
        )
        self._network_file = build_network(
            self._files, lanes, width, start, end, UNLIMITED_SPEED if limit is None else float(limit)
        )

    def _make_traffic(self, traffic_class: type, spec: VehicleSpec, lane_changes: bool = False) -> Any:
        position, heading = self.spawn_pose(spec)
        vehicle = SumoVehicle(self.road, position, heading, spec.speed, f"{spec.role}-{self._sumo_ids}")
        self._sumo_ids += 1
        return vehicle

    def _create_vehicles(self, scenario: Scenario) -> None:
        """The vehicles of ``lane-change-v0`` (SUMO's traffic as :class:`SumoVehicle`), then SUMO
        loaded with the same scene."""
        self._sumo_ids = 0
        super()._create_vehicles(scenario)
        config = cast(SumoLaneChangeConfig, self.episode_config)
        settings = config["sumo"]
        mode = LANE_CHANGE_MODES[settings["lane_changing"]]
        departures: list[Departure] = []
        modes: dict[str, int] = {}
        proxies = iter(self.road.proxies())
        for spec in scenario.vehicles:
            if spec.role == EGO:
                departures.append(Departure(EGO_ID, spec.lane, spec.x, spec.speed, "ego"))
                modes[EGO_ID] = 0
            elif spec.role == STALLED:
                departures.append(Departure(STALLED_ID, spec.lane, spec.x, 0.0, "stalled"))
                modes[STALLED_ID] = 0
            else:
                proxy = next(proxies)
                departures.append(Departure(proxy.vehicle_id, spec.lane, spec.x, spec.speed))
                # the cut-in vehicle keeps its lane until its event, whatever the traffic does
                modes[proxy.vehicle_id] = 0 if spec.role == CUT_IN else mode
        limit = config["speed_limit"]
        routes = self._files / "episode.rou.xml"
        routes.write_text(
            route_file(
                departures,
                self.road.frame,
                UNLIMITED_SPEED if limit is None else float(limit),
                settings,
            )
        )
        seed = int(self.np_random.spawn(1)[0].integers(2**31 - 1))  # no draw from the env's stream
        session = self._session()
        session.load(
            self._network_file,
            routes,
            1.0 / config["simulation_frequency"],
            seed,
            float(settings["lane_change_duration"]),
            modes,
        )
        if STALLED_ID in modes:
            session.hold(STALLED_ID)
        self.road.mirror(self.vehicle, EGO_ID)
        self.road.sync()

    def _session(self) -> SumoSession:
        if self.session is None:
            raise RuntimeError("reset() the env first")
        return self.session

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        """``lane-change-v0``'s step, SUMO advancing with every frame.

        :raises RuntimeError: before anything moves, when this env's SUMO episode was replaced by
            another SUMO env's reset in this process (reset this one to continue).
        """
        if self.session is not None:
            self.session.ensure_live()
        return super().step(action)

    # ------------------------------------------------------------------ info, close
    def _info(self, obs: Any, action: Any | None = None) -> dict:
        info = super()._info(obs, action)
        info["simulator"] = "sumo"
        session = self.session
        info["sumo_collisions"] = [] if session is None else [c.as_dict() for c in session.collisions]
        return info

    def close(self) -> None:
        """Close the viewer, end the SUMO simulation (freeing libsumo for another env) and remove
        the episode files."""
        super().close()
        if self.session is not None:
            self.session.close()
            self.session = None
        shutil.rmtree(self._files, ignore_errors=True)


__all__ = ["SumoLaneChangeEnv"]
