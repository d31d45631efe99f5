"""Target candidates F_t (NTT_METHOD.md section 4, DenseTNT style).

Candidates are dense points along the **decoded** centerlines (predicted map instances whose
centerline probability is >= ``score_threshold``), each segment of their 20 points subdivided so
that neighbours are at most ``spacing`` apart, the same points shifted sideways by
``lateral_offsets`` (along the local normal), and a regular grid ahead of the ego (so the car can
still go forward when perception misses a lane). Points outside ``x_range`` / ``y_range`` are
dropped, near-duplicates (same ``dedup_resolution`` cell) are merged (centerline points win over
offsets, offsets over the grid), and each sample is padded to the batch's largest count N_t with
a validity mask.

Everything here runs under ``torch.no_grad``: no gradient flows through candidate positions (the
target head learns to *score* candidates; the map head is trained by its own loss).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import torch
from torch import Tensor

from ntt.model.planner.base import class_probabilities

CENTERLINE = 3  # map class index (docs/architecture.md)


@dataclass
class CandidateConfig:
    """Where target candidates are placed (meters, ego frame).

    score_threshold: minimum centerline probability of a decoded map instance (0.5).
    centerline_class: map class index of centerlines (3).
    spacing: maximum spacing of candidates along a centerline (1.0 m, DenseTNT).
    lateral_offsets: sideways shifts (+ = left of the driving direction) added around every
        centerline point ((-2, -1, 1, 2) m: DenseTNT's +-2 m at 1 m).
    max_subdivisions: cap on the points per centerline segment (16), bounding memory for
        garbage predictions early in training (spacing then exceeds ``spacing`` only on
        segments longer than 16 * spacing).
    forward_x, forward_y: extent of the forward region grid ((2, 44) m ahead: 3 s at ~15 m/s;
        (-8, 8) m sideways), both ends included.
    forward_spacing: grid spacing of the forward region (2.0 m).
    x_range, y_range: candidates outside are dropped ((-10, 50) and (-20, 20) m).
    dedup_resolution: cell size for merging near-duplicate candidates (0.5 m).
    """

    score_threshold: float = 0.5
    centerline_class: int = CENTERLINE
    spacing: float = 1.0
    lateral_offsets: tuple[float, ...] = (-2.0, -1.0, 1.0, 2.0)
    max_subdivisions: int = 16
    forward_x: tuple[float, float] = (2.0, 44.0)
    forward_y: tuple[float, float] = (-8.0, 8.0)
    forward_spacing: float = 2.0
    x_range: tuple[float, float] = (-10.0, 50.0)
    y_range: tuple[float, float] = (-20.0, 20.0)
    dedup_resolution: float = 0.5

    def __post_init__(self) -> None:
        for name in ("lateral_offsets", "forward_x", "forward_y", "x_range", "y_range"):
            setattr(self, name, tuple(float(v) for v in getattr(self, name)))
        for name in ("spacing", "forward_spacing", "dedup_resolution"):
            if getattr(self, name) <= 0:
                raise ValueError(f"CandidateConfig.{name} must be positive, got {getattr(self, name)}")
        for name in ("forward_x", "forward_y", "x_range", "y_range"):
            lo, hi = getattr(self, name)
            if len(getattr(self, name)) != 2 or hi < lo:
                raise ValueError(f"CandidateConfig.{name} must be (low, high) with low <= high")
        if self.max_subdivisions < 1:
            raise ValueError(f"CandidateConfig.max_subdivisions must be >= 1, got {self.max_subdivisions}")

    @classmethod
    def from_any(cls, cfg: CandidateConfig | Mapping | None) -> CandidateConfig:
        """Accept a config, a (Hydra) mapping of its fields, or None (defaults)."""
        if cfg is None or isinstance(cfg, CandidateConfig):
            return cfg or cls()
        unknown = set(cfg) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"unknown CandidateConfig keys: {sorted(unknown)}")
        return cls(**dict(cfg))


def densify_polylines(points: Tensor, subdivisions: int) -> tuple[Tensor, Tensor]:
    """Subdivide every segment of polylines (..., P, 2) into ``subdivisions`` equal parts.

    Returns points (..., (P - 1) * subdivisions + 1, 2) and the unit direction (same shape) of the
    segment each point lies on (the last point takes the last segment's; a zero-length segment
    gives a zero direction).
    """
    a, b = points[..., :-1, :], points[..., 1:, :]
    t = torch.arange(subdivisions, dtype=points.dtype, device=points.device) / subdivisions
    inner = a[..., :, None, :] + t[:, None] * (b - a)[..., :, None, :]  # (..., P-1, K, 2)
    seg = b - a
    unit = seg / seg.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    unit = torch.where(seg.norm(dim=-1, keepdim=True) > 1e-9, unit, torch.zeros_like(unit))
    dense = torch.cat([inner.flatten(-3, -2), points[..., -1:, :]], dim=-2)
    dirs = torch.cat([unit[..., :, None, :].expand_as(inner).flatten(-3, -2), unit[..., -1:, :]], dim=-2)
    return dense, dirs


def forward_grid(cfg: CandidateConfig, device: torch.device, dtype: torch.dtype) -> Tensor:
    """The forward region grid (G, 2)."""
    xs = _axis(cfg.forward_x, cfg.forward_spacing, device, dtype)
    ys = _axis(cfg.forward_y, cfg.forward_spacing, device, dtype)
    return torch.cartesian_prod(xs, ys)


def _axis(extent: tuple[float, float], step: float, device: torch.device, dtype: torch.dtype) -> Tensor:
    n = int(math.floor((extent[1] - extent[0]) / step + 1e-9)) + 1
    return extent[0] + step * torch.arange(n, device=device, dtype=dtype)


class TargetCandidateSampler:
    """map_logits (B, Q_m, C + 1), map_points (B, Q_m, P, 2) -> candidates (B, N_t, 2) and mask
    (B, N_t) bool (True = valid). Stateless (no parameters); see the module docstring."""

    def __init__(self, cfg: CandidateConfig | Mapping | None = None):
        self.cfg = CandidateConfig.from_any(cfg)

    @torch.no_grad()
    def __call__(self, map_logits: Tensor, map_points: Tensor) -> tuple[Tensor, Tensor]:
        cfg = self.cfg
        B = map_points.shape[0]
        prob = class_probabilities(map_logits.detach())[..., cfg.centerline_class]
        lines = prob >= cfg.score_threshold  # (B, Q_m)
        pts = map_points.detach()
        seg_len = (pts[:, :, 1:] - pts[:, :, :-1]).norm(dim=-1).nan_to_num(0.0).amax(dim=-1)  # (B, Q_m)
        longest = float(seg_len.masked_fill(~lines, 0.0).max()) if lines.numel() else 0.0
        k = min(max(math.ceil(longest / cfg.spacing - 1e-6), 1), cfg.max_subdivisions)
        dense, dirs = densify_polylines(pts, k)  # (B, Q_m, S, 2)
        normal = torch.stack([-dirs[..., 1], dirs[..., 0]], dim=-1)  # left of the driving direction
        offsets = torch.tensor((0.0, *cfg.lateral_offsets), dtype=pts.dtype, device=pts.device)
        lane_pts = dense[:, :, None] + offsets[:, None, None] * normal[:, :, None]  # (B, Q_m, O, S, 2)
        lane_valid = lines[:, :, None, None].expand(lane_pts.shape[:-1])
        # offsets-major order so that on-line points come first and win the de-duplication
        lane_pts, lane_valid = (
            lane_pts.transpose(1, 2).flatten(1, 3),
            lane_valid.transpose(1, 2).flatten(1, 3),
        )
        grid = forward_grid(cfg, pts.device, pts.dtype)[None].expand(B, -1, -1)
        cand = torch.cat([lane_pts, grid], dim=1)
        valid = torch.cat([lane_valid, torch.ones(grid.shape[:2], dtype=torch.bool, device=pts.device)], 1)
        return self._dedup_and_pad(cand, valid & self._in_range(cand))

    def _in_range(self, p: Tensor) -> Tensor:
        (x0, x1), (y0, y1) = self.cfg.x_range, self.cfg.y_range
        return (p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0) & (p[..., 1] <= y1)

    def _dedup_and_pad(self, cand: Tensor, valid: Tensor) -> tuple[Tensor, Tensor]:
        """Keep the first candidate of every (sample, cell); pad samples to the largest count."""
        cfg, B, N = self.cfg, cand.shape[0], cand.shape[1]
        res = cfg.dedup_resolution
        nx = int(math.ceil((cfg.x_range[1] - cfg.x_range[0]) / res)) + 1
        ny = int(math.ceil((cfg.y_range[1] - cfg.y_range[0]) / res)) + 1
        ix = ((cand[..., 0] - cfg.x_range[0]) / res).floor().long()
        iy = ((cand[..., 1] - cfg.y_range[0]) / res).floor().long()
        b = torch.arange(B, device=cand.device)[:, None].expand(B, N)
        key = ((b * nx + ix) * ny + iy)[valid]
        order = torch.arange(B * N, device=cand.device).view(B, N)[valid]
        uniq, inverse = torch.unique(key, return_inverse=True)
        first = torch.full_like(uniq, B * N).scatter_reduce(0, inverse, order, reduce="amin")
        sample = uniq // (nx * ny)
        counts = torch.bincount(sample, minlength=B)
        n_t = max(int(counts.max()) if len(uniq) else 0, 1)
        rank = torch.arange(len(uniq), device=cand.device) - (counts.cumsum(0) - counts)[sample]
        out = cand.new_zeros(B, n_t, 2)
        mask = torch.zeros(B, n_t, dtype=torch.bool, device=cand.device)
        out[sample, rank] = cand.reshape(B * N, 2)[first]
        mask[sample, rank] = True
        return out, mask


def nearest_candidate(candidates: Tensor, mask: Tensor, point: Tensor) -> Tensor:
    """Index (B,) long of the valid candidate (B, N_t, 2) nearest to ``point`` (B, 2)."""
    d2 = ((candidates - point[:, None]) ** 2).sum(-1)
    return d2.masked_fill(~mask, float("inf")).argmin(dim=-1)
