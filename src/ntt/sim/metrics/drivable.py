"""Drivable-area compliance (nuPlan ``drivable_area_compliance.py``, threshold from
``drivable_area_compliance_statistics.yaml``).

A corner of the ego box is **on the drivable area** when it lies inside one of the polygons of
``MapData.drivable`` (their union is the drivable area) or within ``drivable_tolerance_m`` of
one. nuPlan flags a corner outside every lane, lane connector and drivable-area polygon and fails
the drive once such a corner is at least the tolerance away from the drivable area (or from the
ego's lane); here the drivable polygons alone decide (the procedural towns' polygons cover their
lanes and junctions)."""

from __future__ import annotations

import numpy as np

from ntt.sim.metrics.segments import project_on_segments


def _closed(poly: np.ndarray) -> np.ndarray:
    poly = np.asarray(poly, dtype=np.float64)
    if poly.ndim != 2 or len(poly) < 3:
        raise ValueError(f"a drivable polygon must be (N, 2) with N >= 3, got shape {poly.shape}")
    return poly if np.array_equal(poly[0], poly[-1]) else np.vstack([poly, poly[:1]])


def on_drivable(points: np.ndarray, polygons: list[np.ndarray], tolerance: float) -> np.ndarray:
    """(N,) bool: is each of ``points`` (N, 2) inside a polygon of ``polygons`` (each (M, 2), in
    any winding, closed or not) or less than ``tolerance`` m from one?

    Inside: the even-odd rule (a ray towards +x crosses the polygon's edges an odd number of
    times), per polygon; near: the point-to-segment distance to its edges."""
    lo, hi = points.min(0) - tolerance, points.max(0) + tolerance
    rings = [r for r in map(_closed, polygons) if (r.max(0) >= lo).all() and (r.min(0) <= hi).all()]
    if len(rings) == 0:
        return np.zeros(len(points), dtype=bool)
    a = np.concatenate([r[:-1] for r in rings])
    b = np.concatenate([r[1:] for r in rings])
    starts = np.cumsum([0] + [len(r) - 1 for r in rings[:-1]])
    dist, _ = project_on_segments(points, a, b)
    near = (dist < tolerance).any(axis=1)
    px, py = points[:, 0:1], points[:, 1:2]
    straddles = (a[:, 1] > py) != (b[:, 1] > py)  # (N, S): the edge spans the point's y
    dy = np.where(b[:, 1] == a[:, 1], 1.0, b[:, 1] - a[:, 1])
    x_cross = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / dy
    crossings = np.add.reduceat(
        (straddles & (x_cross > px)).astype(np.int64), starts, axis=1
    )  # (N, polygons)
    return near | (crossings % 2 == 1).any(axis=1)


def corners_on_drivable(corners: np.ndarray, polygons: list[np.ndarray], tolerance: float) -> np.ndarray:
    """(T,) bool: all four corners of each ego box (``corners`` (T, 4, 2)) on the drivable area."""
    on = on_drivable(corners.reshape(-1, 2), polygons, tolerance)
    return on.reshape(corners.shape[:-1]).all(axis=1)


def drivable_area_compliance(all_on: np.ndarray) -> float:
    """1.0 when every corner at every step is on the drivable area (``all_on`` (T,) from
    :func:`corners_on_drivable`), else 0.0 (nuPlan's boolean score)."""
    return float(all_on.all())


def offroad_share(all_on: np.ndarray) -> float:
    """Share of the steps with a corner off the drivable area beyond the tolerance."""
    return float(1.0 - all_on.mean())
