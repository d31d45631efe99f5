"""Logged paths of the reactive vehicles: each vehicle's logged box centres, arc-length
parameterized on a uniform grid and extended straight past the last one.

A vehicle's path is the polyline of its centres at its valid steps (repeated centres, a vehicle
standing, merged), its logged progress the arc length of its centre at each step (interpolated
in time over the invalid steps inside its span), and past the last centre the path continues
along the last segment's heading. Global frame, meters, m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.scenario.schema import Tracks

SAME_POINT = 1e-6  # consecutive centres closer than this (m) are one path vertex


@dataclass
class LoggedPaths:
    """V logged paths on a grid of ``spacing``.

    agent     (V,) the vehicles' indices in the log's tracks
    grid      (V, N, 2) path points at arc lengths k x spacing (m, global)
    tangent   (V, N, 2) unit tangents at the grid points
    progress  (V, T) logged progress (m; arbitrary outside [first, last])
    speed     (V, T) logged speed (m/s; arbitrary outside [first, last])
    top_speed (V,) the highest logged speed (m/s)
    first, last (V,) the first and last valid step
    """

    agent: np.ndarray
    grid: np.ndarray
    tangent: np.ndarray
    progress: np.ndarray
    speed: np.ndarray
    top_speed: np.ndarray
    first: np.ndarray
    last: np.ndarray
    spacing: float

    @property
    def end(self) -> float:
        """The arc length (m) of the grid's last point, the same for every path."""
        return (self.grid.shape[1] - 1) * self.spacing

    def at(self, rows: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points (..., 2) and unit tangents (..., 2) of paths ``rows`` at arc lengths ``s``
        (both (...); ``s`` clamped to [0, end])."""
        f = np.clip(s, 0.0, self.end) / self.spacing
        k = np.minimum(f.astype(np.int64), self.grid.shape[1] - 2)
        w = (f - k)[..., None]
        xy = self.grid[rows, k] * (1.0 - w) + self.grid[rows, k + 1] * w
        tan = self.tangent[rows, k] * (1.0 - w) + self.tangent[rows, k + 1] * w
        return xy, tan / np.maximum(np.linalg.norm(tan, axis=-1, keepdims=True), 1e-12)


def has_path(tracks: Tracks, a: int) -> bool:
    """Whether agent ``a``'s valid centres span two distinct path vertices."""
    xy = tracks.xy[a, tracks.valid[a]]
    return len(xy) > 1 and bool((np.linalg.norm(xy[1:] - xy[:-1], axis=1) > SAME_POINT).any())


def logged_paths(tracks: Tracks, agents: np.ndarray, extension: float, spacing: float) -> LoggedPaths:
    """The logged paths of ``agents`` (each with :func:`has_path`), extended ``extension`` m
    straight past their last centre."""
    n_t = tracks.xy.shape[1]
    steps = np.arange(n_t)
    speed_all = np.linalg.norm(tracks.vel, axis=-1)
    polys, cums = [], []
    progress, speed = np.zeros((len(agents), n_t)), np.zeros((len(agents), n_t))
    first, last = np.zeros(len(agents), np.int64), np.zeros(len(agents), np.int64)
    for r, a in enumerate(agents.tolist()):
        valid = np.flatnonzero(tracks.valid[a])
        xy = tracks.xy[a, valid]
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
        progress[r] = np.interp(steps, valid, cum)
        speed[r] = np.interp(steps, valid, speed_all[a, valid])
        first[r], last[r] = valid[0], valid[-1]
        keep = np.concatenate([[True], np.diff(cum) > SAME_POINT])
        polys.append(xy[keep])
        cums.append(cum[keep])
    n = int(np.ceil((max((c[-1] for c in cums), default=0.0) + extension) / spacing)) + 1
    s = np.arange(n) * spacing
    grid = np.zeros((len(agents), n, 2))
    for r, (poly, cum) in enumerate(zip(polys, cums, strict=True)):
        heading = (poly[-1] - poly[-2]) / (cum[-1] - cum[-2])
        inside = np.stack([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])], -1)
        beyond = poly[-1] + np.maximum(s - cum[-1], 0.0)[:, None] * heading
        grid[r] = np.where((s <= cum[-1])[:, None], inside, beyond)
    # tangents: the central difference of the grid, one-sided at its ends
    d = np.concatenate(
        [grid[:, 1:2] - grid[:, :1], grid[:, 2:] - grid[:, :-2], grid[:, -1:] - grid[:, -2:-1]], 1
    )
    tangent = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    top = np.array([speed_all[a, tracks.valid[a]].max() for a in agents.tolist()], dtype=np.float64)
    return LoggedPaths(agents, grid, tangent, progress, speed, top, first, last, spacing)
