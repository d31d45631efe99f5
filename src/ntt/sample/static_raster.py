"""The static channels of the sensor raster: drivable area, dividers, boundaries, crossings.

They are rasterized once per scenario (:func:`build_static_raster`) into a global grid of
``global_res`` cells (4 bits per cell, one per static channel) aligned to multiples of
``global_res``, so a cell's content never depends on the grid's extent; each frame samples it
at the rotated raster cell centres (nearest neighbour, :func:`static_layers`, many frames at
once with :func:`static_layers_frames`). Polygons are filled with the crossing-number rule of
matplotlib's ``Path.contains_points`` (scanline form, all polygons at once). Lines are drawn
by stamping a disc of about ``line_width`` around points every ``global_res / 2`` m.

Worn markings (``noise`` and ``worn_prob``): divider stretches of ``worn_stretch`` m are left
out with ``worn_prob``; drawn once per scenario (paint does not change between frames), one
uniform draw per stretch, line after line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.sample.config import RasterConfig
from ntt.sample.polylines import arc_lengths, gather_ranges, resample_max_spacing_rows
from ntt.sample.raster import RasterGrid
from ntt.scenario.schema import MapData

STATIC_CHANNELS = 4  # drivable, dividers, boundaries, crossings
DRIVABLE, DIVIDERS, BOUNDARIES, CROSSINGS = range(STATIC_CHANNELS)
# _UNPACK[c, v]: channel c of a static cell value v (bit c), as 0 / 255
_UNPACK = (((np.arange(256) >> np.arange(STATIC_CHANNELS)[:, None]) & 1) * 255).astype(np.uint8)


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
    _fill(sr, m.drivable, DRIVABLE)
    _fill(sr, m.crossings, CROSSINGS)
    worn = cfg.noise and cfg.worn_prob > 0
    lines = _ragged(m.dividers)
    pts, offsets = resample_max_spacing_rows(
        *(lines if worn else _touching(*lines, sr, cfg.line_width)), g / 2
    )
    if worn and len(m.dividers):  # worn markings draw for every line, touching the grid or not
        stretch = (arc_lengths(pts, offsets) // cfg.worn_stretch).astype(int)
        draws = stretch[offsets[1:] - 1] + 1  # one draw per stretch, line after line
        first = np.repeat(np.cumsum(draws) - draws, np.diff(offsets))
        pts = pts.take(np.flatnonzero(rng.random(int(draws.sum()))[first + stretch] >= cfg.worn_prob), axis=0)
    _stamp(sr, pts, cfg.line_width, DIVIDERS)
    lines = _touching(*_ragged(m.boundaries), sr, cfg.line_width)
    _stamp(sr, resample_max_spacing_rows(*lines, g / 2)[0], cfg.line_width, BOUNDARIES)
    return sr


def _touching(
    points: np.ndarray, offsets: np.ndarray, sr: StaticRaster, width: float
) -> tuple[np.ndarray, np.ndarray]:
    """The lines of a ragged set whose bounding box comes within ``width`` plus two cells of the
    grid (the others cannot stamp a cell of it), as a ragged set."""
    if not len(points):
        return points, offsets
    h, w = sr.bits.shape
    pad = width + 2 * sr.res
    lo, hi = (
        np.array([sr.x0 - pad, sr.y0 - pad]),
        np.array([sr.x0 + w * sr.res + pad, sr.y0 + h * sr.res + pad]),
    )
    first = offsets[:-1]
    near = np.all(np.minimum.reduceat(points, first) <= hi, 1) & np.all(
        np.maximum.reduceat(points, first) >= lo, 1
    )
    idx, near_offsets = gather_ranges(offsets[:-1][near], offsets[1:][near])
    return points.take(idx, axis=0), near_offsets


def _ragged(polys: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Polylines (N_i, 2) as one ragged set (points, offsets) (:mod:`ntt.sample.polylines`)."""
    offsets = np.zeros(len(polys) + 1, dtype=np.int64)
    np.cumsum([len(p) for p in polys], out=offsets[1:])
    flat = [np.asarray(p, np.float64).reshape(-1, 2) for p in polys]
    return (np.concatenate(flat) if flat else np.zeros((0, 2))), offsets


def _fill(sr: StaticRaster, polygons: list[np.ndarray], channel: int) -> None:
    """Set ``channel`` in cells whose centre lies inside any of the polygons (N_i, 2).

    The inside test is the crossing-number rule of matplotlib's ``Path.contains_points`` (a
    polygon closes from its last point to its first; one with < 3 points contains nothing),
    with its very floating-point predicate, evaluated per row of cell centres: each polygon
    edge the row straddles is crossed by the rays (+x) of a prefix of the row's cells, so the
    row is inside between consecutive crossings (sorted along the row)."""
    polygons = [np.asarray(p, np.float64) for p in polygons if len(p) >= 3]
    if not polygons:
        return
    h, w = sr.bits.shape
    v0 = np.concatenate(polygons)
    sizes = np.array([len(p) for p in polygons])
    nxt = np.arange(1, len(v0) + 1)
    nxt[np.cumsum(sizes) - 1] -= sizes  # each polygon closes from its last vertex to its first
    v1 = v0.take(nxt, axis=0)
    poly = np.repeat(np.arange(len(polygons)), sizes)
    # rows whose centre y0 + (r + 0.5) res may lie in (min y, max y] of the edge, one spare each side
    lo = np.floor((np.minimum(v0[:, 1], v1[:, 1]) - sr.y0) / sr.res - 0.5).astype(int)
    hi = np.ceil((np.maximum(v0[:, 1], v1[:, 1]) - sr.y0) / sr.res - 0.5).astype(int) + 1
    lo, hi = np.clip(lo, 0, h), np.clip(hi, 0, h)
    rows, offsets = gather_ranges(lo, np.maximum(hi, lo))
    edge = np.repeat(np.arange(len(v0)), np.diff(offsets))
    ty = sr.y0 + (rows + 0.5) * sr.res
    ex0, ey0, ex1, ey1 = v0[edge, 0], v0[edge, 1], v1[edge, 0], v1[edge, 1]
    flag1 = ey1 >= ty
    cross = np.flatnonzero((ey0 >= ty) != flag1)
    rows, edge, ty, ex0, ey0, ex1, ey1, flag1 = (
        a[cross] for a in (rows, edge, ty, ex0, ey0, ex1, ey1, flag1)
    )
    lhs, dy = (ey1 - ty) * (ex0 - ex1), ey0 - ey1

    def ray_hits(col: np.ndarray) -> np.ndarray:  # matplotlib's predicate at column col's centre
        return (lhs >= (ex1 - (sr.x0 + (col + 0.5) * sr.res)) * dy) == flag1

    # n: how many cells of the row (a prefix) lie left of the edge; estimated, then made exact
    n = np.clip(np.floor((ex1 - lhs / dy - sr.x0) / sr.res - 0.5).astype(int) + 1, 0, w)
    while (up := (n < w) & ray_hits(n)).any():
        n[up] += 1
    while (down := (n > 0) & ~ray_hits(n - 1)).any():
        n[down] -= 1
    order = np.lexsort((n, rows, poly[edge]))  # each polygon's crossings of a row, left to right
    start, stop, row = n[order[0::2]], n[order[1::2]], rows[order[0::2]]
    cells, _ = gather_ranges(row * w + start, row * w + stop)
    sr.bits.reshape(-1)[cells] |= np.uint8(1 << channel)


def _stamp(sr: StaticRaster, pts: np.ndarray, width: float, channel: int) -> None:
    """Set ``channel`` in a disc of diameter about ``width`` around every point (N, 2)."""
    rad = max(int(round(width / (2 * sr.res))), 0)
    dr, dc = np.mgrid[-rad : rad + 1, -rad : rad + 1]
    disc = dr**2 + dc**2 <= rad**2
    h, w = sr.bits.shape
    c = np.floor((pts[:, 0] - sr.x0) / sr.res).astype(int)
    r = np.floor((pts[:, 1] - sr.y0) / sr.res).astype(int)
    near = (r >= -rad) & (r < h + rad) & (c >= -rad) & (c < w + rad)
    new = np.ones(len(r), dtype=bool)  # consecutive points in one cell stamp the same disc
    new[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
    keep = np.flatnonzero(near & new)
    c, r = c[keep, None] + dc[disc][None], r[keep, None] + dr[disc][None]
    ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    sr.bits.reshape(-1)[(r * w + c)[ok]] |= np.uint8(1 << channel)


def static_layers(sr: StaticRaster, grid: RasterGrid, origin: np.ndarray, yaw: float) -> np.ndarray:
    """(4, H, W) uint8 static channels in the ego frame of pose (origin (2,), yaw)."""
    return static_layers_frames(sr, grid, np.asarray(origin)[None], [yaw])[0]


def static_layers_frames(
    sr: StaticRaster, grid: RasterGrid, origins: np.ndarray, yaws: list[float]
) -> np.ndarray:
    """(F, 4, H, W): :func:`static_layers` of F poses (origins (F, 2), yaws (F,)) at once."""
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
    cs, sn = np.array([[np.cos(y)] for y in yaws]), np.array([[np.sin(y)] for y in yaws])
    px, py = grid.centres_x, grid.centres_y  # frames.from_ego of the cell centres, one axis at a time
    c = np.floor((cs * px - sn * py + origins[:, :1] - sr.x0) / sr.res).astype(int)
    r = np.floor((sn * px + cs * py + origins[:, 1:] - sr.y0) / sr.res).astype(int)
    h, w = sr.bits.shape
    ok = (r.view(np.uint64) < h) & (c.view(np.uint64) < w)  # negatives wrap to huge
    v = np.where(ok, sr.bits.reshape(-1).take(np.where(ok, r * w + c, 0)), 0)
    return _UNPACK.take(v, axis=1).reshape(STATIC_CHANNELS, len(origins), *grid.shape).swapaxes(0, 1)
