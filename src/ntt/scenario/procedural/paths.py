"""Agent paths: each moving agent drives (or walks) along one fixed polyline, so its state is
its arc length ``s`` (m) and speed ``v`` (m/s) along it.

:class:`PathSet` stores V paths on a uniform arc-length grid (spacing ``ds``; global frame,
meters) with smoothed headings and curvature; :class:`LaneEntries` says which lane a path runs
on where: entry k of path i is lane ``lane[i, k]``, lane arc length q sits at path arc length
``off[i, k] + q``, and the path uses that lane on the window ``[start[i, k], end[i, k]]``
(windows of consecutive lanes touch; during a lane change the two lanes' windows overlap).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.geometry import arc_length

GRID_SPACING = 1.0  # m
HEADING_SMOOTHING = 5  # moving-average window of headings (grid points)


@dataclass
class PathSet:
    """xy (V, N, 2), heading (V, N) rad, curvature (V, N) 1/m on the grid s = k * ds; length (V,) m.
    Beyond a path's length the grid repeats its last point."""

    xy: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    length: np.ndarray
    ds: float = GRID_SPACING

    def sample(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pose at arc lengths ``s`` (..., V): xy (..., V, 2) and heading (..., V)."""
        n = self.xy.shape[1]
        u = np.clip(s / self.ds, 0.0, n - 1.0)
        k = np.minimum(u.astype(np.int64), n - 2)
        f = (u - k)[..., None]
        v = np.arange(self.xy.shape[0])
        xy = self.xy[v, k] * (1 - f) + self.xy[v, k + 1] * f
        c = np.cos(self.heading)
        sn = np.sin(self.heading)
        f = f[..., 0]
        yaw = np.arctan2(sn[v, k] * (1 - f) + sn[v, k + 1] * f, c[v, k] * (1 - f) + c[v, k + 1] * f)
        return xy, yaw

    def lookup(self, grid: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Value of a per-grid-point array (V, N) at arc lengths ``s`` (V,) (nearest below)."""
        k = np.clip((s / self.ds).astype(np.int64), 0, grid.shape[1] - 1)
        return grid[np.arange(len(s)), k]


def make_paths(polylines: list[np.ndarray], ds: float = GRID_SPACING) -> PathSet:
    """Resample polylines (each (n_i, 2), n_i >= 2) onto one uniform grid."""
    cums = [arc_length(p) for p in polylines]
    lengths = np.array([cum[-1] for cum in cums])
    n = int(np.floor(lengths.max() / ds)) + 2
    grid = np.arange(n) * ds
    xy = np.empty((len(polylines), n, 2))
    for i, (p, cum) in enumerate(zip(polylines, cums, strict=True)):
        xy[i, :, 0] = np.interp(grid, cum, p[:, 0])
        xy[i, :, 1] = np.interp(grid, cum, p[:, 1])
    d = np.diff(xy, axis=1)
    moving = np.linalg.norm(d, axis=2) > 1e-9
    # beyond its end a path keeps its last heading: forward-fill the last moving segment
    last = np.where(moving, np.arange(n - 1), 0)
    last = np.maximum.accumulate(last, axis=1)
    d = d[np.arange(len(polylines))[:, None], last]
    h = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=1)
    h = np.concatenate([h, h[:, -1:]], 1)
    w = HEADING_SMOOTHING
    padded = np.concatenate([np.repeat(h[:, :1], w // 2, 1), h, np.repeat(h[:, -1:], w // 2, 1)], 1)
    c = np.cumsum(np.concatenate([np.zeros((len(h), 1)), padded], 1), axis=1)
    smooth = (c[:, w:] - c[:, :-w]) / w
    curvature = np.gradient(smooth, ds, axis=1)
    return PathSet(xy, smooth, curvature, lengths, ds)


def speed_envelope(paths: PathSet, v_des: np.ndarray, lat_accel: float, decel: float) -> np.ndarray:
    """(V, N) highest speed at each grid point such that the agent keeps ``|v^2 kappa| <=
    lat_accel`` at every later point while braking at most ``decel`` and never exceeds its
    desired speed v_des, (V,) or per grid point (V, N):
    v_env(s)^2 = min_{s' >= s} v_lim(s')^2 + 2 decel (s' - s)."""
    kappa = np.abs(paths.curvature)
    v_des = np.asarray(v_des, dtype=np.float64)
    v_des = v_des[:, None] if v_des.ndim == 1 else v_des
    v_lim2 = np.minimum(v_des**2, lat_accel / np.maximum(kappa, 1e-9))
    s = np.arange(kappa.shape[1]) * paths.ds
    w = v_lim2 + 2 * decel * s
    m = np.minimum.accumulate(w[:, ::-1], axis=1)[:, ::-1]
    return np.sqrt(np.maximum(m - 2 * decel * s, 0.0))


@dataclass
class LaneEntries:
    """(V, K) lane ids (-1 pad), offsets and windows (pad: +inf), see the module docstring."""

    lane: np.ndarray
    off: np.ndarray
    start: np.ndarray
    end: np.ndarray


def stack_entries(rows: list[list[tuple[int, float, float, float]]]) -> LaneEntries:
    """One row per path of (lane, off, start, end) tuples in driving order."""
    k = max(len(r) for r in rows)
    lane = -np.ones((len(rows), k), dtype=np.int64)
    off = np.zeros((len(rows), k))
    start = np.full((len(rows), k), np.inf)
    end = np.full((len(rows), k), np.inf)
    for i, r in enumerate(rows):
        arr = np.asarray(r, dtype=np.float64)
        lane[i, : len(r)] = arr[:, 0].astype(np.int64)
        off[i, : len(r)], start[i, : len(r)], end[i, : len(r)] = arr[:, 1], arr[:, 2], arr[:, 3]
    return LaneEntries(lane, off, start, end)


def lane_values(paths: PathSet, entries: LaneEntries, values: np.ndarray) -> np.ndarray:
    """(V, N) a per-lane value (L,) on each path's grid: at each grid point the smallest value
    of the lanes whose windows hold it (two during a lane change); past the last window, the
    last lane's value."""
    n = paths.xy.shape[1]
    out = np.full((len(entries.lane), n), np.inf)
    for i, (lanes, start, end) in enumerate(zip(entries.lane, entries.start, entries.end, strict=True)):
        valid = lanes >= 0
        a = np.ceil(start[valid] / paths.ds).astype(np.int64)
        b = np.minimum(np.ceil(end[valid] / paths.ds), n).astype(np.int64)
        row = out[i]
        for k0, k1, v in zip(a.tolist(), b.tolist(), values[lanes[valid]].tolist(), strict=True):
            np.minimum(row[k0:k1], v, out=row[k0:k1])
        row[row == np.inf] = values[lanes[valid][-1]]
    return out


def chain_lanes(lanes: list[int], lane_length: np.ndarray) -> list[tuple[int, float, float, float]]:
    """Entries of a path that runs along ``lanes`` end to end, starting at the first lane's start."""
    ends = np.cumsum(lane_length[lanes])
    starts = ends - lane_length[lanes]
    return [(lane, float(a), float(a), float(b)) for lane, a, b in zip(lanes, starts, ends, strict=True)]
