"""Batched polylines (B, N, 2) in torch (meters, ego frame): arc length, points at given arc
lengths (extrapolated past either end), projection of points and left normals.

The torch counterparts of the one-polyline numpy helpers of :mod:`ntt.geometry`, for the
navigation path of a collated batch (the rule-based planners and the test-time navigation
perturbations). Every polyline of a batch has the same number of points N >= 2.
"""

from __future__ import annotations

import torch
from torch import Tensor

_EPS = 1e-12  # squared length (m^2) below which a segment counts as a repeated point


def check_polylines(poly: Tensor, what: str = "nav_path") -> None:
    """ValueError unless ``poly`` is (B, N >= 2, 2)."""
    if poly.dim() != 3 or poly.shape[1] < 2 or poly.shape[2] != 2:
        raise ValueError(f"{what} must be (B, N >= 2, 2), got {tuple(poly.shape)}")


def arc_lengths(poly: Tensor) -> Tensor:
    """Cumulative arc length (B, N) of polylines (B, N, 2); 0 at the first point."""
    seg = (poly[:, 1:] - poly[:, :-1]).norm(dim=-1)
    return torch.cat([torch.zeros_like(seg[:, :1]), seg.cumsum(dim=1)], dim=1)


def points_at(poly: Tensor, s: Tensor) -> Tensor:
    """Points (B, K, 2) at arc lengths ``s`` (B, K) (m) along ``poly`` (B, N, 2), by linear
    interpolation on the segment holding s; s < 0 extrapolates backwards along the first segment,
    s > length forwards along the last one. A repeated point (zero-length segment) holding s
    gives that point (no direction to extrapolate along)."""
    check_polylines(poly)
    cum = arc_lengths(poly)
    # segment i holds s when cum[i] <= s < cum[i + 1]; the first / last segment outside the path
    seg = torch.searchsorted(cum[:, 1:-1].contiguous(), s.contiguous(), right=True)  # (B, K) in 0..N-2
    start = poly.gather(1, seg[..., None].expand(-1, -1, 2))
    delta = poly.gather(1, (seg + 1)[..., None].expand(-1, -1, 2)) - start
    length = cum.gather(1, seg + 1) - cum.gather(1, seg)
    t = torch.where(length > 0, (s - cum.gather(1, seg)) / length.clamp_min(_EPS), 0.0)
    return start + t[..., None] * delta


def project_points(poly: Tensor, points: Tensor, signed: bool = False) -> tuple[Tensor, Tensor]:
    """(distance (B, K), arc length (B, K)) of the nearest point on ``poly`` (B, N, 2) to each of
    ``points`` (B, K, 2) (m). ``signed``: the distance is negative where the point lies right of
    the nearest segment's direction (its cross product with the segment < 0), positive left."""
    check_polylines(poly)
    a, ab = poly[:, None, :-1], (poly[:, 1:] - poly[:, :-1])[:, None]  # (B, 1, N - 1, 2)
    ab2 = (ab**2).sum(-1)
    rel = points[:, :, None] - a  # (B, K, N - 1, 2)
    t = torch.where(ab2 > _EPS, (rel * ab).sum(-1) / ab2.clamp_min(_EPS), 0.0).clamp(0.0, 1.0)
    dist = (rel - t[..., None] * ab).norm(dim=-1)  # (B, K, N - 1)
    best, seg = dist.min(dim=-1, keepdim=True)
    along = arc_lengths(poly)[:, None, :-1] + t * ab2.sqrt()  # (B, K, N - 1)
    if signed:
        cross = ab[..., 0] * rel[..., 1] - ab[..., 1] * rel[..., 0]  # (B, K, N - 1)
        best = torch.where(cross.gather(2, seg) < 0, -best, best)
    return best.squeeze(-1), along.gather(2, seg).squeeze(-1)


def left_normals(poly: Tensor) -> Tensor:
    """Unit left normals (B, N, 2) of polylines (B, N, 2) from central differences (one-sided at
    the ends), as :func:`ntt.sample.navigation.left_normals` (the data's lateral noise); a zero
    difference gives a zero normal."""
    check_polylines(poly)
    d = torch.cat([poly[:, 1:2] - poly[:, :1], poly[:, 2:] - poly[:, :-2], poly[:, -1:] - poly[:, -2:-1]], 1)
    d = d / d.norm(dim=-1, keepdim=True).clamp_min(_EPS)
    return torch.stack([-d[..., 1], d[..., 0]], dim=-1)
