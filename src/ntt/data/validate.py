"""The Scenario invariants, checked for every source before samples are built.

:func:`validate_scenario` raises :class:`ntt.data.errors.DataError` (naming the file and the
scene) on anything a sample builder could silently get wrong, and applies two documented
fallbacks instead of failing, each recorded in ``Scenario.meta`` (counts accumulate, so
validating twice changes nothing):

``meta["agent_steps_invalidated"]``
    Non-finite values of a non-ego agent: at steps already invalid they are replaced by 0
    (invalid steps hold arbitrary finite values, per the schema); at *valid* steps the step is
    marked invalid and zeroed, and the count of such steps is added here. The ego has no such
    fallback: any non-finite ego value is an error.
``meta["route_extended_m"]``
    A route polyline shorter than ``min_route_m`` is extended by linear extrapolation along the
    heading of its last segment until it is ``min_route_m`` long (the navigation path needs
    50 m of route ahead); the meters added are recorded here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NoReturn

import numpy as np

from ntt.data.errors import DataError
from ntt.data.scenario import Route, Scenario, Tracks
from ntt.geometry import arc_length
from ntt.vocabulary import AGENT_CLASSES

Fail = Callable[[str], NoReturn]  # raises a DataError naming the file and scene


def _check_shape(arr: np.ndarray, shape: tuple[int, ...], what: str, fail: Fail) -> None:
    if np.shape(arr) != shape:
        fail(f"{what} has shape {np.shape(arr)}, expected {shape}")


def _check_finite(arr: np.ndarray, what: str, fail: Fail) -> None:
    bad = ~np.isfinite(np.asarray(arr, dtype=np.float64))
    if bad.any():
        fail(f"{what} has {int(bad.sum())} non-finite values")


def _check_polylines(polys: list[np.ndarray], what: str, min_points: int, fail: Fail) -> None:
    for k, poly in enumerate(polys):
        if np.ndim(poly) != 2 or np.shape(poly)[1] != 2 or len(poly) < min_points:
            fail(f"{what}[{k}] has shape {np.shape(poly)}, expected (N >= {min_points}, 2)")
        _check_finite(poly, f"{what}[{k}]", fail)


def _check_indices(idx: np.ndarray, n: int, what: str, fail: Fail, allow_none: bool = False) -> None:
    idx = np.asarray(idx)
    lo = -1 if allow_none else 0
    if idx.size and (idx.min() < lo or idx.max() >= n):
        fail(f"{what} holds indices outside [{lo}, {n})")


def _check_map(scn: Scenario, fail: Fail) -> None:
    m = scn.map
    num = m.num_lanes
    if num == 0:
        fail("the map has no lanes")
    _check_polylines(m.lanes, "lane", 2, fail)
    for name in ("lane_width", "lane_left", "lane_right", "lane_road", "lane_is_connector"):
        _check_shape(getattr(m, name), (num,), name, fail)
    _check_finite(m.lane_width, "lane_width", fail)
    if (m.lane_width <= 0).any():
        fail("lane_width must be > 0")
    if len(m.lane_successors) != num:
        fail(f"lane_successors has {len(m.lane_successors)} entries, expected {num}")
    for i, succ in enumerate(m.lane_successors):
        _check_indices(np.asarray(succ, dtype=np.int64), num, f"lane_successors[{i}]", fail)
    _check_indices(m.lane_left, num, "lane_left", fail, allow_none=True)
    _check_indices(m.lane_right, num, "lane_right", fail, allow_none=True)
    _check_polylines(m.dividers, "divider", 2, fail)
    _check_shape(m.divider_solid, (len(m.dividers),), "divider_solid", fail)
    _check_polylines(m.boundaries, "boundary", 2, fail)
    _check_polylines(m.crossings, "crossing", 3, fail)
    _check_polylines(m.drivable, "drivable", 3, fail)


def _check_ego(scn: Scenario, fail: Fail) -> None:
    e, t = scn.ego, scn.num_steps
    _check_shape(e.xy, (t, 2), "ego.xy", fail)
    _check_shape(e.yaw, (t,), "ego.yaw", fail)
    _check_shape(e.vel, (t, 2), "ego.vel", fail)
    for name in ("xy", "yaw", "vel", "length", "width"):
        _check_finite(getattr(e, name), f"ego.{name}", fail)
    if e.length <= 0 or e.width <= 0:
        fail(f"ego size {e.length} x {e.width} m must be positive")


def _clean_agents(scn: Scenario, fail: Fail) -> tuple[Tracks, int]:
    """Shape checks, then the non-finite fallback; returns new Tracks and the steps invalidated."""
    a, t = scn.agents, scn.num_steps
    n = a.num_agents
    _check_shape(a.xy, (n, t, 2), "agents.xy", fail)
    _check_shape(a.yaw, (n, t), "agents.yaw", fail)
    _check_shape(a.vel, (n, t, 2), "agents.vel", fail)
    _check_shape(a.valid, (n, t), "agents.valid", fail)
    for name in ("length", "width", "cls"):
        _check_shape(getattr(a, name), (n,), f"agents.{name}", fail)
    if a.ids and len(a.ids) != n:
        fail(f"agents.ids has {len(a.ids)} entries, expected {n}")
    _check_indices(a.cls, len(AGENT_CLASSES), "agents.cls", fail)
    for name in ("length", "width"):
        size = getattr(a, name)
        if not (np.isfinite(size).all() and (size > 0).all()):
            fail(f"agents.{name} must be finite and > 0")
    bad = ~(np.isfinite(a.xy).all(-1) & np.isfinite(a.yaw) & np.isfinite(a.vel).all(-1))
    if not bad.any():
        return a, 0
    keep = ~bad
    tracks = dataclasses.replace(
        a,
        xy=np.where(keep[..., None], a.xy, 0.0),
        yaw=np.where(keep, a.yaw, 0.0),
        vel=np.where(keep[..., None], a.vel, 0.0),
        valid=np.asarray(a.valid, dtype=bool) & keep,
    )
    return tracks, int((bad & np.asarray(a.valid, dtype=bool)).sum())


def _extend_route(route: Route, min_route_m: float, fail: Fail) -> tuple[Route, float]:
    """The route, extended along its last heading to ``min_route_m``; and the meters added."""
    poly = np.asarray(route.polyline, dtype=np.float64)
    length = float(arc_length(poly)[-1])
    if length >= min_route_m - 1e-6:
        return route, 0.0
    seg = np.diff(poly, axis=0)
    moving = np.flatnonzero(np.linalg.norm(seg, axis=1) > 1e-9)
    if len(moving) == 0:
        fail("route polyline has fewer than 2 distinct points")
    direction = seg[moving[-1]] / np.linalg.norm(seg[moving[-1]])
    extra = min_route_m - length
    extended = np.concatenate([poly, poly[-1:] + extra * direction], axis=0)
    return Route(lanes=list(route.lanes), polyline=extended), extra


def validate_scenario(
    scn: Scenario,
    file: str | None = None,
    min_duration_s: float = 5.0,
    min_route_m: float = 50.0,
    min_ego_travel_m: float = 1.0,
) -> Scenario:
    """Check ``scn``'s invariants; return it, with the module's fallbacks applied, as a copy.

    file             named in errors (default: ``scn.meta["file"]``)
    min_duration_s   shortest accepted scenario, (T - 1) * dt (s)
    min_route_m      shorter route polylines are extended to this length (m)
    min_ego_travel_m an ego whose path is shorter than this never moves: error (m)
    Raises DataError on: inconsistent shapes, non-finite map / ego / route values, dt <= 0,
    too short a scenario, no lanes, an ego that does not move, out-of-range indices.
    """
    file = file if file is not None else scn.meta.get("file")

    def fail(msg: str) -> NoReturn:
        raise DataError(msg, file=file, scene=scn.scenario_id)

    if not (np.isfinite(scn.dt) and scn.dt > 0):
        fail(f"dt must be finite and > 0, got {scn.dt}")
    if np.ndim(scn.ego.xy) != 2:
        fail(f"ego.xy has shape {np.shape(scn.ego.xy)}, expected (T, 2)")
    _check_ego(scn, fail)
    if scn.duration < min_duration_s - 1e-9:
        fail(f"scenario lasts {scn.duration:.2f} s, shorter than {min_duration_s} s")
    travel = float(arc_length(scn.ego.xy)[-1])
    if travel < min_ego_travel_m:
        fail(f"the ego travels {travel:.2f} m in total (< {min_ego_travel_m} m): it never moves")
    _check_map(scn, fail)
    agents, invalidated = _clean_agents(scn, fail)
    _check_polylines([scn.route.polyline], "route.polyline", 2, fail)
    _check_indices(np.asarray(scn.route.lanes, dtype=np.int64), scn.map.num_lanes, "route.lanes", fail)
    route, extended = _extend_route(scn.route, min_route_m, fail)
    meta = dict(scn.meta)
    meta["agent_steps_invalidated"] = meta.get("agent_steps_invalidated", 0) + invalidated
    meta["route_extended_m"] = meta.get("route_extended_m", 0.0) + extended
    return dataclasses.replace(scn, agents=agents, route=route, meta=meta)
