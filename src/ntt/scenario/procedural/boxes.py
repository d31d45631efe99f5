"""Oriented boxes (x, y, length, width, yaw; meters, radians) and their overlap test by the
separating axis theorem: two convex boxes are disjoint iff their projections onto one of the
four edge normals are disjoint."""

from __future__ import annotations

import numpy as np


def box_corners(xy: np.ndarray, yaw: np.ndarray, length: np.ndarray, width: np.ndarray) -> np.ndarray:
    """(..., 4, 2) corners (counter-clockwise) of boxes with centres (..., 2)."""
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    lx = np.array([0.5, -0.5, -0.5, 0.5]) * np.asarray(length)[..., None]
    ly = np.array([0.5, 0.5, -0.5, -0.5]) * np.asarray(width)[..., None]
    return np.stack([xy[..., None, 0] + c * lx - s * ly, xy[..., None, 1] + s * lx + c * ly], -1)


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(...) bool: do boxes with corners ``a`` (..., 4, 2) and ``b`` (..., 4, 2) overlap
    (touching counts as overlap)?"""
    a, b = np.broadcast_arrays(a, b)
    axes = np.concatenate(
        [a[..., 1:3, :] - a[..., 0:2, :], b[..., 1:3, :] - b[..., 0:2, :]], -2
    )  # (..., 4, 2)
    pa = np.einsum("...kd,...cd->...kc", axes, a)
    pb = np.einsum("...kd,...cd->...kc", axes, b)
    separated = (pa.max(-1) < pb.min(-1)) | (pb.max(-1) < pa.min(-1))
    return ~separated.any(-1)
