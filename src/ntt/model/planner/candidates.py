"""Target candidates F_t (NTT_METHOD.md section 4, DenseTNT style).

Candidates are dense points along the **decoded** centerlines (predicted map instances whose
centerline probability is >= ``score_threshold``), each segment of their 20 points subdivided so
that neighbours are at most ``spacing`` apart (per segment: a sample's candidates never depend on
the rest of the batch), the same points shifted sideways by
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

    The defaults are the CPU default (``conf/model/planner/candidates/cpu.yaml``): DenseTNT's
    layout at a coarser step, ~4x fewer candidates and so ~4x less target-head work.
    ``conf/model/planner/candidates/dense.yaml`` is the paper-like dense setting (DenseTNT's
    values, given in brackets below).

    score_threshold: minimum centerline probability of a decoded map instance (0.5).
    centerline_class: map class index of centerlines (3).
    spacing: maximum spacing of candidates along a centerline (2.0 m; [1.0]).
    lateral_offsets: sideways shifts (+ = left of the driving direction) added around every
        centerline point ((-1.5, 1.5) m; [(-2, -1, 1, 2)]: DenseTNT's +-2 m at 1 m).
    max_subdivisions: cap on the points per centerline segment (16), bounding memory for
        garbage predictions early in training (spacing then exceeds ``spacing`` only on
        segments longer than 16 * spacing).
    forward_x, forward_y: extent of the forward region grid ((4, 44) m ahead: 3 s at ~15 m/s,
        [(2, 44)]; (-8, 8) m sideways), both ends included.
    forward_spacing: grid spacing of the forward region (4.0 m; [2.0]).
    x_range, y_range: candidates outside are dropped ((-10, 50) and (-20, 20) m).
    dedup_resolution: cell size for merging near-duplicate candidates (1.0 m; [0.5]).
    """

    score_threshold: float = 0.5
    centerline_class: int = CENTERLINE
    spacing: float = 2.0
    lateral_offsets: tuple[float, ...] = (-1.5, 1.5)
    max_subdivisions: int = 16
    forward_x: tuple[float, float] = (4.0, 44.0)
    forward_y: tuple[float, float] = (-8.0, 8.0)
    forward_spacing: float = 4.0
    x_range: tuple[float, float] = (-10.0, 50.0)
    y_range: tuple[float, float] = (-20.0, 20.0)
    dedup_resolution: float = 1.0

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


def densify_polylines(points: Tensor, spacing: float, max_subdivisions: int) -> tuple[Tensor, Tensor, Tensor]:
    """Cut every segment of polylines (L, P, 2) into k = ceil(length / spacing) equal parts
    (1 <= k <= ``max_subdivisions``), so that neighbours are at most ``spacing`` apart.

    Returns points (L, S, 2), S = (P - 1) * K + 1 with K the largest k, the unit direction
    (L, S, 2) of the segment each point lies on (the last point takes the last segment's; a
    zero-length segment gives a zero direction) and their validity (L, S) bool (a segment with
    k < K leaves K - k slots invalid). Per segment, so a line's points never depend on others.
    """
    seg = points[:, 1:] - points[:, :-1]  # (L, P - 1, 2)
    length = seg.norm(dim=-1, keepdim=True).nan_to_num(0.0)
    k = (length / spacing - 1e-6).ceil().clamp(1, max_subdivisions)  # (L, P - 1, 1)
    K = int(k.max()) if k.numel() else 1
    i = torch.arange(K, dtype=points.dtype, device=points.device)
    inner = points[:, :-1, None] + (i / k)[..., None] * seg[:, :, None]  # (L, P - 1, K, 2)
    unit = torch.where(length > 1e-9, seg / length.clamp_min(1e-9), 0.0)
    last = torch.ones_like(points[:, :1, 0], dtype=torch.bool)
    dense = torch.cat([inner.flatten(1, 2), points[:, -1:]], dim=1)
    dirs = torch.cat([unit[:, :, None].expand_as(inner).flatten(1, 2), unit[:, -1:]], dim=1)
    return dense, dirs, torch.cat([(i < k).flatten(1, 2), last], dim=1)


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
    (B, N_t) bool (True = valid), each sample's candidates in (x, y) cell order. No parameters;
    see the module docstring.

    Vectorised over the batch (no per-sample loop): the decoded centerlines of every sample are
    gathered into one (L, P, 2) tensor; the forward grid and its cells (constants) are computed
    once per device and dtype; de-duplication is one stable sort of (sample, cell) keys over the
    candidates laid out in priority order.
    """

    def __init__(self, cfg: CandidateConfig | Mapping | None = None):
        self.cfg = CandidateConfig.from_any(cfg)
        res = self.cfg.dedup_resolution
        (x0, x1), (y0, y1) = self.cfg.x_range, self.cfg.y_range
        self.cells_y = int(math.ceil((y1 - y0) / res)) + 1
        self.cells_per_sample = (int(math.ceil((x1 - x0) / res)) + 1) * self.cells_y
        self._constants: dict[tuple[torch.device, torch.dtype], tuple[Tensor, Tensor, Tensor, Tensor]] = {}
        self._batch_grids: dict[tuple[torch.device, torch.dtype, int], tuple[Tensor, Tensor]] = {}

    @torch.no_grad()
    def __call__(self, map_logits: Tensor, map_points: Tensor) -> tuple[Tensor, Tensor]:
        cfg, B = self.cfg, map_points.shape[0]
        offsets, bounds = self._constants_for(map_points.device, map_points.dtype)[:2]
        grid, batch_cell = self._batch_grid(map_points.device, map_points.dtype, B)
        prob = class_probabilities(map_logits.detach())[..., cfg.centerline_class]
        line_sample, line_query = (prob >= cfg.score_threshold).nonzero(as_tuple=True)  # (L,) each
        lines = map_points.detach()[line_sample, line_query]  # (L, P, 2)
        lane, valid = self._lane_points(lines, offsets)  # (O, L, S, 2), (L, S)
        lane_cell = self._cell(lane, bounds) + (line_sample * self.cells_per_sample)[:, None]
        # invalid or outside the range: a cell past every sample's, dropped below
        lane_cell = lane_cell.masked_fill(~(valid & self._in_range(lane, bounds)), B * self.cells_per_sample)
        # priority order (the first candidate of a cell wins): on-line points, offsets, the grid
        cand = torch.cat([lane.flatten(0, 2), grid])  # (O * L * S + B * G, 2)
        cell, order = torch.cat([lane_cell.flatten(), batch_cell.flatten()]).sort(stable=True)
        first = cell < B * self.cells_per_sample
        first[1:] &= cell[1:] != cell[:-1]
        return self._pad(cand[order[first]], cell[first] // self.cells_per_sample, B)

    def _constants_for(self, device: torch.device, dtype: torch.dtype) -> tuple[Tensor, ...]:
        """Cached constants: lateral offsets (O,) m with 0 first, the range bounds (2, 2) m
        ((x_low, y_low), (x_high, y_high)), the forward grid in range (G, 2) m and its cells
        (G,) int64."""
        key = (device, dtype)
        if key not in self._constants:
            offsets = torch.tensor((0.0, *self.cfg.lateral_offsets), device=device, dtype=dtype)
            (x0, x1), (y0, y1) = self.cfg.x_range, self.cfg.y_range
            bounds = torch.tensor(((x0, y0), (x1, y1)), device=device, dtype=dtype)
            grid = forward_grid(self.cfg, device, dtype)
            grid = grid[self._in_range(grid, bounds)]
            self._constants[key] = offsets, bounds, grid, self._cell(grid, bounds)
        return self._constants[key]

    def _batch_grid(self, device: torch.device, dtype: torch.dtype, B: int) -> tuple[Tensor, Tensor]:
        """Cached per batch size: the forward grid of every sample (B * G, 2) m and its
        (sample, cell) keys (B, G) int64."""
        key = (device, dtype, B)
        if key not in self._batch_grids:
            grid, cell = self._constants_for(device, dtype)[2:]
            sample = torch.arange(B, device=device)[:, None]
            self._batch_grids[key] = grid.repeat(B, 1), cell + self.cells_per_sample * sample
        return self._batch_grids[key]

    def _lane_points(self, lines: Tensor, offsets: Tensor) -> tuple[Tensor, Tensor]:
        """Centerlines (L, P, 2) -> points along them shifted by each offset (O, L, S, 2) and
        their validity (L, S) (see :func:`densify_polylines`)."""
        dense, dirs, valid = densify_polylines(lines, self.cfg.spacing, self.cfg.max_subdivisions)
        normal = torch.stack([-dirs[..., 1], dirs[..., 0]], dim=-1)  # left of the driving direction
        return dense + offsets[:, None, None, None] * normal, valid

    def _cell(self, p: Tensor, bounds: Tensor) -> Tensor:
        """De-duplication cell (...,) int64 of points (..., 2) inside the range (``bounds``
        as in :meth:`_constants_for`)."""
        ij = ((p - bounds[0]) / self.cfg.dedup_resolution).floor().long()
        return ij[..., 0] * self.cells_y + ij[..., 1]

    @staticmethod
    def _in_range(p: Tensor, bounds: Tensor) -> Tensor:
        """(...,) bool: points (..., 2) inside x_range x y_range (edges included)."""
        return ((p >= bounds[0]) & (p <= bounds[1])).all(dim=-1)

    @staticmethod
    def _pad(cand: Tensor, sample: Tensor, B: int) -> tuple[Tensor, Tensor]:
        """Candidates (K, 2) of samples ``sample`` (K,) ascending -> (B, N_t, 2) and mask (B, N_t),
        N_t the largest count (at least 1)."""
        counts = torch.bincount(sample, minlength=B)
        n_t = max(int(counts.max()) if len(sample) else 0, 1)
        rank = torch.arange(len(sample), device=cand.device) - (counts.cumsum(0) - counts)[sample]
        out = cand.new_zeros(B, n_t, 2)
        mask = torch.zeros(B, n_t, dtype=torch.bool, device=cand.device)
        out[sample, rank] = cand
        mask[sample, rank] = True
        return out, mask


def nearest_candidate(candidates: Tensor, mask: Tensor, point: Tensor) -> Tensor:
    """Index (B,) long of the valid candidate (B, N_t, 2) nearest to ``point`` (B, 2)."""
    d2 = ((candidates - point[:, None]) ** 2).sum(-1)
    return d2.masked_fill(~mask, float("inf")).argmin(dim=-1)
