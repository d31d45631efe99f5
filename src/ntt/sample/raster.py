"""The sensor observation: an (8, H, W) uint8 BEV raster (0 / 255) in the t0 ego frame.

Channels: 0 drivable area, 1 dividers, 2 boundaries, 3 crossings, 4..7 agent occupancy at the
four history key frames (t0 - 1.5 s .. t0; boxes drawn in the t0 ego frame). Layout follows
:mod:`ntt.frames` (row 0 = front edge, column 0 = left edge); a cell is set when its centre
lies inside a polygon / box. Only the map and the history up to t0 enter: no future information.

Speed. The static layers are rasterized once per scenario (:func:`build_static_raster`) into a
global grid of ``global_res`` cells (4 bits per cell, one per static channel) aligned to
multiples of ``global_res``, so a cell's content never depends on the grid's extent; each frame
samples it at the rotated raster cell centres (nearest neighbour). Lines are drawn by stamping a
disc of about ``line_width`` around points every ``global_res / 2`` m. Boxes are tested only
within each box's bounding window.

Sensor effects (``noise`` master switch, then each knob):
- worn markings: divider stretches of ``worn_stretch`` m are left out with ``worn_prob``; drawn
  once per scenario (paint does not change between frames);
- per frame, from an rng seeded by (seed, scenario, t0): missed detections (``miss_prob`` per
  agent and frame), position jitter of the box centre (``position_std``), false boxes
  (Poisson ``false_rate``, uniform over the range, sides in [``false_size_min``,
  ``false_size_max``]) and occlusion: a cell of a drawn box is hidden when, seen from the ego
  position of that frame, it lies inside the angular interval of another real agent (missed ones
  included: they still block the view) and farther than that agent's centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path

from ntt.data.scenario import MapData
from ntt.frames import from_ego, wrap_angle
from ntt.geometry import arc_length, resample_max_spacing
from ntt.sample.config import RasterConfig
from ntt.sample.map_elements import Box

STATIC_CHANNELS = 4  # drivable, dividers, boundaries, crossings
DRIVABLE, DIVIDERS, BOUNDARIES, CROSSINGS = range(STATIC_CHANNELS)


class RasterGrid:
    """Cell geometry of the ego-frame raster: shape (H, W) and cell centres (H * W, 2)."""

    def __init__(self, box: Box, res: float):
        (x0, x1), (y0, y1) = box
        h, w = (x1 - x0) / res, (y1 - y0) / res
        if res <= 0 or abs(h - round(h)) > 1e-6 or abs(w - round(w)) > 1e-6:
            raise ValueError(f"raster res {res} m must divide the BEV range {box}")
        self.box, self.res, self.shape = box, res, (round(h), round(w))
        i, j = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        self.centres = np.stack([x1 - (i + 0.5) * res, y1 - (j + 0.5) * res], axis=-1).reshape(-1, 2)


@dataclass
class StaticRaster:
    """bits (Hg, Wg) uint8, bit c = static channel c, cell [r, c] spans global
    x in x0 + [c, c + 1) * res, y in y0 + [r, r + 1) * res."""

    bits: np.ndarray
    x0: float
    y0: float
    res: float


def build_static_raster(
    m: MapData, centre_xy: np.ndarray, reach: float, cfg: RasterConfig, rng: np.random.Generator
) -> StaticRaster:
    """Rasterize the map once around the points ``centre_xy`` (K, 2) (the ego track), ``reach`` m
    beyond them; ``rng`` draws the worn markings."""
    g = cfg.global_res
    x0, y0 = np.floor((centre_xy.min(0) - reach) / g) * g
    x1, y1 = np.ceil((centre_xy.max(0) + reach) / g) * g
    sr = StaticRaster(np.zeros((round((y1 - y0) / g), round((x1 - x0) / g)), np.uint8), x0, y0, g)
    for poly in m.drivable:
        _fill(sr, np.asarray(poly, float), DRIVABLE)
    for poly in m.crossings:
        _fill(sr, np.asarray(poly, float), CROSSINGS)
    worn = cfg.noise and cfg.worn_prob > 0
    for line in m.dividers:
        pts = resample_max_spacing(np.asarray(line, float), g / 2)
        if worn:
            stretch = (arc_length(pts) // cfg.worn_stretch).astype(int)
            pts = pts[rng.random(stretch[-1] + 1)[stretch] >= cfg.worn_prob]
        _stamp(sr, pts, cfg.line_width, DIVIDERS)
    for line in m.boundaries:
        _stamp(sr, resample_max_spacing(np.asarray(line, float), g / 2), cfg.line_width, BOUNDARIES)
    return sr


def _fill(sr: StaticRaster, poly: np.ndarray, channel: int) -> None:
    """Set ``channel`` in cells whose centre lies inside the polygon (N, 2)."""
    h, w = sr.bits.shape
    c0, r0 = np.maximum(np.floor((poly.min(0) - (sr.x0, sr.y0)) / sr.res).astype(int), 0)
    c1, r1 = np.minimum(np.ceil((poly.max(0) - (sr.x0, sr.y0)) / sr.res).astype(int), (w, h))
    if c1 <= c0 or r1 <= r0:
        return
    r, c = np.mgrid[r0:r1, c0:c1]
    centres = np.stack([sr.x0 + (c + 0.5) * sr.res, sr.y0 + (r + 0.5) * sr.res], -1).reshape(-1, 2)
    inside = Path(poly).contains_points(centres).reshape(r.shape)
    sr.bits[r[inside], c[inside]] |= np.uint8(1 << channel)


def _stamp(sr: StaticRaster, pts: np.ndarray, width: float, channel: int) -> None:
    """Set ``channel`` in a disc of diameter about ``width`` around every point (N, 2)."""
    rad = max(int(round(width / (2 * sr.res))), 0)
    dr, dc = np.mgrid[-rad : rad + 1, -rad : rad + 1]
    disc = dr**2 + dc**2 <= rad**2
    c = np.floor((pts[:, 0] - sr.x0) / sr.res).astype(int)[:, None] + dc[disc][None]
    r = np.floor((pts[:, 1] - sr.y0) / sr.res).astype(int)[:, None] + dr[disc][None]
    ok = (r >= 0) & (r < sr.bits.shape[0]) & (c >= 0) & (c < sr.bits.shape[1])
    sr.bits[r[ok], c[ok]] |= np.uint8(1 << channel)


def static_layers(sr: StaticRaster, grid: RasterGrid, origin: np.ndarray, yaw: float) -> np.ndarray:
    """(4, H, W) uint8 static channels in the ego frame of pose (origin (2,), yaw)."""
    xy = from_ego(grid.centres, origin, yaw)
    c = np.floor((xy[:, 0] - sr.x0) / sr.res).astype(int)
    r = np.floor((xy[:, 1] - sr.y0) / sr.res).astype(int)
    ok = (r >= 0) & (r < sr.bits.shape[0]) & (c >= 0) & (c < sr.bits.shape[1])
    v = np.where(ok, sr.bits[np.clip(r, 0, sr.bits.shape[0] - 1), np.clip(c, 0, sr.bits.shape[1] - 1)], 0)
    layers = (v[None] >> np.arange(STATIC_CHANNELS, dtype=np.uint8)[:, None]) & 1
    return (layers * 255).astype(np.uint8).reshape(STATIC_CHANNELS, *grid.shape)


def box_cells(boxes: np.ndarray, grid: RasterGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells whose centre lies inside a box: (box index, row, column), each (K,) int.

    boxes (n, 5): x, y, length, width, yaw in the ego frame; only each box's window is tested."""
    (_, x1), (_, y1) = grid.box
    x, y, hl, hw, yaw = boxes[:, 0], boxes[:, 1], boxes[:, 2] / 2, boxes[:, 3] / 2, boxes[:, 4]
    c, s = np.cos(yaw), np.sin(yaw)
    ex, ey = np.abs(hl * c) + np.abs(hw * s), np.abs(hl * s) + np.abs(hw * c)
    i0 = np.clip(np.ceil((x1 - x - ex) / grid.res - 0.5), 0, None).astype(int)
    i1 = np.clip(np.floor((x1 - x + ex) / grid.res - 0.5), None, grid.shape[0] - 1).astype(int)
    j0 = np.clip(np.ceil((y1 - y - ey) / grid.res - 0.5), 0, None).astype(int)
    j1 = np.clip(np.floor((y1 - y + ey) / grid.res - 0.5), None, grid.shape[1] - 1).astype(int)
    seen = np.flatnonzero((i1 >= i0) & (j1 >= j0))
    if not len(seen):
        return (np.zeros(0, int),) * 3
    i = i0[seen, None, None] + np.arange((i1 - i0)[seen].max() + 1)[None, :, None]
    j = j0[seen, None, None] + np.arange((j1 - j0)[seen].max() + 1)[None, None, :]
    dx = (x1 - (i + 0.5) * grid.res) - x[seen, None, None]
    dy = (y1 - (j + 0.5) * grid.res) - y[seen, None, None]
    cs, sn = c[seen, None, None], s[seen, None, None]
    inside = (np.abs(cs * dx + sn * dy) <= hl[seen, None, None]) & (
        np.abs(cs * dy - sn * dx) <= hw[seen, None, None]
    )
    inside &= (i <= i1[seen, None, None]) & (j <= j1[seen, None, None])
    b, a, e = np.nonzero(inside)
    return seen[b], i[b, a, 0], j[b, 0, e]


def occluded(
    cells: np.ndarray,
    cell_frame: np.ndarray,
    owner: np.ndarray,
    occluders: np.ndarray,
    occluder_frame: np.ndarray,
    views: np.ndarray,
) -> np.ndarray:
    """(K,) bool: cell centres (K, 2) of frame ``cell_frame`` (K,) hidden, seen from that frame's
    view point ``views`` (F, 2), behind an occluder box (m, 5) of the same frame other than their
    ``owner`` (K,) (index into ``occluders``, -1 for none): inside the occluder's angular interval
    and farther than its centre. Occluders containing their view point are ignored."""
    rel = occluders[:, :2] - views[occluder_frame]
    phi, dist = np.arctan2(rel[:, 1], rel[:, 0]), np.hypot(rel[:, 0], rel[:, 1])
    c, s = np.cos(occluders[:, 4:5]), np.sin(occluders[:, 4:5])
    sx = np.array([[1, 1, -1, -1]]) * occluders[:, 2:3] / 2
    sy = np.array([[1, -1, -1, 1]]) * occluders[:, 3:4] / 2
    cx, cy = rel[:, :1] + c * sx - s * sy, rel[:, 1:] + s * sx + c * sy  # corners (m, 4)
    delta = wrap_angle(np.arctan2(cy, cx) - phi[:, None])
    lo, hi = delta.min(1), delta.max(1)
    lx, ly = (
        -c[:, 0] * rel[:, 0] - s[:, 0] * rel[:, 1],
        s[:, 0] * rel[:, 0] - c[:, 0] * rel[:, 1],
    )  # view, box frame
    blocks = (np.abs(lx) > occluders[:, 2] / 2) | (np.abs(ly) > occluders[:, 3] / 2)
    rc = cells - views[cell_frame]
    ang = wrap_angle(np.arctan2(rc[:, 1], rc[:, 0])[:, None] - phi[None])
    hidden = (ang >= lo) & (ang <= hi) & (np.hypot(rc[:, 0], rc[:, 1])[:, None] > dist[None])
    hidden &= (cell_frame[:, None] == occluder_frame[None]) & blocks[None]
    hidden &= owner[:, None] != np.arange(len(occluders))[None]
    return hidden.any(1)


def _reaches(boxes: np.ndarray, box: Box) -> np.ndarray:
    """(n,) bool: the bounding circle of each box (n, 5) meets the range."""
    (x0, x1), (y0, y1) = box
    r = np.hypot(boxes[:, 2], boxes[:, 3]) / 2
    return (np.abs(boxes[:, 0] - (x0 + x1) / 2) <= (x1 - x0) / 2 + r) & (
        np.abs(boxes[:, 1] - (y0 + y1) / 2) <= (y1 - y0) / 2 + r
    )


def agent_layers(
    boxes: list[np.ndarray], views: np.ndarray, grid: RasterGrid, cfg: RasterConfig, rng: np.random.Generator
) -> np.ndarray:
    """(F, H, W) uint8 agent occupancy, one channel per history frame.

    boxes: F arrays (n_f, 5) of the real agent boxes at that frame (t0 ego frame); views (F, 2):
    the ego position at each frame (t0 ego frame), from where occlusion is judged. Boxes whose
    bounding circle misses the range neither show nor occlude."""
    (x0, x1), (y0, y1) = grid.box
    real = [b[_reaches(b, grid.box)] for b in boxes]
    first = np.cumsum([0] + [len(b) for b in real])  # frame f's real boxes: first[f] .. first[f + 1]
    shown, owner, frame = [], [], []
    for f, r in enumerate(real):
        idx = np.arange(first[f], first[f + 1])
        if cfg.noise:
            keep = rng.random(len(r)) >= cfg.miss_prob
            r, idx = r[keep].copy(), idx[keep]
            r[:, :2] += rng.normal(0.0, cfg.position_std, (len(r), 2))
            lo = [x0, y0, cfg.false_size_min, cfg.false_size_min, -np.pi]
            hi = [x1, y1, cfg.false_size_max, cfg.false_size_max, np.pi]
            ghost = rng.uniform(lo, hi, (rng.poisson(cfg.false_rate), 5))
            r, idx = np.concatenate([r, ghost]), np.concatenate([idx, np.full(len(ghost), -1)])
        shown.append(r)
        owner.append(idx)
        frame.append(np.full(len(r), f))
    shown, owner, frame = np.concatenate(shown).reshape(-1, 5), np.concatenate(owner), np.concatenate(frame)
    b, i, j = box_cells(shown, grid)
    if cfg.noise and cfg.occlusion and first[-1] and len(b):
        occ = np.concatenate(real)
        occ_frame = np.repeat(np.arange(len(real)), np.diff(first))
        visible = ~occluded(
            grid.centres.reshape(*grid.shape, 2)[i, j], frame[b], owner[b], occ, occ_frame, views
        )
        b, i, j = b[visible], i[visible], j[visible]
    out = np.zeros((len(boxes), *grid.shape), np.uint8)
    out[frame[b], i, j] = 255
    return out
