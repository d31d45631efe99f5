"""Vectorized map elements of one key frame: dividers, boundaries, crossings, LaneGAP centerlines.

Per scenario, :func:`build_map_index` resamples every map polyline densely (``dense_spacing``,
global frame) once, all of them in one ragged set (:mod:`ntt.sample.polylines`). Per frame,
:func:`map_elements` transforms the elements near the ego into the ego frame, clips them to the
BEV range and resamples each piece to ``num_points``, all pieces of the frame at once.

Clipping (:func:`ntt.sample.polylines.clip_runs`)
    A polyline is cut into its contiguous runs of points inside the range (bounds inclusive);
    each run is extended to the exact point where its segment crosses the range edge. A segment
    whose both ends lie outside is dropped: with ~1 m dense points it can only cut a corner of
    the range by < 1 m. Pieces shorter than ``min_length`` are dropped.
Crossings (polygons)
    The outline as a **closed ring** (first point repeated as the last) when it lies wholly
    inside; otherwise the in-range parts of the outline as open polylines (a ring cut by the
    range edge once stays one piece: a ring whose seam lies inside is clipped as if it started
    at its last outside point, which gives the run through the seam first).
Centerlines (LaneGAP)
    A centerline element is a complete path through the lane graph: it starts at an in-range
    lane (any dense point inside) with no in-range predecessor, follows successors through
    in-range lanes (never revisiting a lane) and ends where no in-range successor is left; each
    branch gives its own path. In-range lanes on a cycle that no start reaches start a path
    themselves. Each path is clipped like any polyline (one element per in-range run) and
    resampled; a piece that lies wholly within ``centerline_merge_m`` of a piece kept before it
    (no point of either farther than that from the other polyline) is a duplicate and dropped:
    one run reached through two paths, or twin lanes a map draws a few cm apart (a fork whose
    branches part by more stays two); at most ``max_centerlines`` are kept.

Output order: dividers, boundaries, crossings, centerlines; at most ``max_elements``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.sample.config import MapElementConfig
from ntt.sample.polylines import (
    Box,
    arc_lengths,
    clip_polyline,
    clip_runs,
    gather_ranges,
    inside_box,
    polyline_distances,
    resample_max_spacing_rows,
    resample_rows,
    to_ego_rows,
)
from ntt.scenario.schema import MapData
from ntt.vocabulary import BOUNDARY, CENTERLINE, CROSSING, DIVIDER

__all__ = [
    "Box",
    "clip_polyline",
    "inside_box",
    "MapIndex",
    "build_map_index",
    "lanegap_paths",
    "map_elements",
    "map_elements_frames",
]

_JOINT = 1e-6  # consecutive lanes of a path whose joint points are this close share the point (m)


@dataclass
class MapIndex:
    """Per-scenario dense map (global frame) as one ragged set of P polylines.

    points, offsets  (N, 2), (P + 1,): dividers, boundaries, crossing rings (closed), then the
                     L lane centerlines; lane l is polyline ``num_elements + l``
    row_class        (P,) DIVIDER / BOUNDARY / CROSSING, CENTERLINE for the lanes
    successors / predecessors: the lane graph
    bbox             (P, 4) x_min, y_min, x_max, y_max of every polyline
    """

    points: np.ndarray
    offsets: np.ndarray
    row_class: np.ndarray
    num_elements: int
    successors: list[list[int]]
    predecessors: list[list[int]]
    bbox: np.ndarray

    @property
    def num_lanes(self) -> int:
        return len(self.row_class) - self.num_elements


def build_map_index(m: MapData, cfg: MapElementConfig) -> MapIndex:
    """Densify every map polyline once per scenario (crossing polygons are closed first)."""
    rings = [np.concatenate([c, c[:1]]) for c in m.crossings]
    raw = [np.asarray(p, np.float64).reshape(-1, 2) for p in [*m.dividers, *m.boundaries, *rings, *m.lanes]]
    cls = [DIVIDER] * len(m.dividers) + [BOUNDARY] * len(m.boundaries) + [CROSSING] * len(rings)
    offsets = np.zeros(len(raw) + 1, dtype=np.int64)
    np.cumsum([len(p) for p in raw], out=offsets[1:])
    flat = np.concatenate(raw) if raw else np.zeros((0, 2))
    points, offsets = resample_max_spacing_rows(flat, offsets, cfg.dense_spacing)
    starts = offsets[:-1]
    bbox = np.concatenate([np.minimum.reduceat(points, starts), np.maximum.reduceat(points, starts)], 1)
    return MapIndex(
        points=points,
        offsets=offsets,
        row_class=np.asarray(cls + [CENTERLINE] * len(m.lanes), dtype=np.int64),
        num_elements=len(cls),
        successors=[list(s) for s in m.lane_successors],
        predecessors=m.lane_predecessors(),
        bbox=bbox.reshape(-1, 4),
    )


def _start_rings_outside(
    points: np.ndarray, inside: np.ndarray, starts: np.ndarray, stops: np.ndarray
) -> np.ndarray:
    """Point order (N,) that makes each closed ring [starts[k], stops[k]) whose seam lies inside
    but not every point start (and end) at its last outside point instead; other points stay."""
    outside = np.flatnonzero(~inside)
    k = np.searchsorted(outside, stops) - 1
    last_out = outside[np.maximum(k, 0)] if len(outside) else np.zeros(len(stops), np.int64)
    cut = (k >= 0) & (last_out >= starts) & inside[np.minimum(starts, len(points) - 1)]
    order = np.arange(len(points))
    if cut.any():
        s0, s1 = starts[cut], stops[cut]
        pos, _ = gather_ranges(s0, s1)
        size = s1 - s0
        first, n, o = np.repeat(s0, size), np.repeat(size, size), np.repeat(last_out[cut] - s0, size)
        q = pos - first  # ring k becomes its points o, o + 1, .., n - 2, 0, .., o - 1, then o again
        order[pos] = first + np.where(q < n - 1, (o + q) % (n - 1), o)
    return order


def _ring_pieces(ring: np.ndarray, box: Box) -> list[np.ndarray]:
    """Clip one closed ring (N, 2) (first == last point) to the box: its pieces."""
    inside = inside_box(ring, box)
    order = _start_rings_outside(ring, inside, np.array([0]), np.array([len(ring)]))
    pts, offs, *_ = clip_runs(ring[order], np.array([0, len(ring)]), box, inside[order])
    return [pts[offs[r] : offs[r + 1]] for r in range(len(offs) - 1)]


def lanegap_paths(
    in_range: np.ndarray, successors: list[list[int]], predecessors: list[list[int]], max_paths: int
) -> list[list[int]]:
    """LaneGAP paths (lists of lane indices) through the in-range lanes (``in_range`` (L,) bool)."""
    ids = np.flatnonzero(in_range).tolist()
    starts = [i for i in ids if not any(in_range[p] for p in predecessors[i])]
    paths: list[list[int]] = []
    covered: set[int] = set()
    for start in starts + ids:  # ids after starts: lanes on a cycle no start reaches
        if start in covered:
            continue
        stack = [[start]]
        while stack and len(paths) < max_paths:
            path = stack.pop()
            nxt = [j for j in successors[path[-1]] if in_range[j] and j not in path]
            if nxt:
                stack.extend(path + [j] for j in reversed(nxt))
            else:
                paths.append(path)
                covered.update(path)
    return paths


def _chained_paths(
    rows: np.ndarray, sizes: list[int], points: np.ndarray, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each LaneGAP path as one polyline: its lanes' points (``rows`` of the ragged set (points,
    offsets), ``sizes[k]`` lanes for path k) concatenated, a joint point that repeats dropped.
    Returns point indices (K,) and their offsets (len(sizes) + 1,)."""
    starts, stops = offsets[rows], offsets[rows + 1]
    first = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=first[1:])
    inner = np.ones(len(rows), bool)
    inner[first[:-1]] = False
    inner = np.flatnonzero(inner)  # lanes after the first of their path
    d = points.take(starts[inner], axis=0) - points.take(stops[inner - 1] - 1, axis=0)
    starts[inner[np.hypot(d[:, 0], d[:, 1]) < _JOINT]] += 1
    idx, range_offsets = gather_ranges(starts, stops)
    return idx, range_offsets[first]


def map_elements(
    index: MapIndex, origin: np.ndarray, yaw: float, box: Box, cfg: MapElementConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Map elements of the frame at pose (origin (2,), yaw): points (M, num_points, 2) float32 in
    the ego frame and class (M,) int64 (DIVIDER, BOUNDARY, CROSSING, CENTERLINE)."""
    return map_elements_frames(index, np.asarray(origin)[None], [yaw], box, cfg)[0]


def map_elements_frames(
    index: MapIndex, origins: np.ndarray, yaws: list[float], box: Box, cfg: MapElementConfig
) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`map_elements` of F frames at once (poses origins (F, 2), yaws (F,)), one numpy
    pass over all of them."""
    origins = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
    radius = float(np.hypot(*np.abs(np.asarray(box)).max(1)))
    lo, hi, bb = origins - radius, origins + radius, index.bbox
    near = (
        (bb[:, 0] <= hi[:, :1]) & (bb[:, 1] <= hi[:, 1:]) & (bb[:, 2] >= lo[:, :1]) & (bb[:, 3] >= lo[:, 1:])
    )
    frame, near = np.nonzero(near)  # near polylines of every frame, frame after frame
    idx, offs = gather_ranges(index.offsets[near], index.offsets[near + 1])
    at = np.repeat(frame, np.diff(offs))
    cs, sn = np.array([np.cos(y) for y in yaws]), np.array([np.sin(y) for y in yaws])
    pts = to_ego_rows(index.points.take(idx, axis=0), origins.take(at, axis=0), cs.take(at), sn.take(at))
    inside = inside_box(pts, box)
    element = np.flatnonzero(near < index.num_elements)
    ring = element[index.row_class[near[element]] == CROSSING]
    order = _start_rings_outside(pts, inside, offs[ring], offs[ring + 1])
    el_idx, el_offs = gather_ranges(offs[element], offs[element + 1])

    lane = np.flatnonzero(near >= index.num_elements)
    lane_id = near[lane] - index.num_elements
    count = np.concatenate([[0], np.cumsum(inside)])
    in_range = np.zeros((len(origins), index.num_lanes), dtype=bool)
    in_range[frame[lane], lane_id] = count[offs[lane + 1]] > count[offs[lane]]
    lane_row = np.zeros((len(origins), index.num_lanes), dtype=np.int64)
    lane_row[frame[lane], lane_id] = lane
    rows, sizes, path_frame = [], [], []
    for f in range(len(origins)):
        row_of = lane_row[f].tolist()
        for path in lanegap_paths(in_range[f], index.successors, index.predecessors, cfg.max_centerlines):
            rows += [row_of[i] for i in path]
            sizes.append(len(path))
            path_frame.append(f)
    chain, chain_offs = _chained_paths(np.asarray(rows, dtype=np.int64), sizes, pts, offs)

    take = np.concatenate([order[el_idx], chain])
    row_offsets = np.concatenate([el_offs, el_offs[-1] + chain_offs[1:]])
    row_class = np.concatenate([index.row_class[near[element]], np.full(len(sizes), CENTERLINE)])
    row_frame = np.concatenate([frame[element], np.asarray(path_frame, dtype=np.int64)])
    pieces, piece_offs, run_row, _, _ = clip_runs(pts.take(take, axis=0), row_offsets, box, inside[take])
    cum = arc_lengths(pieces, piece_offs)
    keep = np.flatnonzero(cum[piece_offs[1:] - 1] >= cfg.min_length)
    counts = np.zeros(len(run_row), dtype=np.int64)
    counts[keep] = cfg.num_points
    resampled = resample_rows(pieces, piece_offs, counts, cum).reshape(-1, cfg.num_points, 2)
    piece_class, piece_frame = (
        row_class[run_row[keep]],
        row_frame[run_row[keep]],
    )  # elements, then centerlines
    n_el = int(np.searchsorted(piece_class == CENTERLINE, True))
    el_at = np.searchsorted(piece_frame[:n_el], np.arange(len(origins) + 1))
    cl_at = n_el + np.searchsorted(piece_frame[n_el:], np.arange(len(origins) + 1))
    out = []
    for f in range(len(origins)):
        chosen = list(range(el_at[f], el_at[f + 1]))
        kept: list[int] = []
        for k in range(cl_at[f], cl_at[f + 1]):
            if len(kept) >= cfg.max_centerlines:
                break
            if not kept or polyline_distances(resampled[k], resampled[kept]).min() >= cfg.centerline_merge_m:
                kept.append(k)  # else a (near-)duplicate of a kept one: one run reached twice, twin lanes
        chosen = np.asarray((chosen + kept)[: cfg.max_elements], dtype=np.int64)
        out.append((resampled.take(chosen, axis=0).astype(np.float32), piece_class.take(chosen)))
    return out
