"""Vectorized map elements of one key frame: dividers, boundaries, crossings, LaneGAP centerlines.

Per scenario, :func:`build_map_index` resamples every map polyline densely (``dense_spacing``,
global frame) once. Per frame, :func:`map_elements` transforms the elements near the ego into
the ego frame, clips them to the BEV range and resamples each piece to ``num_points``.

Clipping (:func:`clip_polyline`)
    A polyline is cut into its contiguous runs of points inside the range (bounds inclusive);
    each run is extended to the exact point where its segment crosses the range edge. A segment
    whose both ends lie outside is dropped: with ~1 m dense points it can only cut a corner of
    the range by < 1 m. Pieces shorter than ``min_length`` are dropped.
Crossings (polygons)
    The outline as a **closed ring** (first point repeated as the last) when it lies wholly
    inside; otherwise the in-range parts of the outline as open polylines (a ring cut by the
    range edge once stays one piece).
Centerlines (LaneGAP)
    A centerline element is a complete path through the lane graph: it starts at an in-range
    lane (any dense point inside) with no in-range predecessor, follows successors through
    in-range lanes (never revisiting a lane) and ends where no in-range successor is left; each
    branch gives its own path. In-range lanes on a cycle that no start reaches start a path
    themselves. Each path is clipped like any polyline (one element per in-range run), identical
    pieces are kept once, at most ``max_centerlines`` are kept.

Output order: dividers, boundaries, crossings, centerlines; at most ``max_elements``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.data.scenario import MapData
from ntt.frames import to_ego
from ntt.geometry import arc_length, resample_count, resample_max_spacing
from ntt.sample.config import MapElementConfig

DIVIDER, BOUNDARY, CROSSING, CENTERLINE = range(4)
Box = tuple[tuple[float, float], tuple[float, float]]  # ((x_min, x_max), (y_min, y_max)), ego frame


@dataclass
class MapIndex:
    """Per-scenario dense map (global frame).

    elements       dividers, boundaries, then crossing rings (closed), each (N_e, 2)
    element_class  (E,) DIVIDER / BOUNDARY / CROSSING
    lanes          (L,) dense lane centerlines; successors / predecessors: the lane graph
    bbox           (E + L, 4) x_min, y_min, x_max, y_max of the elements, then of the lanes
    """

    elements: list[np.ndarray]
    element_class: np.ndarray
    lanes: list[np.ndarray]
    successors: list[list[int]]
    predecessors: list[list[int]]
    bbox: np.ndarray


def build_map_index(m: MapData, cfg: MapElementConfig) -> MapIndex:
    """Densify every map polyline once per scenario (crossing polygons are closed first)."""
    rings = [np.concatenate([c, c[:1]]) for c in m.crossings]
    raw = [*m.dividers, *m.boundaries, *rings]
    cls = [DIVIDER] * len(m.dividers) + [BOUNDARY] * len(m.boundaries) + [CROSSING] * len(rings)
    elements = [resample_max_spacing(np.asarray(p, float), cfg.dense_spacing) for p in raw]
    lanes = [resample_max_spacing(np.asarray(p, float), cfg.dense_spacing) for p in m.lanes]
    bbox = np.array([[*p.min(0), *p.max(0)] for p in elements + lanes]).reshape(-1, 4)
    return MapIndex(
        elements=elements,
        element_class=np.asarray(cls, dtype=np.int64),
        lanes=lanes,
        successors=[list(s) for s in m.lane_successors],
        predecessors=m.lane_predecessors(),
        bbox=bbox,
    )


def inside_box(p: np.ndarray, box: Box) -> np.ndarray:
    """(N,) bool: points (N, 2) inside the box, bounds inclusive."""
    (x0, x1), (y0, y1) = box
    return (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)


def _edge_point(p_out: np.ndarray, q_in: np.ndarray, box: Box) -> np.ndarray:
    """Where the segment from ``p_out`` (outside) to ``q_in`` (inside) enters the box."""
    t = 0.0
    for ax, (lo, hi) in enumerate(box):
        if p_out[ax] < lo:
            t = max(t, (lo - p_out[ax]) / (q_in[ax] - p_out[ax]))
        elif p_out[ax] > hi:
            t = max(t, (hi - p_out[ax]) / (q_in[ax] - p_out[ax]))
    return p_out + t * (q_in - p_out)


def clip_polyline(poly: np.ndarray, box: Box) -> list[tuple[np.ndarray, int, int]]:
    """In-range runs of ``poly`` (N, 2): (piece (K, 2), first index, end index) per run, the
    piece extended to the box edge where the run does not start / end at the polyline's ends."""
    inside = inside_box(poly, box)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        parts = [poly[a:b]]
        if a > 0:
            parts.insert(0, _edge_point(poly[a - 1], poly[a], box)[None])
        if b < len(poly):
            parts.append(_edge_point(poly[b], poly[b - 1], box)[None])
        out.append((np.concatenate(parts), int(a), int(b)))
    return out


def _ring_pieces(ring: np.ndarray, box: Box) -> list[np.ndarray]:
    """Clip a closed ring; a run through the ring's seam (first == last point) is rejoined."""
    runs = clip_polyline(ring, box)
    if len(runs) > 1 and runs[0][1] == 0 and runs[-1][2] == len(ring):
        joined = np.concatenate([runs[-1][0], runs[0][0][1:]])
        runs = [(joined, 0, 0), *runs[1:-1]]
    return [r[0] for r in runs]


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


def _chain(pieces: list[np.ndarray]) -> np.ndarray:
    """Concatenate lane polylines of a path, dropping a joint point that repeats."""
    out = [pieces[0]]
    for p in pieces[1:]:
        out.append(p[1:] if np.linalg.norm(p[0] - out[-1][-1]) < 1e-6 else p)
    return np.concatenate(out)


def map_elements(
    index: MapIndex, origin: np.ndarray, yaw: float, box: Box, cfg: MapElementConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Map elements of the frame at pose (origin (2,), yaw): points (M, num_points, 2) float32 in
    the ego frame and class (M,) int64 (DIVIDER, BOUNDARY, CROSSING, CENTERLINE)."""
    radius = float(np.hypot(*np.abs(np.asarray(box)).max(1)))
    lo, hi = origin - radius, origin + radius
    near = np.flatnonzero(np.all(index.bbox[:, :2] <= hi, 1) & np.all(index.bbox[:, 2:] >= lo, 1))
    n_el = len(index.elements)
    points: list[np.ndarray] = []
    classes: list[int] = []

    def add(piece: np.ndarray, cls: int) -> bool:
        if arc_length(piece)[-1] < cfg.min_length:
            return False
        points.append(resample_count(piece, cfg.num_points))
        classes.append(cls)
        return True

    for e in near[near < n_el]:
        poly = to_ego(index.elements[e], origin, yaw)
        cls = int(index.element_class[e])
        for piece in _ring_pieces(poly, box) if cls == CROSSING else [r[0] for r in clip_polyline(poly, box)]:
            add(piece, cls)

    lanes_ego = {int(i) - n_el: to_ego(index.lanes[int(i) - n_el], origin, yaw) for i in near[near >= n_el]}
    in_range = np.zeros(len(index.lanes), dtype=bool)
    for i, p in lanes_ego.items():
        in_range[i] = inside_box(p, box).any()
    seen: set[bytes] = set()
    for path in lanegap_paths(in_range, index.successors, index.predecessors, cfg.max_centerlines):
        for piece, _, _ in clip_polyline(_chain([lanes_ego[i] for i in path]), box):
            if len(seen) < cfg.max_centerlines and add(piece, CENTERLINE):
                key = np.round(points[-1], 3).tobytes()
                if key in seen:  # the same run reached through another path
                    del points[-1], classes[-1]
                seen.add(key)

    out = np.zeros((0, cfg.num_points, 2)) if not points else np.stack(points)
    return out[: cfg.max_elements].astype(np.float32), np.asarray(classes[: cfg.max_elements], dtype=np.int64)
