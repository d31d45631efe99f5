"""Progress along the route: nuPlan's ``ego_progress_along_expert_route.py`` and
``ego_is_making_progress.py`` (thresholds from their ``*_statistics.yaml``: 2 m, 0.2).

nuPlan measures progress along the baselines of the roadblocks the expert drove through; here
along the route's polyline (``Route.polyline``, the expert's path), which the procedural expert
follows: the progress of a track is the arc length of its last on-route pose's projection on the
polyline minus that of its first pose. A pose is on the route while it lies within
``route_max_lateral_m`` of the polyline (nuPlan: inside a route roadblock); off the route its
progress is not counted, as in nuPlan. Each pose is projected within the distance the track
drove since its last on-route pose (plus ``route_search_margin_m``) of that pose's arc length,
so that a route passing near itself does not make the projection jump."""

from __future__ import annotations

from bisect import bisect_left, bisect_right

import numpy as np

from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.segments import near_points, polyline_segments, project_on_segments


def route_progress(xy: np.ndarray, polyline: np.ndarray, cfg: ClosedLoopMetricConfig) -> float:
    """Progress (m, negative when the track moved backwards) of the track ``xy`` (T, 2) along
    ``polyline`` (R, 2), from its first on-route pose (0 when it is never on the route)."""
    a, b, _, arc0 = polyline_segments([polyline])
    keep = near_points(a, b, xy, cfg.route_max_lateral_m)
    a, b, arc0 = a[keep], b[keep], arc0[keep]
    if len(a) == 0:
        return 0.0
    seg_end = arc0 + np.hypot(*(b - a).T)  # arc0 and seg_end increase along the polyline
    dist, along = project_on_segments(xy, a, b)
    arc = arc0[None] + along  # (T, S)
    steps = np.concatenate([[0.0], np.hypot(*np.diff(xy, axis=0).T)]).tolist()
    starts, ends = arc0.tolist(), seg_end.tolist()
    start = s_ref = None
    driven = 0.0
    for t in range(len(xy)):
        driven += steps[t]
        lo, hi = 0, len(a)
        if s_ref is not None:
            reach = driven + cfg.route_search_margin_m
            lo = bisect_left(ends, s_ref - reach)
            hi = max(lo, bisect_right(starts, s_ref + reach))
        if hi == lo:
            continue
        k = lo + int(np.argmin(dist[t, lo:hi]))
        if dist[t, k] <= cfg.route_max_lateral_m:
            s_ref, driven = float(arc[t, k]), 0.0
            start = s_ref if start is None else start
    return 0.0 if s_ref is None else s_ref - start


def ego_progress_ratio(ego_m: float, expert_m: float, cfg: ClosedLoopMetricConfig) -> float:
    """nuPlan's EP: 0 when the ego moved back more than ``progress_floor_m``, else
    min(1, max(ego, floor) / max(expert, floor))."""
    if ego_m < -cfg.progress_floor_m:
        return 0.0
    floor = cfg.progress_floor_m
    return min(1.0, max(ego_m, floor) / max(expert_m, floor))


def making_progress(ratio: float, cfg: ClosedLoopMetricConfig) -> float:
    """nuPlan's MP: 1.0 when the EP ratio is at least ``min_progress_ratio``, else 0.0."""
    return float(ratio >= cfg.min_progress_ratio)


def route_completion(ego_m: float, expert_m: float, cfg: ClosedLoopMetricConfig) -> float:
    """The share of the route the expert's log covers from the start that the ego covered:
    ego progress / expert progress in [0, 1]; 1.0 where the expert moved less than
    ``progress_floor_m`` (nothing to complete)."""
    if expert_m < cfg.progress_floor_m:
        return 1.0
    return float(np.clip(ego_m / expert_m, 0.0, 1.0))
