"""The sensor observation: an (8, H, W) uint8 BEV raster (0 / 255) in the t0 ego frame.

Channels: 0 drivable area, 1 dividers, 2 boundaries, 3 crossings, 4..7 agent occupancy at the
four history key frames (t0 - 1.5 s .. t0; boxes drawn in the t0 ego frame). Layout follows
:mod:`ntt.frames` (row 0 = front edge, column 0 = left edge); a cell is set when its centre
lies inside a polygon / box. Only the map and the history up to t0 enter: no future information.

The static channels 0..3 come from :mod:`ntt.sample.static_raster`; this module draws the agent
channels. Boxes are tested only within each box's bounding window; the frames of many samples
are drawn in one numpy pass (:func:`agent_layers_frames`).

Sensor effects (``noise`` master switch, then each knob; worn markings: see static_raster):
- per frame, from an rng seeded by (seed, scenario, t0): missed detections (``miss_prob`` per
  agent and frame), position jitter of the box centre (``position_std``), false boxes
  (Poisson ``false_rate``, uniform over the range, sides in [``false_size_min``,
  ``false_size_max``]) and occlusion: a cell of a drawn box is hidden when, seen from the ego
  position of that frame, it lies inside the angular interval of another real agent (missed ones
  included: they still block the view) and farther than that agent's centre.
"""

from __future__ import annotations

import numpy as np

from ntt.frames import wrap_angle
from ntt.sample.config import RasterConfig
from ntt.sample.polylines import Box, gather_ranges


class RasterGrid:
    """Cell geometry of the ego-frame raster: shape (H, W) and cell centres (H * W, 2) (also
    one axis at a time, ``centres_x`` / ``centres_y`` (H * W,))."""

    def __init__(self, box: Box, res: float):
        (x0, x1), (y0, y1) = box
        h, w = (x1 - x0) / res, (y1 - y0) / res
        if res <= 0 or abs(h - round(h)) > 1e-6 or abs(w - round(w)) > 1e-6:
            raise ValueError(f"raster res {res} m must divide the BEV range {box}")
        self.box, self.res, self.shape = box, res, (round(h), round(w))
        i, j = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        self.centres = np.stack([x1 - (i + 0.5) * res, y1 - (j + 0.5) * res], axis=-1).reshape(-1, 2)
        self.centres_x, self.centres_y = self.centres[:, 0].copy(), self.centres[:, 1].copy()


def box_cells(boxes: np.ndarray, grid: RasterGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells whose centre lies inside a box: (box index, row, column), each (K,) int, box by box,
    row-major within a box.

    boxes (n, 5): x, y, length, width, yaw in the ego frame; only each box's window is tested."""
    (_, x1), (_, y1) = grid.box
    x, y, hl, hw, yaw = boxes[:, 0], boxes[:, 1], boxes[:, 2] / 2, boxes[:, 3] / 2, boxes[:, 4]
    c, s = np.cos(yaw), np.sin(yaw)
    ex, ey = np.abs(hl * c) + np.abs(hw * s), np.abs(hl * s) + np.abs(hw * c)
    i0 = np.clip(np.ceil((x1 - x - ex) / grid.res - 0.5), 0, None).astype(int)
    i1 = np.clip(np.floor((x1 - x + ex) / grid.res - 0.5), None, grid.shape[0] - 1).astype(int)
    j0 = np.clip(np.ceil((y1 - y - ey) / grid.res - 0.5), 0, None).astype(int)
    j1 = np.clip(np.floor((y1 - y + ey) / grid.res - 0.5), None, grid.shape[1] - 1).astype(int)
    rows, cols = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    box = np.repeat(np.arange(len(boxes)), rows * cols)
    k = np.arange(len(box)) - np.repeat(np.cumsum(rows * cols) - rows * cols, rows * cols)  # in the window
    i, j = i0[box] + k // cols[box], j0[box] + k % cols[box]
    dx = (x1 - (i + 0.5) * grid.res) - x[box]
    dy = (y1 - (j + 0.5) * grid.res) - y[box]
    cs, sn = c[box], s[box]
    inside = np.flatnonzero((np.abs(cs * dx + sn * dy) <= hl[box]) & (np.abs(cs * dy - sn * dx) <= hw[box]))
    return box[inside], i[inside], j[inside]


def shadow_candidates(
    boxes: np.ndarray, frame: np.ndarray, occluders: np.ndarray, occluder_frame: np.ndarray, views: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Broad phase of :func:`occluded`: (box, occluder) index pairs of the same frame that may
    hide a cell of the box (n, 5) behind the occluder (m, 5); a pair left out cannot. By bounding
    circles seen from the frame's view point (F, 2): the directions to the two centres are at
    most the sum of both circles' angular radii apart, and the box reaches beyond the
    occluder's centre (with a small slack for rounding)."""
    slack = 1e-6
    by_frame = np.argsort(occluder_frame, kind="stable")
    frames = occluder_frame[by_frame]
    first, stop = np.searchsorted(frames, frame, "left"), np.searchsorted(frames, frame, "right")
    pos, _ = gather_ranges(first, stop)
    box, occ = np.repeat(np.arange(len(boxes)), stop - first), by_frame[pos]

    def circle(b: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, ...]:
        """centre relative to the view, its distance, the radius and the angular radius (rad;
        >= pi, i.e. no bound, when the view point lies inside the circle)."""
        rel = b[:, :2] - views.take(f, axis=0)
        dist, radius = np.hypot(rel[:, 0], rel[:, 1]), np.hypot(b[:, 2], b[:, 3]) / 2 + slack
        with np.errstate(divide="ignore"):
            angular = np.arcsin(np.minimum(radius / dist, 1.0)) + (radius >= dist) * np.pi
        return rel, dist, radius, angular

    rb, db, radius, ab = circle(boxes, frame)
    ro, do, _, ao = circle(occluders, occluder_frame)
    ub, uo = rb[box], ro[occ]
    apart = np.abs(np.arctan2(ub[:, 0] * uo[:, 1] - ub[:, 1] * uo[:, 0], (ub * uo).sum(1)))
    reach = db[box] + radius[box] > do[occ] - slack
    keep = np.flatnonzero(reach & (apart <= ab[box] + ao[occ] + slack))
    return box[keep], occ[keep]


def occluded(
    cells: np.ndarray,
    cell_frame: np.ndarray,
    owner: np.ndarray,
    occluders: np.ndarray,
    occluder_frame: np.ndarray,
    views: np.ndarray,
    pairs: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """(K,) bool: cell centres (K, 2) of frame ``cell_frame`` (K,) hidden, seen from that frame's
    view point ``views`` (F, 2), behind an occluder box (m, 5) of the same frame other than their
    ``owner`` (K,) (index into ``occluders``, -1 for none): inside the occluder's angular interval
    and farther than its centre. Occluders containing their view point are ignored. ``pairs``:
    the (cell, occluder) index pairs to test (a broad phase, :func:`shadow_candidates`); None:
    every cell with every occluder of its frame."""
    rel = occluders[:, :2] - views.take(occluder_frame, axis=0)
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
    rc = cells - views.take(cell_frame, axis=0)
    bearing, range_ = np.arctan2(rc[:, 1], rc[:, 0]), np.hypot(rc[:, 0], rc[:, 1])
    if pairs is None:  # every occluder of the cell's frame: occluders sorted by frame, a range per cell
        by_frame = np.argsort(occluder_frame, kind="stable")
        frames = occluder_frame[by_frame]
        first, stop = (
            np.searchsorted(frames, cell_frame, "left"),
            np.searchsorted(frames, cell_frame, "right"),
        )
        pairs = np.repeat(np.arange(len(cells)), stop - first), by_frame[gather_ranges(first, stop)[0]]
    cell, occ = pairs
    near = np.flatnonzero(blocks[occ] & (owner[cell] != occ) & (range_[cell] > dist[occ]))
    occ, cell = occ[near], cell[near]
    ang = wrap_angle(bearing[cell] - phi[occ])
    hidden = np.zeros(len(cells), dtype=bool)
    hidden[cell[(ang >= lo[occ]) & (ang <= hi[occ])]] = True
    return hidden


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
    bounding circle misses the range neither show nor occlude. The sensor effects are drawn
    frame after frame (misses, jitter, number of false boxes, false boxes)."""
    every = np.concatenate([np.asarray(b, np.float64).reshape(-1, 5) for b in boxes] or [np.zeros((0, 5))])
    frame = np.repeat(np.arange(len(boxes)), [len(b) for b in boxes])
    return agent_layers_frames(every, frame, views, grid, cfg, [rng])


def agent_layers_frames(
    boxes: np.ndarray,
    frame: np.ndarray,
    views: np.ndarray,
    grid: RasterGrid,
    cfg: RasterConfig,
    rngs: list[np.random.Generator],
) -> np.ndarray:
    """(G, H, W): :func:`agent_layers` of G frames at once, e.g. the history frames of several
    samples: boxes (n, 5) of frames ``frame`` (n,) (sorted), views (G, 2); ``rngs[k]`` draws the
    sensor effects of frames k * G / len(rngs) .. (k + 1) * G / len(rngs) - 1, as agent_layers."""
    (x0, x1), (y0, y1) = grid.box
    num_frames = len(views)
    reach = np.flatnonzero(_reaches(boxes, grid.box))
    real, real_frame = boxes.take(reach, axis=0), frame[reach]
    shown, owner, frame = real, np.arange(len(real)), real_frame
    if cfg.noise:
        lo = np.array([x0, y0, cfg.false_size_min, cfg.false_size_min, -np.pi])
        span = np.array([x1, y1, cfg.false_size_max, cfg.false_size_max, np.pi]) - lo
        keep, jitter, ghosts = [], [], []
        per_rng = num_frames // len(rngs)
        for f, n in enumerate(np.bincount(real_frame, minlength=num_frames).tolist()):
            rng = rngs[f // per_rng]
            keep.append(rng.random(n) >= cfg.miss_prob)
            jitter.append(rng.normal(0.0, cfg.position_std, (int(keep[-1].sum()), 2)))
            ghosts.append(lo + span * rng.random((rng.poisson(cfg.false_rate), 5)))  # rng.uniform(lo, hi)
        owner = np.flatnonzero(np.concatenate(keep))
        seen = real.take(owner, axis=0)
        seen[:, :2] += np.concatenate(jitter)
        n_ghost = [len(g) for g in ghosts]
        shown = np.concatenate([seen, *ghosts])
        owner = np.concatenate([owner, np.full(sum(n_ghost), -1)])
        frame = np.concatenate([real_frame[owner[: len(seen)]], np.repeat(np.arange(num_frames), n_ghost)])
    b, i, j = box_cells(shown, grid)
    cell = i * grid.shape[1] + j
    if cfg.noise and cfg.occlusion and len(real) and len(b):
        box, occ = shadow_candidates(shown, frame, real, real_frame, views)
        first, stop = np.searchsorted(b, box, "left"), np.searchsorted(b, box, "right")
        pairs = gather_ranges(first, stop)[0], np.repeat(occ, stop - first)
        hidden = occluded(grid.centres.take(cell, axis=0), frame[b], owner[b], real, real_frame, views, pairs)
        b, cell = b[~hidden], cell[~hidden]
    out = np.zeros((num_frames, *grid.shape), np.uint8)
    out.reshape(num_frames, -1)[frame[b], cell] = 255
    return out
