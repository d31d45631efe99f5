"""ScenarioNet pickles (e.g. nuScenes converted by metadriverse/scenarionet) -> Scenario.

Read with plain :mod:`pickle` (no ScenarioNet / MetaDrive needed). **Unpickling runs code from
the file: read only trusted files.** What the file holds and how it is mapped:

map
    ``LANE_SURFACE_STREET``: its ``polyline`` (x, y, yaw) -> a lane (xy only); its ``polygon``
    -> a drivable polygon, and the lane width = 2 x the median distance from the centerline's
    interior points to the polygon, clipped to [min, max]. This converter writes nuScenes *lane
    connectors* (junction lanes) without a polygon, so for ``dataset == "nuscenes"`` a lane
    without polygon is a connector (``lane_is_connector``); such a lane gets the median width of
    the polygon lanes and a drivable polygon made by offsetting its centerline by +-width / 2.
    Elsewhere (no such convention known) no lane is a connector.
    The lane graph (empty in these files) is inferred from geometry: :mod:`ntt.scenario.lane_graph`.
    ``ROAD_LINE_BROKEN_SINGLE_WHITE`` -> dashed dividers, ``ROAD_LINE_SOLID_SINGLE_YELLOW`` ->
    solid dividers, ``ROAD_LINE_SOLID_SINGLE_WHITE`` (drawn from the drivable-area edge) and
    ``ROAD_EDGE_BOUNDARY`` -> boundaries, ``CROSSWALK`` polygons -> crossings. Other types are
    ignored and counted in ``meta["ignored_map_features"]``; features with fewer than 2 distinct
    points are dropped and counted in ``meta["degenerate_map_features"]``.
tracks
    VEHICLE, PEDESTRIAN, CYCLIST -> their class; TRAFFIC_CONE, TRAFFIC_BARRIER -> obstacle; other
    types ignored, counted in ``meta["ignored_tracks"]``. Length / width = median over valid
    steps. Agents never valid are dropped (``meta["agents_without_valid_steps"]``). Non-finite
    agent values: see :mod:`ntt.scenario.validate`.
ego
    ``tracks[metadata["sdc_id"]]``; must be valid at every step. Its length and width are
    swapped when length < width (nuScenes conversions read 1.73 x 4.08; ``meta
    ["ego_size_swapped"]``).
route
    The file has none. The route is **the ego's logged path over the whole scene, start to end**
    (:mod:`ntt.scenario.logged_route`, resampled every ``route_spacing_m``). An ego that waits the
    whole scene (nuScenes has several at junctions) has a route of a few points on the lane it
    stands in; validation extends it along the lane graph (:mod:`ntt.scenario.validate`,
    ``meta["route_extended_m"]``).
bounds
    Before the lane graph and the route are built (both allocate in proportion to the scene's
    size) the scene is checked against :mod:`ntt.scenario.bounds`: an ego jump of impossible speed,
    a map of absurd total length or an ego far from every lane is a DataError.
"""

from __future__ import annotations

import pickle
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ntt.frames import SIM_DT, STEPS_PER_KEYFRAME
from ntt.geometry import distinct_points, headings, open_ring, point_to_polyline
from ntt.scenario import bounds
from ntt.scenario.errors import DataError
from ntt.scenario.lane_graph import LaneGraphConfig, infer_lane_graph
from ntt.scenario.logged_route import logged_route
from ntt.scenario.schema import EgoTrack, MapData, Scenario, Tracks
from ntt.scenario.validate import validate_scenario
from ntt.vocabulary import CYCLIST, OBSTACLE, PEDESTRIAN, VEHICLE

TRACK_CLASSES = {
    "VEHICLE": VEHICLE,
    "PEDESTRIAN": PEDESTRIAN,
    "CYCLIST": CYCLIST,
    "TRAFFIC_CONE": OBSTACLE,
    "TRAFFIC_BARRIER": OBSTACLE,
}
LANE_TYPE = "LANE_SURFACE_STREET"
DIVIDER_SOLID = {"ROAD_LINE_BROKEN_SINGLE_WHITE": False, "ROAD_LINE_SOLID_SINGLE_YELLOW": True}
BOUNDARY_TYPES = ("ROAD_LINE_SOLID_SINGLE_WHITE", "ROAD_EDGE_BOUNDARY")
CROSSING_TYPE = "CROSSWALK"
MAP_TYPES = {LANE_TYPE, CROSSING_TYPE, *DIVIDER_SOLID, *BOUNDARY_TYPES}
REQUIRED_KEYS = ("length", "metadata", "tracks", "map_features")
STATE_KEYS = ("position", "heading", "velocity", "valid", "length", "width")


@dataclass(frozen=True)
class ScenarioNetConfig:
    """Reader options (meters)."""

    default_lane_width_m: float = 3.5  # when no lane of the scene has a polygon
    min_lane_width_m: float = 2.5  # polygon-estimated widths are clipped to [min, max]
    max_lane_width_m: float = 5.0
    route_spacing_m: float = 1.0  # spacing of the route polyline
    lane_graph: LaneGraphConfig = field(default_factory=LaneGraphConfig)


class _Reader:
    """Errors of one file: ``fail`` raises a DataError naming the file and scene."""

    def __init__(self, file: str):
        self.file, self.scene = file, None

    def fail(self, msg: str) -> NoReturn:
        raise DataError(msg, file=self.file, scene=self.scene)

    def get(self, d: Any, key: str, where: str) -> Any:
        if not isinstance(d, dict):
            self.fail(f"{where} is a {type(d).__name__}, expected a dict")
        if key not in d:
            self.fail(f"missing key '{key}' in {where}")
        return d[key]

    def array(self, value: Any, what: str, rows: int | None, cols: int | None, finite: bool) -> np.ndarray:
        """``value`` as float64, (rows,) when ``cols`` is None (a (rows, 1) column is accepted),
        else (rows, >= cols) cut to (rows, cols); rows None = any number >= 1."""
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            self.fail(f"{what} is not a numeric array")
        if cols is None and arr.ndim == 2 and arr.shape[1] == 1:
            arr = arr[:, 0]
        ndim = 1 if cols is None else 2
        if (
            arr.ndim != ndim
            or len(arr) == 0
            or (rows is not None and len(arr) != rows)
            or (cols is not None and arr.shape[1] < cols)
        ):
            want = f"({rows or 'N'},)" if cols is None else f"({rows or 'N'}, {cols})"
            self.fail(f"{what} has shape {arr.shape}, expected {want}")
        arr = arr if cols is None else arr[:, :cols]
        if finite and not np.isfinite(arr).all():
            self.fail(f"{what} has non-finite values")
        return arr


def _load(path: Path, r: _Reader) -> dict:
    try:
        with path.open("rb") as f:
            data = pickle.load(f)
    except OSError as e:
        r.fail(f"cannot read the file ({e.strerror or e})")
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a corrupt file
        r.fail(f"corrupt or truncated pickle ({type(e).__name__}: {e})")
    if not isinstance(data, dict):
        r.fail(f"the pickle holds a {type(data).__name__}, expected a ScenarioNet dict")
    return data


def _width_from_polygon(lane: np.ndarray, ring: np.ndarray) -> float:
    """2 x median distance (m) from the lane's interior points to the polygon ``ring`` (open)."""
    pts = lane[1:-1] if len(lane) > 2 else lane.mean(0, keepdims=True)
    closed = np.concatenate([ring, ring[:1]])
    return 2.0 * float(np.median([point_to_polyline(p, closed)[0] for p in pts]))


def _offset_polygon(lane: np.ndarray, width: float) -> np.ndarray:
    """The strip (2N, 2) covering +-width / 2 either side of a centerline (N, 2)."""
    h = headings(lane)
    normal = np.stack([-np.sin(h), np.cos(h)], axis=1) * (width / 2.0)
    return np.concatenate([lane + normal, (lane - normal)[::-1]])


def _read_map(features: Any, nuscenes: bool, cfg: ScenarioNetConfig, r: _Reader) -> tuple[MapData, dict]:
    if not isinstance(features, dict):
        r.fail(f"map_features is a {type(features).__name__}, expected a dict")
    lanes, lane_ids, rings, dividers, solid, boundaries, crossings = [], [], [], [], [], [], []
    ignored, degenerate = Counter(), 0
    for fid, feat in features.items():
        kind = r.get(feat, "type", f"map feature '{fid}'")
        if kind not in MAP_TYPES:
            ignored[kind] += 1
            continue
        key = "polygon" if kind == CROSSING_TYPE else "polyline"
        poly = distinct_points(
            r.array(r.get(feat, key, f"map feature '{fid}'"), f"{fid}.{key}", None, 2, True)
        )
        if kind == CROSSING_TYPE:
            poly = open_ring(poly)
        if len(poly) < (3 if kind == CROSSING_TYPE else 2):
            degenerate += 1
        elif kind == CROSSING_TYPE:
            crossings.append(poly)
        elif kind == LANE_TYPE:
            lanes.append(poly)
            lane_ids.append(str(fid))
            ring = feat.get("polygon")
            rings.append(None if ring is None else open_ring(r.array(ring, f"{fid}.polygon", None, 2, True)))
        elif kind in DIVIDER_SOLID:
            dividers.append(poly)
            solid.append(DIVIDER_SOLID[kind])
        else:
            boundaries.append(poly)
    if not lanes:
        r.fail(f"the map has no lanes ({LANE_TYPE} features)")
    bounds.check_map_size(
        [*lanes, *dividers, *boundaries, *crossings, *(g for g in rings if g is not None)], r.fail
    )
    connector = np.array([nuscenes and ring is None for ring in rings], dtype=bool)
    width = np.full(len(lanes), np.nan)
    for i, (lane, ring) in enumerate(zip(lanes, rings, strict=True)):
        if ring is not None and len(ring) >= 3:
            width[i] = _width_from_polygon(lane, ring)
    width = np.clip(width, cfg.min_lane_width_m, cfg.max_lane_width_m)
    fill = float(np.nanmedian(width)) if np.isfinite(width).any() else cfg.default_lane_width_m
    width = np.where(np.isfinite(width), width, fill)
    drivable = [
        ring if ring is not None and len(ring) >= 3 else _offset_polygon(lane, w)
        for lane, ring, w in zip(lanes, rings, width, strict=True)
    ]
    graph = infer_lane_graph(lanes, connector, cfg.lane_graph)
    mapdata = MapData(
        lanes=lanes,
        lane_width=width,
        lane_successors=graph.successors,
        lane_left=graph.left,
        lane_right=graph.right,
        lane_road=graph.road,
        lane_is_connector=connector,
        dividers=dividers,
        divider_solid=np.array(solid, dtype=bool),
        boundaries=boundaries,
        crossings=crossings,
        drivable=drivable,
    )
    meta = {"lane_ids": lane_ids, "ignored_map_features": dict(ignored)}
    return mapdata, meta | {"degenerate_map_features": degenerate}


def _read_state(tid: str, track: Any, steps: int, r: _Reader) -> dict[str, np.ndarray]:
    state = r.get(track, "state", f"track '{tid}'")
    where = f"tracks['{tid}'].state"
    cols = {"position": 2, "velocity": 2}
    return {
        key: r.array(r.get(state, key, where), f"{where}['{key}']", steps, cols.get(key), False)
        for key in STATE_KEYS
    }


def _median_valid(x: np.ndarray, valid: np.ndarray) -> float:
    vals = x[valid & np.isfinite(x)]
    return float(np.median(vals)) if len(vals) else float("nan")


def _read_tracks(raw: Any, sdc_id: str, steps: int, r: _Reader) -> tuple[EgoTrack, Tracks, dict]:
    if not isinstance(raw, dict):
        r.fail(f"tracks is a {type(raw).__name__}, expected a dict")
    if sdc_id not in raw:
        r.fail(f"the ego (metadata['sdc_id'] = '{sdc_id}') is not in tracks")
    ego_state = _read_state(sdc_id, raw[sdc_id], steps, r)
    ego_valid = ego_state["valid"] > 0.5
    if not ego_valid.all():
        r.fail(f"the ego track is invalid at {int((~ego_valid).sum())} of {steps} steps")
    for key in ("position", "heading", "velocity"):
        bad = ~np.isfinite(ego_state[key]).reshape(steps, -1).all(1)
        if bad.any():
            r.fail(f"the ego {key} is non-finite at {int(bad.sum())} steps (first: step {np.argmax(bad)})")
    length = _median_valid(ego_state["length"], ego_valid)
    width = _median_valid(ego_state["width"], ego_valid)
    swapped = length < width
    ego = EgoTrack(
        xy=ego_state["position"],
        yaw=ego_state["heading"],
        vel=ego_state["velocity"],
        length=width if swapped else length,
        width=length if swapped else width,
    )
    states, cls, ids, ignored, never_valid = [], [], [], Counter(), 0
    for tid, track in raw.items():
        if tid == sdc_id:
            continue
        kind = r.get(track, "type", f"track '{tid}'")
        if kind not in TRACK_CLASSES:
            ignored[kind] += 1
            continue
        s = _read_state(str(tid), track, steps, r)
        s["valid"] = s["valid"] > 0.5
        if not s["valid"].any():
            never_valid += 1
            continue
        states.append(s)
        cls.append(TRACK_CLASSES[kind])
        ids.append(str(tid))

    def stack(key: str, shape: tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
        return np.array([s[key] for s in states], dtype=dtype).reshape(len(states), *shape)

    tracks = Tracks(
        xy=stack("position", (steps, 2)),
        yaw=stack("heading", (steps,)),
        vel=stack("velocity", (steps, 2)),
        length=np.array([_median_valid(s["length"], s["valid"]) for s in states]),
        width=np.array([_median_valid(s["width"], s["valid"]) for s in states]),
        cls=np.array(cls, dtype=np.int64),
        valid=stack("valid", (steps,), bool),
        ids=ids,
    )
    meta = {"ego_size_swapped": bool(swapped), "ignored_tracks": dict(ignored)}
    return ego, tracks, meta | {"agents_without_valid_steps": never_valid}


def read_scenarionet(path: str | Path, cfg: ScenarioNetConfig | None = None, **validate_kwargs) -> Scenario:
    """Read one ScenarioNet pickle into a validated Scenario (global frame, dt = 0.1 s).

    ``validate_kwargs`` go to :func:`ntt.scenario.validate.validate_scenario` (min_duration_s,
    min_route_m). Raises DataError naming the file and scene on bad input.
    """
    cfg = cfg or ScenarioNetConfig()
    path = Path(path)
    r = _Reader(str(path))
    data = _load(path, r)
    r.scene = str(data["id"]) if "id" in data else None
    for key in REQUIRED_KEYS:
        r.get(data, key, "the scenario dict")
    md = data["metadata"]
    r.scene = str(r.get(md, "scenario_id", "metadata"))
    dt = r.get(md, "sample_rate", "metadata")
    if not isinstance(dt, int | float) or abs(dt - SIM_DT) > 1e-6:
        r.fail(f"metadata['sample_rate'] is {dt!r}, expected {SIM_DT} s (this reader does not resample)")
    sdc_id = str(r.get(md, "sdc_id", "metadata"))
    steps = data["length"]
    if not isinstance(steps, int | np.integer) or steps < 2:
        r.fail(f"'length' is {steps!r}, expected an integer number of steps >= 2")
    ego, tracks, track_meta = _read_tracks(data["tracks"], sdc_id, int(steps), r)
    bounds.check_ego_motion(ego.xy, float(dt), r.fail)
    mapdata, map_meta = _read_map(data["map_features"], md.get("dataset") == "nuscenes", cfg, r)
    bounds.check_ego_on_map(ego.xy, mapdata.lanes, r.fail)
    scn = Scenario(
        scenario_id=r.scene,
        source="scenarionet",
        dt=float(dt),
        map=mapdata,
        agents=tracks,
        ego=ego,
        route=logged_route(ego.xy, ego.yaw, mapdata, cfg.lane_graph, cfg.route_spacing_m),
        meta={
            "file": path.name,
            "map": md.get("map"),
            "dataset": md.get("dataset"),
            "scenario_token": md.get("scenario_token"),
            "sdc_id": sdc_id,
            "keyframe_stride": STEPS_PER_KEYFRAME,
            "route_source": "logged ego path of the whole scene, start to end",
            **track_meta,
            **map_meta,
        },
    )
    return validate_scenario(scn, file=str(path), **validate_kwargs)
