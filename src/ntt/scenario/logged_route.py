"""The route of a logged drive: the ego's own path over the whole scene, start to end.

What a routing service queried with the scene's start and end returns, as in the paper; not the
next 3 s of any sample. ``polyline`` = the ego path resampled every ``spacing`` m (stops
removed; first and last pose kept exactly); ``lanes`` = the lane nearest each ego pose by
position and heading along the lane graph (:func:`ntt.scenario.lane_graph.match_lanes`),
consecutive repeats removed. Road-level simplification and meter-level noise are the
navigation-path module's job (:mod:`ntt.sample.navigation`).
"""

from __future__ import annotations

import numpy as np

from ntt.geometry import arc_length, distinct_points, headings, interpolate_at
from ntt.scenario.lane_graph import LaneGraph, LaneGraphConfig, densify, match_lanes
from ntt.scenario.schema import MapData, Route


def route_lanes(xy: np.ndarray, yaw: np.ndarray, mapdata: MapData, cfg: LaneGraphConfig) -> list[int]:
    """The lanes (in driving order, no consecutive repeats) matched to poses xy (T, 2), yaw (T,)."""
    points = densify(mapdata.lanes, cfg.probe_spacing_m)
    graph = LaneGraph(mapdata.lane_successors, mapdata.lane_left, mapdata.lane_right, mapdata.lane_road)
    matched = match_lanes(points, graph, xy, yaw, cfg)
    matched = matched[matched >= 0]
    keep = np.concatenate([[True], matched[1:] != matched[:-1]]) if len(matched) else np.zeros(0, bool)
    return matched[keep].tolist()


def logged_route(
    xy: np.ndarray, yaw: np.ndarray, mapdata: MapData, cfg: LaneGraphConfig, spacing: float
) -> Route:
    """The route of the logged ego poses xy (T, 2), yaw (T,) (see the module docstring)."""
    cum = arc_length(xy)
    polyline = interpolate_at(xy, np.concatenate([np.arange(0.0, cum[-1], spacing), [cum[-1]]]))
    polyline[0], polyline[-1] = xy[0], xy[-1]
    return Route(
        lanes=route_lanes(xy, yaw, mapdata, cfg), polyline=distinct_points(polyline), source="logged"
    )


def polyline_route(polyline: np.ndarray, mapdata: MapData, cfg: LaneGraphConfig, source: str) -> Route:
    """A route given as a polyline (R, 2) (a map service's; ``source`` one of
    ``ntt.vocabulary.ROUTE_SOURCES``): its lanes matched along its own headings."""
    polyline = distinct_points(np.asarray(polyline, dtype=np.float64))
    return Route(
        lanes=route_lanes(polyline, headings(polyline), mapdata, cfg), polyline=polyline, source=source
    )
