"""One nuScenes scene -> a validated Scenario, through nuscenes-devkit (``data=nuscenes``).

What comes from where (each part's module says how):

=============  =====================================================================================
time, tracks   :mod:`~ntt.scenario.nuscenes.tracks`: the key frames at steps 5k, ego from the
               LIDAR_TOP ego poses (``reference``: the LiDAR origin, VAD's, or the rear axle),
               agents from ``sample_annotation`` (the 10 detection classes)
map            :mod:`~ntt.scenario.nuscenes.map`: the map expansion around the drive
ego status     :mod:`~ntt.scenario.nuscenes.can_bus` (**EGO STATUS, LEAK**): the CAN bus where the
               scene has it (``meta["ego_status_source"] = "can_bus"``); else the sample builder's
               estimate from the poses (``"poses: <why>"``, logged)
route          :mod:`~ntt.scenario.nuscenes.routes`: ``logged`` | ``can_bus`` | ``latlon``
               (``meta["route_source"]``); a scene without the chosen source is an error
cameras        :mod:`~ntt.scenario.nuscenes.cameras`: ``Scenario.cameras`` (``cameras: false``: None)
=============  =====================================================================================

Every failure is a :class:`~ntt.scenario.errors.DataError` naming the data root (``<dataroot>/<version>``)
and the scene; :func:`read_scene` caches the converted scene as a file so that a conversion
resumes scene by scene.
"""

from __future__ import annotations

import logging
import os
import pickle
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

from ntt.frames import SIM_DT, STEPS_PER_KEYFRAME
from ntt.scenario import bounds
from ntt.scenario.errors import DataError
from ntt.scenario.lane_graph import LaneGraphConfig
from ntt.scenario.logged_route import logged_route, polyline_route
from ntt.scenario.nuscenes import can_bus, routes
from ntt.scenario.nuscenes.cameras import camera_rig
from ntt.scenario.nuscenes.devkit import open_root
from ntt.scenario.nuscenes.map import NuScenesMapConfig, crop_box, read_map
from ntt.scenario.nuscenes.tracks import REFERENCES, TimeGrid, agent_tracks, ego_track
from ntt.scenario.schema import Route, Scenario
from ntt.scenario.validate import validate_scenario

log = logging.getLogger(__name__)
# The version of this reader's conversion, part of the scene cache's identity: bump it with a
# change that alters the Scenario of a scene for the same config.
READER_VERSION = 1


@dataclass(frozen=True)
class NuScenesConfig:
    """Reader options (``data.reader`` of ``conf/data/nuscenes.yaml``; meters)."""

    dataroot: str = ""  # the nuScenes folder: <version>/, maps/expansion/, can_bus/, samples/
    version: str = "v1.0-mini"  # the table folder: v1.0-mini | v1.0-trainval | v1.0-test
    reference: str = "lidar"  # the ego track point: lidar (VAD's) | rear_axle (the devkit's ego pose)
    route_source: str = "logged"  # logged | can_bus | latlon (routes.SOURCES)
    route_file: str = ""  # latlon: a JSON {scene name: [[lat, lon], ...]}
    route_spacing_m: float = 1.0  # the logged route's resampling
    route_before_m: float = 20.0  # a given route (can_bus, latlon) is cut from this far before the drive
    route_after_m: float = 150.0  # ... to this far past its end
    can_bus: bool = True  # the ego status from the CAN bus where the scene has it
    cameras: bool = True  # carry the six cameras' files and calibration (Scenario.cameras)
    map: NuScenesMapConfig = field(default_factory=NuScenesMapConfig)
    lane_graph: LaneGraphConfig = field(default_factory=LaneGraphConfig)

    def __post_init__(self) -> None:
        if self.reference not in REFERENCES:
            raise ValueError(f"reader.reference must be one of {REFERENCES}, got {self.reference!r}")
        if self.route_source not in routes.SOURCES:
            raise ValueError(
                f"reader.route_source must be one of {routes.SOURCES}, got {self.route_source!r}"
            )
        if self.route_source == "latlon" and not self.route_file:
            raise ValueError(
                "reader.route_source=latlon needs reader.route_file (a JSON of [lat, lon] per scene)"
            )

    @property
    def table_dir(self) -> str:
        return os.path.join(self.dataroot, self.version)


def _route(
    cfg: NuScenesConfig, root, scene_name: str, location: str, ego, mapdata, fail
) -> tuple[Route, dict]:
    if cfg.route_source == "logged":
        meta = {"route_source": "logged ego path of the whole scene, start to end"}
        return logged_route(ego.xy, ego.yaw, mapdata, cfg.lane_graph, cfg.route_spacing_m), meta
    if cfg.route_source == "can_bus":
        why = can_bus.can_bus_missing(root.can_bus, scene_name, "route")
        if why:
            fail(f"route_source=can_bus, but the scene has no CAN bus route ({why})")
        given, misaligned = can_bus.baseline_route(root.can_bus, scene_name)
        meta = {"route_source": "CAN bus route message", "route_misaligned": misaligned}
    else:
        try:
            latlon = routes.read_latlon_route(Path(cfg.route_file), scene_name)
        except (OSError, ValueError) as err:
            fail(f"route_source=latlon: {err}")
        origins = routes.map_origins()
        if location not in origins:
            fail(f"no published origin for the map {location!r} (have {sorted(origins)})")
        given = routes.latlon_to_map(latlon, origins[location])
        meta = {"route_source": f"latitude / longitude from {cfg.route_file}"}
    if len(given) < 2:
        fail(f"the {cfg.route_source} route has {len(given)} points")
    cut = routes.cut_route(given, ego.xy, cfg.route_before_m, cfg.route_after_m)
    return polyline_route(cut, mapdata, cfg.lane_graph, cfg.route_source), meta


def read_nuscenes(cfg: NuScenesConfig, scene_name: str, **validate_kwargs) -> Scenario:
    """The validated Scenario of the scene named ``scene_name`` (e.g. "scene-0061").

    ``validate_kwargs`` go to :func:`ntt.scenario.validate.validate_scenario`. Raises DataError
    naming the data root and the scene on bad input (see the module docstring)."""
    file = cfg.table_dir

    def fail(msg: str) -> NoReturn:
        raise DataError(msg, file=file, scene=scene_name)

    try:
        root = open_root(cfg.dataroot, cfg.version)
    except DataError as err:
        raise DataError(err.reason, file=err.file or file, scene=scene_name) from err
    nusc = root.nusc
    scene = next((s for s in nusc.scene if s["name"] == scene_name), None)
    if scene is None:
        fail(f"no such scene in {cfg.version} ({len(nusc.scene)} scenes)")
    try:
        return _read(cfg, root, scene, fail, validate_kwargs)
    except KeyError as err:  # a token the tables do not hold
        fail(f"a record references the token {err.args[0]!r}, which its table does not hold")


def _read(cfg: NuScenesConfig, root, scene: dict, fail, validate_kwargs: dict) -> Scenario:
    nusc, name = root.nusc, scene["name"]
    grid = TimeGrid.of_scene(nusc, scene)
    if len(grid.sample_tokens) < 2:
        fail(f"the scene has {len(grid.sample_tokens)} sample(s); a drive needs at least 2 key frames")
    ego, ego_meta = ego_track(nusc, grid, cfg.reference)
    bounds.check_ego_motion(ego.xy, SIM_DT, fail)
    why = can_bus.can_bus_missing(root.can_bus, name, "pose") if cfg.can_bus else "reader.can_bus is false"
    if why is None:
        ego.status = can_bus.ego_status(root.can_bus, name, grid.times)  # EGO STATUS (LEAK)
        status_source = "can_bus"
    else:
        log.warning("%s: ego status from the poses, not the CAN bus (%s)", name, why)
        status_source = f"poses: {why}"
    agents, agent_meta = agent_tracks(nusc, grid)
    location = nusc.get("log", scene["log_token"])["location"]
    try:
        box = crop_box(ego.xy, cfg.map.map_margin_m)
        mapdata, map_meta = read_map(root.map(location), root.index(location), box, cfg.map, cfg.lane_graph)
    except DataError as err:
        fail(err.reason if not err.file else f"{err.file}: {err.reason}")
    if not mapdata.lanes:
        fail(f"the map of {location} has no lane within {cfg.map.map_margin_m} m of the drive")
    bounds.check_map_size([*mapdata.lanes, *mapdata.dividers, *mapdata.boundaries, *mapdata.crossings], fail)
    bounds.check_ego_on_map(ego.xy, mapdata.lanes, fail)
    route, route_meta = _route(cfg, root, name, location, ego, mapdata, fail)
    steps = [grid.key_step(k) for k in range(len(grid.sample_tokens))]
    cameras = camera_rig(nusc, root.dataroot, grid.sample_tokens, steps) if cfg.cameras else None
    scn = Scenario(
        scenario_id=name,
        source="nuscenes",
        dt=SIM_DT,
        map=mapdata,
        agents=agents,
        ego=ego,
        route=route,
        meta={
            "file": cfg.table_dir,
            "scene_token": scene["token"],
            "map": location,
            "dataset": "nuscenes",
            "keyframe_stride": STEPS_PER_KEYFRAME,
            "sample_tokens": list(grid.sample_tokens),
            "ego_status_source": status_source,
            "cameras": cameras is not None,
            **ego_meta,
            **agent_meta,
            **map_meta,
            **route_meta,
        },
        cameras=cameras,
    )
    return validate_scenario(scn, file=cfg.table_dir, **validate_kwargs)


def read_scene(cfg: NuScenesConfig, scene_name: str, cache_file: str | None = None) -> Scenario:
    """:func:`read_nuscenes`, through a cache file of the converted scene where ``cache_file`` is
    given: read when present, else written (atomically) after the conversion. The cache folder
    is keyed by the reader config (``ntt.data.splits``), so a file there is this config's."""
    if cache_file and os.path.isfile(cache_file):
        with open(cache_file, "rb") as f:
            return pickle.load(f)
    scn = read_nuscenes(cfg, scene_name)
    if cache_file:
        os.makedirs(os.path.dirname(cache_file), exist_ok=True)
        tmp = f"{cache_file}.tmp-{os.getpid()}"
        with open(tmp, "wb") as f:
            pickle.dump(scn, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, cache_file)
    return scn
