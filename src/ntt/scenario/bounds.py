"""Plausibility bounds of a scene, checked before anything allocates in proportion to its size.

The route is resampled every meter, lanes are densified every 0.5 m, the static raster covers
the ego's drive at 0.25 m: one absurd coordinate (a position of 1e9 m) would make any of them
ask for gigabytes. Every source's scene is checked against these named bounds first (the
ScenarioNet reader before it builds the lane graph and the route, then
:func:`ntt.scenario.validate.validate_scenario` again for every source); a scene outside them is a
:class:`~ntt.scenario.errors.DataError` naming the cause.

``MAX_EGO_SPEED_MPS``
    No step of the ego may move faster than this (a jump of impossible speed).
``MAX_DRIVE_EXTENT_M``
    Each side of the bounding box of the ego's drive (the static raster is about
    (side / 0.25 m)^2 bytes: 144 MB at the bound).
``MAX_MAP_LENGTH_M`` / ``MAX_ROUTE_M``
    Total length of all map polylines / of the route polyline.
``MAX_EGO_MAP_DISTANCE_M``
    Every ego pose lies this close to a lane (a drive the map does not cover yields no map
    elements and no drivable area).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NoReturn

import numpy as np

from ntt.geometry import arc_length
from ntt.scenario.lane_graph import densify

MAX_EGO_SPEED_MPS = 70.0  # 252 km/h
MAX_DRIVE_EXTENT_M = 3_000.0
MAX_MAP_LENGTH_M = 500_000.0  # nuScenes scene maps: ~27 km
MAX_ROUTE_M = 50_000.0
MAX_EGO_MAP_DISTANCE_M = 50.0
_PROBE_M = 5.0  # lanes are densified at this spacing for the ego-to-map distance

Fail = Callable[[str], NoReturn]  # raises a DataError naming the file and scene


def _lengths(polys: Sequence[np.ndarray]) -> float:
    return float(sum(arc_length(np.asarray(p, np.float64))[-1] for p in polys))


def check_ego_motion(xy: np.ndarray, dt: float, fail: Fail) -> None:
    """Ego positions xy (T, 2) (finite) at step ``dt`` s: speed and drive extent bounds."""
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1) / dt
    if len(step) and step.max() > MAX_EGO_SPEED_MPS:
        k = int(np.argmax(step))
        fail(
            f"the ego jumps {step[k] * dt:.4g} m between steps {k} and {k + 1} "
            f"({step[k]:.4g} m/s > {MAX_EGO_SPEED_MPS} m/s)"
        )
    side = np.ptp(xy, axis=0).max()
    if side > MAX_DRIVE_EXTENT_M:
        fail(f"the ego's drive spans {side:.4g} m (> {MAX_DRIVE_EXTENT_M} m)")


def check_map_size(polys: Sequence[np.ndarray], fail: Fail) -> None:
    """Every map polyline (N_i, 2) (finite) together: total length bound."""
    total = _lengths(polys)
    if total > MAX_MAP_LENGTH_M:
        fail(f"the map polylines are {total:.4g} m long in total (> {MAX_MAP_LENGTH_M} m)")


def check_route_size(poly: np.ndarray, fail: Fail) -> None:
    total = _lengths([poly])
    if total > MAX_ROUTE_M:
        fail(f"the route is {total:.4g} m long (> {MAX_ROUTE_M} m)")


def check_ego_on_map(xy: np.ndarray, lanes: Sequence[np.ndarray], fail: Fail) -> None:
    """Every ego position xy (T, 2) within ``MAX_EGO_MAP_DISTANCE_M`` of a lane (call after
    :func:`check_map_size`: the lanes are densified)."""
    if not len(lanes):
        return
    dist = densify(list(lanes), _PROBE_M).tree.query(xy)[0]
    k = int(np.argmax(dist))
    if dist[k] > MAX_EGO_MAP_DISTANCE_M:
        fail(
            f"the ego is {dist[k]:.4g} m from the nearest lane at step {k} "
            f"(> {MAX_EGO_MAP_DISTANCE_M} m): the map does not cover its drive"
        )
