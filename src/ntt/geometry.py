"""Polyline geometry shared by every data source and the sample builder (meters)."""

from __future__ import annotations

import numpy as np


def arc_length(poly: np.ndarray) -> np.ndarray:
    """Cumulative arc length (N,) of a polyline (N, 2); starts at 0."""
    d = np.diff(poly, axis=0)
    return np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])


def _at(poly: np.ndarray, cum: np.ndarray, s: np.ndarray) -> np.ndarray:
    """interpolate_at with the cumulative arc length ``cum`` of ``poly`` already known."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, cum[-1])
    return np.stack([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])], axis=-1)


def unit_vectors(v: np.ndarray) -> np.ndarray:
    """Vectors (..., 2) scaled to length 1 (zero vectors stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-12)


def interpolate_at(poly: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points (len(s), 2) at arc lengths ``s`` along ``poly``; s is clamped to [0, length]."""
    return _at(poly, arc_length(poly), s)


def resample_spacing(poly: np.ndarray, spacing: float) -> np.ndarray:
    """Resample at a fixed spacing from the first point; the last point is kept only where it
    falls on the grid, so that consecutive points are exactly ``spacing`` apart along the arc."""
    cum = arc_length(poly)
    n = int(np.floor(cum[-1] / spacing + 1e-9)) + 1
    return _at(poly, cum, np.arange(n) * spacing)


def resample_count(poly: np.ndarray, n: int) -> np.ndarray:
    """Resample to ``n`` points evenly spaced along the arc, first and last kept."""
    cum = arc_length(poly)
    return _at(poly, cum, np.linspace(0.0, cum[-1], n))


def headings(poly: np.ndarray) -> np.ndarray:
    """Heading (N,) of a polyline at each vertex (forward difference, last repeats)."""
    d = np.diff(poly, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    return np.concatenate([h, h[-1:]]) if len(h) else np.zeros(len(poly))


def distinct_points(poly: np.ndarray) -> np.ndarray:
    """A polyline (N, 2) without its consecutive repeated points (closer than 1e-6 m)."""
    return poly[np.concatenate([[True], np.linalg.norm(np.diff(poly, axis=0), axis=1) > 1e-6])]


def open_ring(poly: np.ndarray) -> np.ndarray:
    """A polygon ring (N, 2) without its closing point (the first one repeated at the end)."""
    return poly[:-1] if len(poly) > 1 and np.allclose(poly[0], poly[-1]) else poly


def point_to_polyline(p: np.ndarray, poly: np.ndarray) -> tuple[float, float]:
    """(distance, arc length of the projection) of point ``p`` (2,) onto ``poly`` (N, 2)."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    ab2 = np.maximum((ab**2).sum(1), 1e-12)
    t = np.clip(((p - a) * ab).sum(1) / ab2, 0.0, 1.0)
    proj = a + t[:, None] * ab
    d = np.linalg.norm(proj - p, axis=1)
    k = int(np.argmin(d))
    cum = arc_length(poly)
    return float(d[k]), float(cum[k] + t[k] * np.sqrt(ab2[k]))


def resample_max_spacing(poly: np.ndarray, max_spacing: float) -> np.ndarray:
    """Resample evenly along the arc with consecutive points at most ``max_spacing`` apart,
    first and last kept (a polyline of zero length gives its two end points)."""
    if max_spacing <= 0:
        raise ValueError(f"max_spacing must be > 0, got {max_spacing}")
    n = int(np.ceil(arc_length(poly)[-1] / max_spacing - 1e-9)) + 1
    return resample_count(poly, max(n, 2))


def simplify(poly: np.ndarray, tolerance: float) -> np.ndarray:
    """Douglas-Peucker simplification of ``poly`` (N, 2): the kept vertices (first and last
    always) such that every dropped vertex lies within ``tolerance`` m of the simplified line."""
    keep = np.zeros(len(poly), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(poly) - 1)]
    while stack:
        a, b = stack.pop()
        if b <= a + 1:
            continue
        chord, rel = poly[b] - poly[a], poly[a + 1 : b] - poly[a]
        norm = np.hypot(*chord)
        if norm > 1e-12:
            d = np.abs(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]) / norm
        else:
            d = np.hypot(rel[:, 0], rel[:, 1])
        k = int(np.argmax(d))
        if d[k] > tolerance:
            keep[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return poly[keep]
