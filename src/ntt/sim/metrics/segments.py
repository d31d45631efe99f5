"""Points against polyline segments, vectorized (meters): the distance of each point to each
segment and where its projection falls."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def polyline_segments(polylines: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The segments of ``polylines`` (each (N_i, 2), N_i >= 2), concatenated.

    Returns a (S, 2) starts, b (S, 2) ends, owner (S,) int index of the polyline of each segment,
    arc0 (S,) arc length of each segment's start along its polyline (m).
    """
    sizes = np.array([len(p) for p in polylines])
    if len(polylines) == 0 or (sizes < 2).any() or any(np.ndim(p) != 2 for p in polylines):
        raise ValueError(
            f"polylines must be a non-empty list of (N, 2) arrays with N >= 2, sizes {sizes.tolist()}"
        )
    points = np.concatenate(polylines).astype(np.float64)
    owner = np.repeat(np.arange(len(polylines)), sizes)
    inner = np.flatnonzero(owner[:-1] == owner[1:])  # a segment joins two points of one polyline
    a, b, owner = points[inner], points[inner + 1], owner[inner]
    length = np.hypot(*(b - a).T)
    cum = np.cumsum(length) - length  # arc length of each start from the very first polyline's start
    first = np.concatenate([[0], np.flatnonzero(owner[1:] != owner[:-1]) + 1])
    arc0 = cum - np.repeat(cum[first], np.diff(np.append(first, len(owner))))
    return a, b, owner, arc0


def project_on_segments(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (N, S) of ``points`` (N, 2) to the segments a -> b (S, 2) and the distance (N, S)
    along each segment from its start to the projection (clamped to the segment)."""
    ab = b - a
    length = np.hypot(ab[:, 0], ab[:, 1])
    ux, uy = (ab / np.maximum(length, 1e-12)[:, None]).T
    rx = points[:, 0:1] - a[:, 0]  # (N, S), reused in place: the offsets, then the residuals
    ry = points[:, 1:2] - a[:, 1]
    along = rx * ux
    along += ry * uy
    np.clip(along, 0.0, length, out=along)
    rx -= along * ux
    ry -= along * uy
    return np.hypot(rx, ry, out=rx), along


def near_points(a: np.ndarray, b: np.ndarray, points: np.ndarray, margin: float) -> np.ndarray:
    """(S,) bool: segments a -> b (S, 2) that may come within ``margin`` of one of ``points``
    (N, 2) (a point within ``margin`` of a segment lies within ``margin`` + half its length of
    its midpoint); a cheap pre-filter before :func:`project_on_segments`."""
    half = 0.5 * np.hypot(*(b - a).T)
    gap, _ = cKDTree(points).query(0.5 * (a + b), distance_upper_bound=margin + half.max() + 1e-9)
    return gap <= margin + half
