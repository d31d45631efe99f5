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
from typing import NamedTuple

import torch
from torch import Tensor, nn

from ntt.model.planner.base import class_probabilities
from ntt.vocabulary import CENTERLINE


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
    forward_x, forward_y: extent of the forward region grid ((2, 50) m ahead: 3 s at ~17 m/s,
        real driving's top speed in the nuScenes scenes, [(2, 44)]; (-8, 8) m sideways), both
        ends included.
    forward_spacing: grid spacing of the forward region (2.0 m; [2.0]): every end point in the
        region has a candidate within 1.5 m, so a target can hit (< 2 m) where no lane is decoded.
    x_range, y_range: candidates outside are dropped ((-10, 50) and (-20, 20) m).
    dedup_resolution: cell size for merging near-duplicate candidates (1.5 m, the lateral offset;
        [0.5]).
    """

    score_threshold: float = 0.5
    centerline_class: int = CENTERLINE
    spacing: float = 2.0
    lateral_offsets: tuple[float, ...] = (-1.5, 1.5)
    max_subdivisions: int = 16
    forward_x: tuple[float, float] = (2.0, 50.0)
    forward_y: tuple[float, float] = (-8.0, 8.0)
    forward_spacing: float = 2.0
    x_range: tuple[float, float] = (-10.0, 50.0)
    y_range: tuple[float, float] = (-20.0, 20.0)
    dedup_resolution: float = 1.5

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

    Returns points (L, P, K, 2), K the largest k: slot i of point j is the point i / k_j of the
    way along segment j (the last point, j = P - 1, is a segment of length 0: k = 1, only its
    slot 0); the unit direction (L, P, 1, 2) of the segment each point starts (the last point
    takes the last segment's; a zero-length segment gives a zero direction); and the validity
    (L, P, K) bool (slots i >= k_j are invalid). Flattened over (P, K), the valid points run
    along the line in order. Per segment, so a line's points never depend on others.
    """
    seg = points.diff(dim=1)  # (L, P - 1, 2)
    seg_ext = nn.functional.pad(seg, (0, 0, 0, 1))  # (L, P, 2): the last point as a 0-length segment
    length = torch.linalg.vector_norm(seg_ext, dim=-1, keepdim=True).nan_to_num(0.0)  # (L, P, 1)
    k = (length / spacing - 1e-6).ceil().clamp(1, max_subdivisions)
    K = int(k.max()) if k.numel() > 0 else 1
    t = torch.arange(K, dtype=points.dtype, device=points.device) / k  # (L, P, K): slot i < k is t < 1
    dense = points[:, :, None] + t[..., None] * seg_ext[:, :, None]
    seg_length = length[:, :-1]
    unit = torch.where(seg_length > 1e-9, seg / seg_length.clamp_min(1e-9), 0.0)
    return dense, torch.cat([unit, unit[:, -1:]], dim=1)[:, :, None], t < 1


def forward_grid(cfg: CandidateConfig, device: torch.device, dtype: torch.dtype) -> Tensor:
    """The forward region grid (G, 2)."""
    xs = _axis(cfg.forward_x, cfg.forward_spacing, device, dtype)
    ys = _axis(cfg.forward_y, cfg.forward_spacing, device, dtype)
    return torch.cartesian_prod(xs, ys)


def _axis(extent: tuple[float, float], step: float, device: torch.device, dtype: torch.dtype) -> Tensor:
    n = int(math.floor((extent[1] - extent[0]) / step + 1e-9)) + 1
    return extent[0] + step * torch.arange(n, device=device, dtype=dtype)


class SamplerScalars(NamedTuple):
    """The numbers :func:`sample_candidates` needs (from a :class:`CandidateConfig`); cells_y and
    cells_per_sample count the de-duplication cells across y and in one sample's range."""

    score_threshold: float
    centerline_class: int
    spacing: float
    max_subdivisions: int
    dedup_resolution: float
    cells_y: int
    cells_per_sample: int


class SamplerConstants(NamedTuple):
    """Constant tensors of :func:`sample_candidates` (one device, dtype and batch size B):
    the lateral offsets times the normal's signs, o * (-1, 1) (O, 2) m with o = 0 first; the
    range bounds ((x_low, y_low), (x_high, y_high)) (2, 2) m; the forward grid of every sample
    in range (B * G, 2) m and its (sample, cell) keys (B * G,) int64."""

    signed_offsets: Tensor
    bounds: Tensor
    grid: Tensor
    grid_cell: Tensor


def cell_keys(p: Tensor, bounds: Tensor, s: SamplerScalars) -> Tensor:
    """De-duplication cell (...,) int64 of points (..., 2) inside the range (one sample's)."""
    ij = ((p - bounds[0]) / s.dedup_resolution).floor().long()
    return ij[..., 0] * s.cells_y + ij[..., 1]


def sample_candidates(
    map_logits: Tensor, map_points: Tensor, c: SamplerConstants, s: SamplerScalars
) -> tuple[Tensor, Tensor]:
    """The sampler's work, see :class:`TargetCandidateSampler` (TorchScript-compatible: the
    frozen planner runs it scripted)."""
    B = map_points.shape[0]
    prob = class_probabilities(map_logits)[..., s.centerline_class]
    line = (prob >= s.score_threshold).nonzero()  # (L, 2): (sample, query)
    dense, dirs, valid = densify_polylines(map_points[line[:, 0], line[:, 1]], s.spacing, s.max_subdivisions)
    # shifted by each offset o along the normal (-dy, dx): (O, L, P, K, 2), 0 first
    lane = dense + c.signed_offsets[:, None, None, None] * dirs.flip(-1)
    keep = valid & (lane.clamp(c.bounds[0], c.bounds[1]) == lane).all(dim=-1)  # in the range
    lane_cell = cell_keys(lane, c.bounds, s) + (line[:, 0] * s.cells_per_sample)[:, None, None]
    # invalid or outside the range: the key of a sample B past the batch, dropped below
    lane_cell = lane_cell.where(keep, B * s.cells_per_sample)
    # priority order (the first candidate of a cell wins): on-line points, offsets, the grid
    cand = torch.cat([lane.flatten(0, -2), c.grid])  # (K_c, 2)
    cell = torch.cat([lane_cell.flatten(), c.grid_cell])  # (K_c,) (sample, cell) keys
    unique, inverse = torch.unique(cell, return_inverse=True)  # sorted keys
    position = torch.arange(cell.shape[0], device=cell.device)
    first = position.new_full(unique.shape, cell.shape[0]).scatter_reduce_(0, inverse, position, "amin")
    # pad: sample-major, each sample's candidates first (sample B, the dropped keys, last)
    counts = torch.bincount(torch.div(unique, s.cells_per_sample, rounding_mode="floor"), minlength=B + 1)
    n_t = max(int(counts[:B].max()), 1)
    mask = torch.arange(n_t, device=cand.device) < counts[:, None]  # (B + 1, N_t)
    out = cand.new_zeros(B + 1, n_t, 2).masked_scatter_(mask[..., None], cand[first])
    return out[:B], mask[:B]


class TargetCandidateSampler:
    """map_logits (B, Q_m, C + 1), map_points (B, Q_m, P, 2) -> candidates (B, N_t, 2) and mask
    (B, N_t) bool (True = valid), each sample's candidates in (x, y) cell order, N_t the largest
    count (at least 1). No parameters; see the module docstring.

    Vectorised over the batch (no per-sample loop, :func:`sample_candidates`): the decoded
    centerlines of every sample are gathered into one (L, P, 2) tensor; the signed offsets, the
    range bounds and the forward grid with its cells are cached per device, dtype and batch size;
    de-duplication is one ``torch.unique`` of the (sample, cell) keys of the candidates laid out
    in priority order, each key keeping its first position (a scatter-min).
    """

    def __init__(self, cfg: CandidateConfig | Mapping | None = None):
        self.cfg = cfg = CandidateConfig.from_any(cfg)
        (x0, x1), (y0, y1) = cfg.x_range, cfg.y_range
        cells_y = int(math.ceil((y1 - y0) / cfg.dedup_resolution)) + 1
        cells_per_sample = (int(math.ceil((x1 - x0) / cfg.dedup_resolution)) + 1) * cells_y
        self.scalars = SamplerScalars(
            cfg.score_threshold,
            cfg.centerline_class,
            cfg.spacing,
            cfg.max_subdivisions,
            cfg.dedup_resolution,
            cells_y,
            cells_per_sample,
        )
        self._constants: dict[tuple[torch.device, torch.dtype, int], SamplerConstants] = {}

    @torch.no_grad()
    def __call__(self, map_logits: Tensor, map_points: Tensor) -> tuple[Tensor, Tensor]:
        constants = self.constants(map_points.device, map_points.dtype, map_points.shape[0])
        return sample_candidates(map_logits.detach(), map_points.detach(), constants, self.scalars)

    def constants(self, device: torch.device, dtype: torch.dtype, B: int) -> SamplerConstants:
        """The cached :class:`SamplerConstants` of a device, dtype and batch size."""
        key = (device, dtype, B)
        if key not in self._constants:
            offsets = torch.tensor((0.0, *self.cfg.lateral_offsets), device=device, dtype=dtype)
            signed = offsets[:, None] * torch.tensor((-1.0, 1.0), device=device, dtype=dtype)
            (x0, x1), (y0, y1) = self.cfg.x_range, self.cfg.y_range
            bounds = torch.tensor(((x0, y0), (x1, y1)), device=device, dtype=dtype)
            grid = forward_grid(self.cfg, device, dtype)
            grid = grid[((grid >= bounds[0]) & (grid <= bounds[1])).all(dim=-1)]
            sample = torch.arange(B, device=device)[:, None] * self.scalars.cells_per_sample
            cell = (cell_keys(grid, bounds, self.scalars) + sample).flatten()
            self._constants[key] = SamplerConstants(signed, bounds, grid.repeat(B, 1), cell)
        return self._constants[key]


def nearest_candidate(candidates: Tensor, mask: Tensor, point: Tensor) -> Tensor:
    """Index (B,) long of the valid candidate (B, N_t, 2) nearest to ``point`` (B, 2)."""
    d2 = ((candidates - point[:, None]) ** 2).sum(-1)
    return d2.masked_fill(~mask, float("inf")).argmin(dim=-1)
