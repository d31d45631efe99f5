"""The route of a nuScenes scene, from one of three sources (``route_source``; ``meta["route_source"]``).

``logged``   the ego's logged drive over the whole scene (:mod:`ntt.scenario.logged_route`), as
             the ScenarioNet reader does; every scene has one.
``can_bus``  the CAN bus ``route`` message (:mod:`ntt.scenario.nuscenes.can_bus`): the log's
             baseline route, cut to the scene (from ``route_before_m`` before the point nearest
             the ego's first pose to ``route_after_m`` past the one nearest its last).
``latlon``   a route given in latitude / longitude (WGS 84, a map app's output) in
             ``route_file``: ``{"scene-0061": [[lat, lon], ...], ...}``, converted to the map's
             frame with the map's published origin (:func:`latlon_to_map`), then cut as ``can_bus``.

Lanes along a given route are matched to its own headings (:func:`ntt.scenario.logged_route.polyline_route`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ntt.geometry import arc_length, interpolate_at, point_to_polyline
from ntt.vocabulary import ROUTE_SOURCES

SOURCES = tuple(s for s in ROUTE_SOURCES if s != "planned")  # a log has no planned route
EARTH_RADIUS_M = 6.378137e6  # the devkit's (nuscenes/scripts/export_poses.py), WGS 84 semi-major axis


def map_origins() -> dict[str, tuple[float, float]]:
    """Each nuScenes location's published origin (lat, lon), the south-west corner of its map
    (from the devkit: ``nuscenes.scripts.export_poses.REFERENCE_COORDINATES``)."""
    from nuscenes.scripts.export_poses import REFERENCE_COORDINATES

    return {k: (float(v[0]), float(v[1])) for k, v in REFERENCE_COORDINATES.items()}


def latlon_to_map(latlon: np.ndarray, origin: tuple[float, float]) -> np.ndarray:
    """Points (N, 2) of (lat, lon) degrees -> map frame (x east, y north, m) of a map whose origin is
    ``origin`` (lat, lon): the inverse of the devkit's ``get_coordinate`` (distance along the great
    circle from the origin and the initial bearing, clockwise from north)."""
    lat0, lon0 = math.radians(origin[0]), math.radians(origin[1])
    out = np.zeros((len(latlon), 2))
    for i, (lat_deg, lon_deg) in enumerate(np.asarray(latlon, dtype=np.float64)):
        lat, dlon = math.radians(lat_deg), math.radians(lon_deg) - lon0
        a = math.sin((lat - lat0) / 2) ** 2 + math.cos(lat0) * math.cos(lat) * math.sin(dlon / 2) ** 2
        dist = 2 * EARTH_RADIUS_M * math.asin(math.sqrt(min(a, 1.0)))
        bearing = math.atan2(
            math.sin(dlon) * math.cos(lat),
            math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * math.cos(dlon),
        )
        out[i] = dist * math.sin(bearing), dist * math.cos(bearing)
    return out


def read_latlon_route(route_file: Path, scene_name: str) -> np.ndarray:
    """The scene's (lat, lon) points (N, 2) of a route file; ValueError naming what is missing."""
    with Path(route_file).open() as f:
        routes = json.load(f)
    if scene_name not in routes:
        raise ValueError(f"the route file {route_file} has no route for {scene_name}")
    pts = np.asarray(routes[scene_name], dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.isfinite(pts).all():
        raise ValueError(f"the route of {scene_name} in {route_file} is not a list of >= 2 [lat, lon] pairs")
    return pts


def cut_route(route: np.ndarray, ego_xy: np.ndarray, before_m: float, after_m: float) -> np.ndarray:
    """The part (K, 2) of a route polyline (R, 2) around a drive ego_xy (T, 2): from ``before_m``
    before the route point nearest the drive's start to ``after_m`` past the one nearest its end."""
    s0 = point_to_polyline(ego_xy[0], route)[1]
    s1 = point_to_polyline(ego_xy[-1], route)[1]
    cum = arc_length(route)
    lo, hi = max(min(s0, s1) - before_m, 0.0), min(max(s0, s1) + after_m, float(cum[-1]))
    inner = route[(cum > lo) & (cum < hi)]
    return np.concatenate([interpolate_at(route, [lo]), inner, interpolate_at(route, [hi])])
