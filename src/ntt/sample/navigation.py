"""The navigation path: what a routing service would answer for the drive, from the route only.

It is built **from ``Scenario.route`` only, never from the ego's (future) trajectory**, once per
scenario (:func:`build_navigation_route`), as a routing service answers once per drive:

1. Road level. The route polyline is densified (1 m). Where the route lists its lanes and the
   map knows ``lane_road`` (>= 0; procedural towns), each point on a non-connector lane is
   shifted along the route normal to the road centre, taken as the mean of the nearest points
   of all non-connector lanes of that road (both directions) abreast of it within
   ``road_half_width`` m; points on junction connectors get the offset interpolated along the
   arc between the roads around them (``road_centre`` knob). The result is simplified by
   Douglas-Peucker (``simplify_tolerance``).
2. Meter-level error (``noise`` knob), drawn once per drive from the seed: a lateral bias b
   (normal, ``lateral_std``), a longitudinal shift l (normal, ``longitudinal_std``: the whole
   path is translated by l along the drive's initial direction, that of its first
   ``_HEADING_RUN`` m, as a map offset would; a turn then comes l m later) and a smooth
   lateral jitter j(s) (Gaussian-filtered white noise of stationary std ``jitter_std`` and
   correlation exp(-d^2 / (2 l_c^2)), l_c = ``jitter_corr_length``). The path is offset by
   b + j(s) along its left normal.
3. Resampled at ``spacing`` (5 m) along the arc from its start.

Per frame, :func:`nav_path` takes the route point nearest the ego centre (searching the whole
route on the first frame, then from the last match up to ``search_ahead`` m further) among the
points where the route runs within 90 deg of the ego's heading (a route that comes back along a
road it took, on the road-level path, passes the same place in both directions: the way the ego
faces is the one it is on; any point when none runs that way) and the next m points, in the ego
frame; past the route end it continues linearly along the last
segment at the same spacing.

:func:`reroute` makes the navigation route of another path that shares the road-level path of
step 1 up to a point (e.g. through another exit of a junction): the same noise draw, so that
its points before that point equal the original's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ntt.frames import to_ego
from ntt.geometry import arc_length, interpolate_at, resample_max_spacing, resample_spacing, simplify
from ntt.sample.config import NavConfig
from ntt.sample.polylines import resample_max_spacing_rows
from ntt.scenario.schema import MapData, Route

_DENSE = 1.0  # working resolution of the route (m)
_HEADING_RUN = 20.0  # the drive's initial direction is taken over its first this many m


@dataclass
class NavigationRoute:
    """points (P, 2): the noisy road-level route at ``spacing`` (global frame); error (3,):
    lateral bias (m), longitudinal shift (m), RMS of the jitter (m); road (N, 2): the road-level
    path of step 1, before the noise (at most ``_DENSE`` m spacing); start_dir (2,): the drive's
    initial direction (not normalised), along which the longitudinal shift moves the path."""

    points: np.ndarray
    error: np.ndarray
    spacing: float
    road: np.ndarray
    start_dir: np.ndarray


def left_normals(poly: np.ndarray) -> np.ndarray:
    """Unit left normals (N, 2) of a polyline (N >= 2) from central differences."""
    d = np.gradient(poly, axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return np.stack([-d[:, 1], d[:, 0]], axis=1)


def _dense_lanes(m: MapData, ids: np.ndarray) -> dict[int, np.ndarray]:
    """Lanes ``ids`` (duplicates allowed) resampled at ``_DENSE / 2`` m, by lane index."""
    ids = np.unique(ids).astype(np.int64)
    if not len(ids):
        return {}
    polys = [np.asarray(m.lanes[i], float) for i in ids]
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in polys])]).astype(np.int64)
    pts, offsets = resample_max_spacing_rows(np.concatenate(polys), offsets, _DENSE / 2)
    return {i: pts[a:b] for i, a, b in zip(ids.tolist(), offsets[:-1], offsets[1:], strict=True)}


def road_centre_offset(dense: np.ndarray, route: Route, m: MapData, half_width: float) -> np.ndarray:
    """Lateral offset (N,) along the left normal that moves each dense route point (N, 2) to its
    road centre; zero where the route lists no lanes."""
    if not route.lanes:
        return np.zeros(len(dense))
    lanes = _dense_lanes(m, np.asarray(route.lanes))
    route_pts = [lanes[i] for i in route.lanes]
    owner = np.concatenate([np.full(len(p), i) for i, p in zip(route.lanes, route_pts, strict=True)])
    lane = owner[cKDTree(np.concatenate(route_pts)).query(dense)[1]]
    normal = left_normals(dense)
    offset = np.full(len(dense), np.nan)
    roads = np.unique(m.lane_road[lane[~m.lane_is_connector[lane]]])
    lanes |= _dense_lanes(m, np.flatnonzero(np.isin(m.lane_road, roads[roads >= 0]) & ~m.lane_is_connector))
    for road in roads:
        if road < 0:  # the source does not know this lane's road
            continue
        on_road = (m.lane_road[lane] == road) & ~m.lane_is_connector[lane]
        members = np.flatnonzero((m.lane_road == road) & ~m.lane_is_connector)
        total, count = np.zeros((on_road.sum(), 2)), np.zeros(on_road.sum())
        for j in members:
            pts = lanes[j]
            dist, k = cKDTree(pts).query(dense[on_road])
            along = np.abs(((pts[k] - dense[on_road]) * normal[on_road][:, ::-1] * [1, -1]).sum(1))
            near = (dist <= half_width) & (along <= _DENSE)  # abreast of the point, not a lane's end
            total[near] += pts[k[near]]
            count[near] += 1
        centre = total / np.maximum(count, 1)[:, None]
        offset[on_road] = ((centre - dense[on_road]) * normal[on_road]).sum(1)
    known = ~np.isnan(offset)
    if not known.any():
        return np.zeros(len(dense))
    s = arc_length(dense)
    return np.interp(s, s[known], offset[known])


def smooth_noise(n: int, step: float, std: float, corr_length: float, rng: np.random.Generator) -> np.ndarray:
    """(n,) stationary Gaussian noise sampled every ``step`` m with std ``std`` and correlation
    exp(-d^2 / (2 corr_length^2)) (white noise filtered by a Gaussian of sigma corr_length / sqrt 2)."""
    sigma = corr_length / np.sqrt(2.0) / step
    half = int(np.ceil(4 * sigma))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    kernel /= np.sqrt((kernel**2).sum())
    return std * np.convolve(rng.standard_normal(n + 2 * half), kernel, mode="valid")


def road_level_path(route: Route, m: MapData, cfg: NavConfig) -> np.ndarray:
    """Step 1 of the module docstring: the road-level path (N, 2) of ``route`` at most
    ``_DENSE`` m apart, before any noise."""
    dense = resample_max_spacing(np.asarray(route.polyline, dtype=np.float64), _DENSE)
    if cfg.road_centre:
        offset = road_centre_offset(dense, route, m, cfg.road_half_width)
        dense = dense + offset[:, None] * left_normals(dense)
    return resample_max_spacing(simplify(dense, cfg.simplify_tolerance), _DENSE)


def _noisy_route(
    road: np.ndarray, start_dir: np.ndarray, cfg: NavConfig, rng: np.random.Generator
) -> NavigationRoute:
    """Steps 2 and 3 on the road-level path ``road`` (N, 2); the shift moves it along ``start_dir``."""
    path, error = road, np.zeros(3)
    if cfg.noise:
        bias, shift = rng.normal(0.0, cfg.lateral_std), rng.normal(0.0, cfg.longitudinal_std)
        jitter = smooth_noise(len(path), _DENSE, cfg.jitter_std, cfg.jitter_corr_length, rng)
        path = path + (bias + jitter)[:, None] * left_normals(path) + shift * start_dir / np.hypot(*start_dir)
        error = np.array([bias, shift, np.sqrt(np.mean(jitter**2))])
    points = resample_spacing(path, cfg.spacing)
    if len(points) < 2:
        raise ValueError(f"the navigation route is shorter than its spacing {cfg.spacing} m")
    return NavigationRoute(points=points, error=error, spacing=cfg.spacing, road=road, start_dir=start_dir)


def build_navigation_route(
    route: Route, m: MapData, cfg: NavConfig, rng: np.random.Generator
) -> NavigationRoute:
    """The per-drive navigation route (see the module docstring); ``rng`` draws the noise."""
    poly = np.asarray(route.polyline, dtype=np.float64)
    if len(poly) < 2 or arc_length(poly)[-1] < cfg.spacing:
        raise ValueError(f"the route must be at least {cfg.spacing} m long with >= 2 points")
    road = road_level_path(route, m, cfg)
    return _noisy_route(road, interpolate_at(road, [_HEADING_RUN])[0] - road[0], cfg, rng)


def reroute(
    nav: NavigationRoute, splice: int, suffix: np.ndarray, cfg: NavConfig, rng: np.random.Generator
) -> NavigationRoute:
    """The navigation route of the road-level path ``nav.road[: splice + 1]`` continued by
    ``suffix`` (K, 2) (a road-level path, :func:`road_level_path`, from just past the splice
    point), noised as ``nav``: ``rng`` must be in the state of the generator that drew
    ``nav``'s noise (made from the same seed), so the bias, the shift (along ``nav.start_dir``)
    and the jitter of the shared points are the same. Its points at arc lengths up to that of
    ``nav.road[splice - 1]`` are then those of ``nav`` (the normal at the splice point itself
    depends on the next point)."""
    if not 0 < splice < len(nav.road):
        raise ValueError(f"splice must index an interior road point of 1..{len(nav.road) - 1}, got {splice}")
    road = np.concatenate([nav.road[: splice + 1], np.asarray(suffix, dtype=np.float64).reshape(-1, 2)])
    return _noisy_route(road, nav.start_dir, cfg, rng)


def nav_path(
    nav: NavigationRoute,
    origin: np.ndarray,
    yaw: float,
    num_points: int,
    start: int = 0,
    window: int | None = None,
) -> tuple[np.ndarray, int]:
    """P_navi (num_points + 1, 2) in the ego frame of pose (origin, yaw), and the index of its
    start point: the route point nearest ``origin`` among indices [start, start + window]
    (whole route from ``start`` when ``window`` is None) where the route runs within 90 deg of
    ``yaw`` (any of them if it runs that way at none)."""
    pts = nav.points
    stop = len(pts) if window is None else min(len(pts), start + window + 1)
    direction = np.diff(pts, axis=0)
    direction = np.concatenate([direction, direction[-1:]])[start:stop]  # the last point: its segment's
    along = direction @ np.array([np.cos(yaw), np.sin(yaw)]) > 0
    dist = np.linalg.norm(pts[start:stop] - origin, axis=1)
    k = start + int(np.argmin(np.where(along, dist, np.inf) if along.any() else dist))
    return nav_path_from(nav, k, origin, yaw, num_points), k


def nav_path_from(
    nav: NavigationRoute, k: int, origin: np.ndarray, yaw: float, num_points: int
) -> np.ndarray:
    """P_navi (num_points + 1, 2) float32 in the ego frame of pose (origin, yaw) starting at the
    route point ``k``; past the route end it continues along the last segment."""
    pts = nav.points
    idx = k + np.arange(num_points + 1)
    d = pts[-1] - pts[-2]
    beyond = np.maximum(idx - (len(pts) - 1), 0)[:, None]
    xy = pts[np.minimum(idx, len(pts) - 1)] + beyond * nav.spacing * d / np.linalg.norm(d)
    return to_ego(xy, origin, yaw).astype(np.float32)
