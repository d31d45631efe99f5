"""VAD / ST-P3 occupancy-grid collision (hustvl/VAD ``metric_stp3.py``), vectorized, bit for bit.

VAD checks the planned ego footprint against a bird's-eye occupancy grid of the ground-truth
agents at each future step. This module reproduces its code exactly (checked against a
line-by-line port of VAD that calls the real ``cv2.fillPoly`` of OpenCV 4.7.0.72, the version
pinned in VAD's ``requirements.txt``; tests/test_metrics_collision_grid.py). Ego frame here:
x forward, y left; VAD's LiDAR frame is X right (= -y), Y forward (= x).

* **Grid** (:class:`VADGrid`): ``n x n`` cells of ``res`` m over ``[-R, R]`` (VAD: R = 50 m,
  res = 0.5 m, n = 200). Cell (row ``i``, column ``j``) stands for the point
  ``x = R - res * i``, ``y = R - res * j``.
* **Agents** (:func:`agent_corner_pixels`, VAD's ``_get_poly_region_in_image``): the 4 corners of
  each GT agent box (length along its yaw) go to VAD's image frame, column ``(X + R) / res``,
  row ``(R - Y) / res``, and are **rounded** to integer pixels (``np.round``: half to even, then
  int32). Only vehicles, pedestrians and cyclists are drawn (:data:`VAD_DRAWN_CLASSES`).
* **Filling** (:func:`fill_poly_covers`): a pixel is occupied when OpenCV 4.7's ``fillPoly``
  (``LINE_8``, no shift) sets it for one of those integer quads: the union of (a) the 4 outline
  segments drawn with OpenCV's 8-connected line iterator (left to right, after ``clipLine`` to
  the image) and (b) the scanline fill: row ``y`` gets the columns between each pair of sorted
  edge crossings ``x`` (16.16 fixed point, ``dx`` truncated), from ``ceil`` to ``floor``, over the
  half-open edge rows ``y0 <= y < y1``. OpenCV 4.8 changed this rule (it fills other pixels for
  about 12 % of random quads), so the version matters.
* **Footprint** (:func:`footprint_cells`): the ego rectangle, ``length`` along x shifted
  ``shift`` = 0.5 m forward and ``width`` along y, **never rotated**, rasterized once in VAD's
  index space ``(p - (-R + res / 2)) / res``: the integer cells ``(rr, cc)`` inside or on the
  rectangle (as ``skimage.draw.polygon``; the nuScenes ego 4.084 x 1.85 m has no cell on its edge).
* **Placement** (:func:`footprint_grid_cells`): at waypoint ``(x, y)`` the footprint cells are
  ``row = int(n - (x / res + rr))`` and ``col = int(-y / res + cc)``, where ``int`` truncates
  toward zero (numpy ``astype(np.int32)``), then both are **clipped** to ``[0, n - 1]``: footprint
  cells beyond the grid are piled onto its border cells (VAD does the same).
* A step **collides** when any placed footprint cell is occupied at that step.

Only the occupancy of the placed footprint cells is needed, so the grid is never built: the
drawn agent quads whose bounding box meets the footprint's are selected (one ``nonzero``, a
device sync) and each placed cell is tested against them in one tensor op for the batch. VAD
computes in float32 from its own data pipeline; here the corners are computed in float64 from
the ego-frame inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from ntt.vocabulary import CYCLIST, PEDESTRIAN, VEHICLE

_EDGE_EPS = 1e-9  # inclusive-edge tolerance when rasterizing the footprint (cell units)
_FIX = 16  # OpenCV's XY_SHIFT: polygon edge crossings in 16.16 fixed point

# VAD draws nuScenes categories 'vehicle' [14..23] and 'human' [2..8] of its category table
# (all vehicle.* incl. bicycle / motorcycle, all human.pedestrian.*), not animals, barriers,
# cones, debris or bicycle racks. On our classes: vehicle, pedestrian, cyclist; not obstacle.
VAD_DRAWN_CLASSES = (VEHICLE, PEDESTRIAN, CYCLIST)


@dataclass(frozen=True)
class VADGrid:
    """Geometry of VAD's occupancy grid and ego footprint.

    Attributes:
        half_range: R (m); the grid covers x, y in [-R, R] around the ego at t0 (VAD: 50).
        res: cell size (m) (VAD: 0.5).
        shift: forward shift (m) of the ego footprint from the ego centre (VAD: 0.5).
    """

    half_range: float = 50.0
    res: float = 0.5
    shift: float = 0.5

    def __post_init__(self) -> None:
        n = 2 * self.half_range / self.res
        if self.res <= 0 or self.half_range <= 0 or abs(n - round(n)) > 1e-6:
            raise ValueError(
                f"grid res {self.res} m must be > 0 and divide 2 * half_range {self.half_range} m"
            )

    @property
    def size(self) -> int:
        """n, cells per side."""
        return round(2 * self.half_range / self.res)


def footprint_cells(length: float, width: float, grid: VADGrid) -> Tensor:
    """(N, 2) int64 cells (rr, cc) of the unrotated, forward-shifted ego rectangle in VAD's index
    space (rr along x: ``(x + R - res / 2) / res``; cc along VAD's X = -y); a cell belongs to it
    when its integer point lies inside or on the rectangle (``skimage.draw.polygon``)."""
    if length <= 0 or width <= 0:
        raise ValueError(f"ego footprint must have positive size, got {length} x {width}")
    start = -grid.half_range + grid.res / 2

    def cells(lo: float, hi: float) -> range:
        return range(
            math.ceil((lo - start) / grid.res - _EDGE_EPS),
            math.floor((hi - start) / grid.res + _EDGE_EPS) + 1,
        )

    rr = cells(-length / 2 + grid.shift, length / 2 + grid.shift)
    cc = cells(-width / 2, width / 2)
    if not rr or not cc:
        raise ValueError(f"ego footprint {length} x {width} m covers no cell of {grid.res} m")
    return torch.cartesian_prod(torch.tensor(rr), torch.tensor(cc))


def footprint_grid_cells(xy: Tensor, footprint: Tensor, grid: VADGrid) -> tuple[Tensor, Tensor]:
    """Rows and columns (..., N) int64 of the footprint ``footprint`` (N, 2) placed at waypoints
    ``xy`` (..., 2) (ego frame, m): VAD's truncation toward zero, then clipping to the grid."""
    n = grid.size
    scaled = xy.double() / grid.res  # VAD: (x / res, -y / res) after its axis swap
    rr, cc = footprint[:, 0].to(xy.device).double(), footprint[:, 1].to(xy.device).double()
    rows = (n - (scaled[..., 0:1] + rr)).trunc().long().clamp(0, n - 1)
    cols = (-scaled[..., 1:2] + cc).trunc().long().clamp(0, n - 1)
    return rows, cols


def agent_corner_pixels(agent_box: Tensor, agent_future: Tensor, grid: VADGrid) -> Tensor:
    """(B, A, T, 4, 2) int64 corners (column, row) of the GT agent boxes in VAD's image frame,
    rounded to pixels as VAD's ``_get_poly_region_in_image``. agent_box (B, A, 5) gives length /
    width (columns 2, 3); agent_future (B, A, T, 3) ego-frame x, y, yaw per step."""
    fut = agent_future.double()
    trans_x, trans_y = -fut[..., 1:2], fut[..., 0:1]  # LiDAR frame: X = -y, Y = x
    yaw = fut[..., 2:3] + math.pi / 2  # LiDAR-frame yaw, from X
    half_l = agent_box[..., 2].double()[:, :, None, None] / 2  # (B, A, 1, 1)
    half_w = agent_box[..., 3].double()[:, :, None, None] / 2
    lx = half_l * torch.tensor([1.0, -1.0, -1.0, 1.0], dtype=torch.float64, device=fut.device)
    ly = half_w * torch.tensor([1.0, 1.0, -1.0, -1.0], dtype=torch.float64, device=fut.device)
    c, s = torch.cos(yaw), torch.sin(yaw)
    cx = (c * lx + -s * ly) + trans_x  # rotation, then translation (VAD's matmul + trans_a)
    cy = (s * lx + c * ly) + trans_y
    start, res = -grid.half_range + grid.res / 2, grid.res
    col = ((cx - start) + res / 2) / res  # VAD's lidar2cv: (X, -Y)
    row = ((-cy - start) + res / 2) / res
    return torch.stack([col, row], dim=-1).round().long()


def _trunc_div(a: Tensor, b: Tensor) -> Tensor:
    """C integer division (toward zero); a zero divisor gives 0 (branches that do not count)."""
    return torch.div(a, torch.where(b == 0, 1, b), rounding_mode="trunc")


def _clip_line(p1: Tensor, p2: Tensor, width: int, height: int) -> tuple[Tensor, Tensor, Tensor]:
    """OpenCV's ``clipLine`` (Cohen-Sutherland with integer steps) of segments p1 -> p2 (..., 2)
    int64 (x, y) to the image [0, width - 1] x [0, height - 1]: (visible, p1, p2)."""
    x1, y1, x2, y2 = p1[..., 0], p1[..., 1], p2[..., 0], p2[..., 1]
    right, bottom = width - 1, height - 1

    def code(x: Tensor, y: Tensor) -> Tensor:
        return (x < 0).long() + (x > right).long() * 2 + (y < 0).long() * 4 + (y > bottom).long() * 8

    def xcode(x: Tensor) -> Tensor:
        return (x < 0).long() + (x > right).long() * 2

    c1, c2 = code(x1, y1), code(x2, y2)
    partial = ((c1 & c2) == 0) & ((c1 | c2) != 0)
    do = partial & ((c1 & 12) != 0)
    a = torch.where(c1 < 8, 0, bottom)
    x1 = torch.where(do, x1 + _trunc_div((a - y1) * (x2 - x1), y2 - y1), x1)
    y1, c1 = torch.where(do, a, y1), torch.where(do, xcode(x1), c1)
    do = partial & ((c2 & 12) != 0)
    a = torch.where(c2 < 8, 0, bottom)
    x2 = torch.where(do, x2 + _trunc_div((a - y2) * (x2 - x1), y2 - y1), x2)
    y2, c2 = torch.where(do, a, y2), torch.where(do, xcode(x2), c2)
    partial = partial & ((c1 & c2) == 0) & ((c1 | c2) != 0)
    do = partial & (c1 != 0)
    a = torch.where(c1 == 1, 0, right)
    y1 = torch.where(do, y1 + _trunc_div((a - x1) * (y2 - y1), x2 - x1), y1)
    x1, c1 = torch.where(do, a, x1), torch.where(do, 0, c1)
    do = partial & (c2 != 0)
    a = torch.where(c2 == 1, 0, right)
    y2 = torch.where(do, y2 + _trunc_div((a - x2) * (y2 - y1), x2 - x1), y2)
    x2, c2 = torch.where(do, a, x2), torch.where(do, 0, c2)
    return (c1 | c2) == 0, torch.stack([x1, y1], -1), torch.stack([x2, y2], -1)


def _on_line(p1: Tensor, p2: Tensor, q: Tensor, width: int, height: int) -> Tensor:
    """(...) bool: pixel q (..., 2) (x, y) is drawn by OpenCV's ``Line`` (8-connected
    ``LineIterator``, left to right) from p1 to p2 (..., 2) int64; all broadcast."""
    visible, p1, p2 = _clip_line(p1, p2, width, height)
    swap = p2[..., 0] < p1[..., 0]  # start at the left end (the first point when vertical)
    start = torch.where(swap[..., None], p2, p1)
    end = torch.where(swap[..., None], p1, p2)
    dx, dy = end[..., 0] - start[..., 0], end[..., 1] - start[..., 1]
    sy = torch.where(dy < 0, -1, 1)
    steep = dy.abs() > dx
    major, minor = torch.where(steep, dy.abs(), dx), torch.where(steep, dx, dy.abs())
    # k-th pixel along the major axis; Bresenham's minor offset (err0 = D - 2d, step on err < 0)
    # is the smallest m with 2 D m >= 2 d k - D, i.e. floor((2 d k + D - 1) / (2 D))
    k = torch.where(steep, (q[..., 1] - start[..., 1]) * sy, q[..., 0] - start[..., 0])
    m = torch.div(2 * minor * k + major - 1, (2 * major).clamp_min(1), rounding_mode="floor")
    m = torch.where(major == 0, 0, m)
    off_minor = torch.where(steep, q[..., 0] - start[..., 0], (q[..., 1] - start[..., 1]) * sy)
    return visible & (k >= 0) & (k <= major) & (off_minor == m)


def fill_poly_covers(corners: Tensor, q: Tensor, width: int, height: int) -> Tensor:
    """(...) bool: pixel q (..., 2) int64 (x, y), inside the image, is set by OpenCV 4.7's
    ``cv2.fillPoly(img, [corners], 1)`` (``LINE_8``, shift 0) of the integer quad ``corners``
    (..., 4, 2) int64 (x, y) on a ``height x width`` image; corners and q broadcast."""
    p0, p1 = corners.roll(1, dims=-2), corners  # edge i: vertex i - 1 -> vertex i
    on_outline = _on_line(p0, p1, q[..., None, :], width, height).any(-1)
    down = p0[..., 1] <= p1[..., 1]  # edge from its top (smaller y) to its bottom vertex
    top, bot = torch.where(down[..., None], p0, p1), torch.where(down[..., None], p1, p0)
    y0, y1 = top[..., 1], bot[..., 1]
    dx = _trunc_div((bot[..., 0] - top[..., 0]) << _FIX, y1 - y0)
    y = q[..., 1:2]
    active = (y0 != y1) & (y0 <= y) & (y < y1)  # (..., 4)
    x = (top[..., 0] << _FIX) + (y - y0) * dx
    xs = torch.where(active, x, torch.iinfo(torch.int64).max).sort(dim=-1).values
    n_active = active.sum(-1)
    qx = q[..., 0] << _FIX
    in_pair = lambda a, b: (xs[..., a] <= qx) & (qx <= xs[..., b])  # noqa: E731 ceil(a) <= q <= floor(b)
    in_span = ((n_active >= 2) & in_pair(0, 1)) | ((n_active >= 4) & in_pair(2, 3))
    return on_outline | in_span


def grid_collisions(
    ego_xy: Tensor,
    agent_box: Tensor,
    agent_future: Tensor,
    agent_valid: Tensor,
    agent_class: Tensor,
    ego_length: float,
    ego_width: float,
    grid: VADGrid | None = None,
) -> Tensor:
    """(B, T) bool: VAD's grid collision of the ego footprint placed at ``ego_xy`` (B, T, 2) with
    the drawn GT agents at each step. agent_box (B, A, 5) (length / width in columns 2, 3);
    agent_future (B, A, T, 3) x, y, yaw per step; agent_valid (B, A, T) bool; agent_class (B, A)."""
    grid = grid or VADGrid()
    n = grid.size
    rows, cols = footprint_grid_cells(ego_xy, footprint_cells(ego_length, ego_width, grid), grid)
    q = torch.stack([cols, rows], dim=-1)  # (B, T, N, 2) pixels (x = column, y = row)
    drawn = torch.isin(agent_class.long(), torch.tensor(VAD_DRAWN_CLASSES, device=agent_class.device))
    valid = (agent_valid.bool() & drawn[..., None]).transpose(1, 2)  # (B, T, A)
    corners = agent_corner_pixels(agent_box, agent_future, grid).transpose(1, 2)  # (B, T, A, 4, 2)
    # fillPoly never leaves the corners' bounding box: only agents whose box meets the
    # footprint's are tested cell by cell
    lo, hi = corners.amin(dim=-2), corners.amax(dim=-2)  # (B, T, A, 2)
    q_lo, q_hi = q.amin(dim=-2)[:, :, None], q.amax(dim=-2)[:, :, None]  # (B, T, 1, 2)
    near = valid & ((lo <= q_hi) & (hi >= q_lo)).all(dim=-1)
    b, t, a = near.nonzero(as_tuple=True)
    covers = fill_poly_covers(corners[b, t, a][:, None], q[b, t], n, n).any(dim=-1)  # (K,)
    hits = torch.zeros(near.shape[:2], dtype=torch.long, device=q.device)
    hits.index_put_((b, t), covers.long(), accumulate=True)
    return hits > 0
