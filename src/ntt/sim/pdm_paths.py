"""PDM-Closed's paths: the route's lane-level centerline ahead of the ego and its lateral offsets.

Follows tuplan_garage's ``AbstractPDMPlanner._get_discrete_centerline`` (the baselines of the
route's lanes, concatenated in driving order) and ``parallel_discrete_path`` (a copy shifted along
the left normal), with four differences:

- the lanes are the route's own (``Route.lanes``, already lane-level), not the result of a Dijkstra
  search over the route's roadblocks (the procedural route is lane-level: no search is needed);
- the route's lane changes (a lane followed by a neighbour, not a successor) are blended into the
  path as the procedural expert's are (:func:`lane_sequence_path`); tuplan_garage's search follows
  successors only and never changes lanes;
- the centerline is extended straight past the route's end, so that a path never ends inside the
  proposal horizon (tuplan_garage's path ends with the route, which its IDM then treats as a
  standing leader);
- each re-plan cuts a window of the centerline from the ego's projection onto it on, resampled at
  a fixed spacing, so that every path of every route has the same number of points; the projection
  searches near the previous re-plan's (see :class:`RouteCenterline`).

Meters, global frame; arc lengths ("stations") in m along a path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ntt.geometry import arc_length, interpolate_at, point_to_polyline, unit_vectors
from ntt.scenario.schema import MapData, Route

SAME_POINT_M = 1e-6  # consecutive centerline points closer than this are one (a lane joint)


@dataclass
class RouteCenterline:
    """One route's centerline, xy (N, 2) m and cum (N,) its arc length, extended straight past the
    route's end; ``station`` is the ego's last projection onto it (m, None before the first)."""

    xy: np.ndarray
    cum: np.ndarray
    station: float | None = None

    @classmethod
    def from_route(
        cls, m: MapData, route: Route, start: np.ndarray, change_length: float, extension: float
    ) -> RouteCenterline:
        """The centerline of ``route``'s lanes (its polyline where it has none) for an ego starting
        at ``start`` (2,), ``extension`` m longer than the route (see :func:`lane_sequence_path`)."""
        if route.lanes:
            xy = lane_sequence_path(m, list(route.lanes), start, change_length)
        else:
            xy = np.asarray(route.polyline, dtype=np.float64)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(xy, axis=0), axis=1) > SAME_POINT_M])
        xy = xy[keep]
        if len(xy) < 2:
            raise ValueError(f"the route's centerline needs two distinct points, got {len(xy)}")
        heading = unit_vectors(xy[-1] - xy[-2])
        xy = np.vstack([xy, xy[-1] + extension * heading])
        return cls(xy, arc_length(xy))

    def project(self, point: np.ndarray, behind: float, ahead: float) -> float:
        """The station of ``point`` (2,): its nearest point on the centerline, searched within
        ``behind`` m behind and ``ahead`` m ahead of the last projection (anywhere the first
        time, or when nothing lies in that window); remembered for the next call."""
        a, b = self.xy[:-1], self.xy[1:]
        seg = b - a
        length = np.linalg.norm(seg, axis=1)
        t = np.clip(((point - a) * seg).sum(1) / np.maximum(length**2, 1e-12), 0.0, 1.0)
        dist = np.linalg.norm(a + t[:, None] * seg - point, axis=1)
        station = self.cum[:-1] + t * length
        if self.station is not None:
            window = (station >= self.station - behind) & (station <= self.station + ahead)
            if window.any():
                dist = np.where(window, dist, np.inf)
        self.station = float(station[int(np.argmin(dist))])
        return self.station

    def window(self, start: float, num: int, spacing: float) -> np.ndarray:
        """(num, 2) points ``spacing`` m apart from station ``start`` on (clamped to the end)."""
        return interpolate_at(self.xy, start + spacing * np.arange(num))


def lane_sequence_path(m: MapData, lanes: list[int], start: np.ndarray, change_length: float) -> np.ndarray:
    """(N, 2) the path along ``lanes`` in driving order for an ego starting at ``start`` (2,).

    A lane followed by one of its successors is driven to its end; a lane followed by another lane
    (a lane change to a neighbour, as the procedural routes hold) blends into it as the expert's
    path does, with the quintic smoothstep ``10u^3 - 15u^4 + 6u^5`` over ``change_length`` m (cut
    to what is left of the lane), the two lanes' stations matched by their length ratio. Where the
    expert changes lanes at a random place, this one changes at once: from the lane's entry, or on
    the first lane from the ego's start, as far across as the ego is there (a route may start in the
    middle of a lane change), over the rest of ``change_length``."""
    pieces, enter = [], 0.0
    for k, lane in enumerate(lanes):
        poly = np.asarray(m.lanes[lane], dtype=np.float64)
        cum = arc_length(poly)
        if k + 1 == len(lanes) or lanes[k + 1] in m.lane_successors[lane]:
            pieces.append(interpolate_at(poly, np.append(enter, cum[cum > enter])))
            enter = 0.0
            continue
        target = np.asarray(m.lanes[lanes[k + 1]], dtype=np.float64)
        ratio = arc_length(target)[-1] / max(cum[-1], SAME_POINT_M)
        begin, done = enter, 0.0
        if k == 0:  # from the ego's start, and as far across as it is there
            begin = max(enter, point_to_polyline(start, poly)[1])
            a0, b0 = (
                interpolate_at(poly, np.array([begin]))[0],
                interpolate_at(target, np.array([begin * ratio]))[0],
            )
            done = float(
                np.clip((start - a0) @ (b0 - a0) / max(float((b0 - a0) @ (b0 - a0)), SAME_POINT_M), 0, 1)
            )
        span = max(min(change_length * (1.0 - done), cum[-1] - begin), SAME_POINT_M)
        u = np.linspace(0.0, 1.0, int(span) + 2)
        a, b = interpolate_at(poly, begin + u * span), interpolate_at(target, (begin + u * span) * ratio)
        weight = done + (1.0 - done) * (10 * u**3 - 15 * u**4 + 6 * u**5)
        inside = (cum > enter) & (cum < begin)
        pieces += [
            interpolate_at(poly, np.concatenate([[enter], cum[inside]])),
            a + weight[:, None] * (b - a),
        ]
        enter = (begin + span) * ratio
    return np.concatenate(pieces)


def offset_paths(center: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paths (K, M, 2) of ``center`` (M, 2) shifted by ``offsets`` (K,) m along its left
    normal (central-difference tangents) and their arc lengths (K, M)."""
    tangent = unit_vectors(np.gradient(center, axis=0))
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], -1)
    paths = center[None] + offsets[:, None, None] * normal[None]
    step = np.linalg.norm(np.diff(paths, axis=1), axis=-1)
    return paths, np.pad(np.cumsum(step, axis=1), ((0, 0), (1, 0)))


def along_paths(paths: np.ndarray, cum: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (K, ..., 2) and headings (K, ...) rad at stations ``s`` (K, ...) m of ``paths``
    (K, M, 2) with arc lengths ``cum`` (K, M); clamped to the paths' ends."""
    tangent = unit_vectors(np.gradient(paths, axis=1))
    xy = np.empty((*s.shape, 2))
    heading = np.empty(s.shape)
    for k in range(len(paths)):
        u = np.interp(s[k], cum[k], np.arange(cum.shape[1]))
        i = np.minimum(u.astype(np.int64), cum.shape[1] - 2)
        w = (u - i)[..., None]
        xy[k] = (1 - w) * paths[k, i] + w * paths[k, i + 1]
        tan = (1 - w) * tangent[k, i] + w * tangent[k, i + 1]
        heading[k] = np.arctan2(tan[..., 1], tan[..., 0])
    return xy, heading


@dataclass
class Frenet:
    """Points against a polyline: station s (N,) m (extrapolated before its start and past its
    end), lateral offset d (N,) m (left positive) and the polyline's unit tangent (N, 2) there."""

    s: np.ndarray
    d: np.ndarray
    tangent: np.ndarray


def frenet(points: np.ndarray, line: np.ndarray, cum: np.ndarray) -> Frenet:
    """``points`` (N, 2) against ``line`` (M >= 2, 2) with arc lengths ``cum`` (M,): the better of
    the two segments beside the nearest vertex."""
    m = len(line)
    _, j = cKDTree(line).query(points)
    seg = np.stack([np.clip(j - 1, 0, m - 2), np.clip(j, 0, m - 2)], -1)  # (N, 2)
    a = line[seg]
    u = unit_vectors(line[seg + 1] - a)
    rel = points[:, None] - a
    along = (rel * u).sum(-1)
    lo = np.where(seg == 0, -np.inf, 0.0)
    hi = np.where(seg == m - 2, np.inf, cum[seg + 1] - cum[seg])
    t = np.clip(along, lo, hi)
    dist = np.linalg.norm(rel - t[..., None] * u, axis=-1)
    pick = np.argmin(dist, axis=1)[:, None]
    cross = u[..., 0] * rel[..., 1] - u[..., 1] * rel[..., 0]
    s, d = (np.take_along_axis(x, pick, axis=1)[:, 0] for x in (cum[seg] + t, cross))
    return Frenet(s=s, d=d, tangent=np.take_along_axis(u, pick[..., None], axis=1)[:, 0])
