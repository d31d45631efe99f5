"""The Scenario invariants, checked for every source before samples are built.

:func:`validate_scenario` raises :class:`ntt.scenario.errors.DataError` (naming the file and the
scene) on anything a sample builder could silently get wrong or could not bound in memory
(:mod:`ntt.scenario.bounds`: an ego jump of impossible speed, a drive the map does not cover), and
applies documented fallbacks instead of failing, each recorded in ``Scenario.meta`` (counts
accumulate, so validating twice changes nothing):

``meta["agent_steps_invalidated"]``
    Non-finite values of a non-ego agent: at steps already invalid they are replaced by 0
    (invalid steps hold arbitrary finite values, per the schema); at *valid* steps the step is
    marked invalid and zeroed, and the count of such steps is added here. The ego has no such
    fallback: any non-finite ego value is an error.
``meta["agents_dropped_nonfinite"]``
    An agent left with no valid step by that fallback (non-finite at every valid step) is
    dropped and counted here (and logged). Where that drops every agent of a scene that has
    agents, the scene is an error: its tracks are broken, not empty.
``meta["route_extended_m"]``
    A route polyline shorter than ``min_route_m`` (the navigation path needs 50 m of route
    ahead; an ego that waits at a junction the whole scene drives less than a meter) is
    extended **along the lane graph** (:func:`ntt.scenario.lane_graph.follow_lanes`): from the
    lane the route ends on (its last lane, or the lane nearest its end by position and heading)
    along the straightest successors, so it stays on the lanes; the lanes are appended to
    ``route.lanes`` and the meters added recorded here. Where the graph ends first the route
    stays shorter; with no lane at its end it is not extended. A route that still has fewer
    than 2 distinct points is an error.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from typing import NoReturn

import numpy as np

from ntt.geometry import arc_length, point_to_polyline
from ntt.scenario import bounds
from ntt.scenario.errors import DataError
from ntt.scenario.lane_graph import LaneGraph, LaneGraphConfig, densify, follow_lanes, match_lanes
from ntt.scenario.schema import Route, Scenario, Tracks
from ntt.vocabulary import AGENT_CLASSES, ROUTE_SOURCES

log = logging.getLogger(__name__)
_END_HEADING_RUN_M = 2.0  # the route's heading at its end is taken over its last this many m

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
    if e.status is not None:  # measured speed, acceleration, yaw rate per step
        _check_shape(e.status, (t, 3), "ego.status", fail)
        _check_finite(e.status, "ego.status", fail)
    if e.length <= 0 or e.width <= 0:
        fail(f"ego size {e.length} x {e.width} m must be positive")


def _clean_agents(scn: Scenario, fail: Fail) -> tuple[Tracks, int, int]:
    """Shape checks, then the non-finite fallback; returns new Tracks, the steps invalidated
    and the agents dropped (non-finite at every valid step)."""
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
    valid = np.asarray(a.valid, dtype=bool)
    bad = ~(np.isfinite(a.xy).all(-1) & np.isfinite(a.yaw) & np.isfinite(a.vel).all(-1))
    lost = valid.any(1) & ~(valid & ~bad).any(1)  # non-finite at every valid step
    if lost.any() and lost.all():
        fail(f"all {n} agents are non-finite at every valid step")
    for name in ("length", "width"):
        size = getattr(a, name)[~lost]
        if not (np.isfinite(size).all() and (size > 0).all()):
            fail(f"agents.{name} must be finite and > 0")
    if not bad.any():
        return a, 0, 0
    keep, rows = ~bad, ~lost
    tracks = dataclasses.replace(
        a,
        xy=np.where(keep[..., None], a.xy, 0.0)[rows],
        yaw=np.where(keep, a.yaw, 0.0)[rows],
        vel=np.where(keep[..., None], a.vel, 0.0)[rows],
        length=np.asarray(a.length)[rows],
        width=np.asarray(a.width)[rows],
        cls=np.asarray(a.cls)[rows],
        valid=(valid & keep)[rows],
        ids=[i for i, k in zip(a.ids, rows, strict=True) if k] if a.ids else [],
    )
    return tracks, int((bad & valid)[rows].sum()), int(lost.sum())


def _end_heading(poly: np.ndarray, scn: Scenario) -> float:
    """The route's heading at its end (over its last ``_END_HEADING_RUN_M``); the ego's final
    heading where the route is shorter (an ego that waits)."""
    cum = arc_length(poly)
    if cum[-1] < _END_HEADING_RUN_M:
        return float(scn.ego.yaw[-1])
    d = poly[-1] - poly[int(np.searchsorted(cum, cum[-1] - _END_HEADING_RUN_M, side="right")) - 1]
    return float(np.arctan2(d[1], d[0]))


def _end_lane(scn: Scenario, end: np.ndarray, heading: float, cfg: LaneGraphConfig) -> int:
    """The lane the route ends on: its last lane where that is near its end, else the lane
    nearest the end by position and heading; -1 if none."""
    m, lanes = scn.map, scn.route.lanes
    if lanes and point_to_polyline(end, np.asarray(m.lanes[lanes[-1]], np.float64))[0] <= cfg.match_radius_m:
        return int(lanes[-1])
    graph = LaneGraph(m.lane_successors, m.lane_left, m.lane_right, m.lane_road)
    points = densify(m.lanes, cfg.probe_spacing_m)
    return int(match_lanes(points, graph, end[None], np.array([heading]), cfg)[0])


def _extend_route(scn: Scenario, min_route_m: float, fail: Fail) -> tuple[Route, float]:
    """The route, extended along the lane graph towards ``min_route_m``; and the meters added."""
    route = scn.route
    poly = np.asarray(route.polyline, dtype=np.float64)
    length = float(arc_length(poly)[-1])
    out, added = route, 0.0
    if length < min_route_m - 1e-6:
        cfg = LaneGraphConfig()
        lane = _end_lane(scn, poly[-1], _end_heading(poly, scn), cfg)
        if lane >= 0:
            path, used = follow_lanes(
                scn.map.lanes, scn.map.lane_successors, lane, poly[-1], min_route_m - length
            )
            if len(path) > 1:
                lanes = list(route.lanes)
                lanes += [k for k in used if not lanes or lanes[-1] != k]
                out = Route(lanes=lanes, polyline=np.concatenate([poly, path[1:]]), source=scn.route.source)
                added = float(arc_length(path)[-1])
    if not (np.linalg.norm(np.diff(out.polyline, axis=0), axis=1) > 1e-9).any():
        fail("route polyline has fewer than 2 distinct points and no lane to follow from its end")
    return out, added


def validate_scenario(
    scn: Scenario,
    file: str | None = None,
    min_duration_s: float = 5.0,
    min_route_m: float = 50.0,
) -> Scenario:
    """Check ``scn``'s invariants; return it, with the module's fallbacks applied, as a copy.

    file             named in errors (default: ``scn.meta["file"]``)
    min_duration_s   shortest accepted scenario, (T - 1) * dt (s)
    min_route_m      shorter route polylines are extended along the lane graph towards this (m)
    Raises DataError on: inconsistent shapes, non-finite map / ego (its measured status
    included) / route values, dt <= 0,
    too short a scenario, no lanes, out-of-range indices, a scene outside the bounds of
    :mod:`ntt.scenario.bounds`, agents all non-finite, a route that cannot have 2 distinct points.
    An ego that waits (never moves) is valid.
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
    bounds.check_ego_motion(scn.ego.xy, scn.dt, fail)
    _check_map(scn, fail)
    m = scn.map
    bounds.check_map_size([*m.lanes, *m.dividers, *m.boundaries, *m.crossings, *m.drivable], fail)
    bounds.check_ego_on_map(scn.ego.xy, m.lanes, fail)
    agents, invalidated, dropped = _clean_agents(scn, fail)
    if dropped:
        log.warning(
            "%s [scene %s]: dropped %d agents non-finite at every valid step", file, scn.scenario_id, dropped
        )
    if scn.route.source not in ROUTE_SOURCES:
        fail(f"route.source is {scn.route.source!r}, expected one of {ROUTE_SOURCES}")
    _check_polylines([scn.route.polyline], "route.polyline", 1, fail)
    bounds.check_route_size(scn.route.polyline, fail)
    _check_indices(np.asarray(scn.route.lanes, dtype=np.int64), scn.map.num_lanes, "route.lanes", fail)
    route, extended = _extend_route(dataclasses.replace(scn, agents=agents), min_route_m, fail)
    meta = dict(scn.meta)
    meta["agent_steps_invalidated"] = meta.get("agent_steps_invalidated", 0) + invalidated
    meta["agents_dropped_nonfinite"] = meta.get("agents_dropped_nonfinite", 0) + dropped
    meta["route_extended_m"] = meta.get("route_extended_m", 0.0) + extended
    return dataclasses.replace(scn, agents=agents, route=route, meta=meta)
