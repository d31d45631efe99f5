"""VAD / ST-P3 occupancy-grid collision (``PlanningMetric.evaluate_single_coll``), vectorized.

VAD checks the planned ego footprint against a bird's-eye occupancy grid of the ground-truth
agents at each future step. This module reproduces its geometry exactly, with the grid centred
on the ego at t0 (ego frame here: x forward, y left; VAD's LiDAR frame is x right, y forward, so
VAD's row axis is our x and its column axis our -y):

* **Grid** (:class:`VADGrid`): ``n x n`` cells of ``res`` m over ``[-R, R]`` (VAD: R = 50 m,
  res = 0.5 m, n = 200). Cell (row ``i``, column ``j``) stands for the point
  ``x = R - res * i``, ``y = R - res * j``: VAD draws the agent boxes with ``cv2.fillPoly`` at
  ``(X + R) / res`` (columns) and ``(R - Y) / res`` (rows), integer pixels being the cell
  points. A cell is **occupied** when that point lies inside (or on the edge of) a GT agent box
  rotated by the agent's yaw (VAD rounds the box corners to whole cells before filling; the
  exact point-in-box test differs from it only at box edges).
* **Footprint** (:func:`footprint_cells`): the ego rectangle, ``length`` along x shifted
  ``shift`` = 0.5 m forward and ``width`` along y, **never rotated**, rasterized once in VAD's
  index space ``(p - (-R + res / 2)) / res``: the integer cells ``(rr, cc)`` inside or on the
  rectangle (as ``skimage.draw.polygon``).
* **Placement** (:func:`footprint_grid_cells`): at waypoint ``(x, y)`` the footprint cells are
  ``row = int(n - (x / res + rr))`` and ``col = int(-y / res + cc)``, where ``int`` truncates
  toward zero (numpy ``astype(np.int32)``), then both are **clipped** to ``[0, n - 1]``: footprint
  cells beyond the grid are piled onto its border cells (VAD does the same). Because the
  truncated sums are positive inside the grid, the truncation acts as a floor there: a waypoint
  0.3 m left (``-y / res = -0.6``) moves the footprint one column, 0.3 m right does not.
* A step **collides** when any placed footprint cell is occupied at that step.

Differences from VAD's evaluation left on purpose (shared with ``mode="box"``, see
:mod:`ntt.metrics.planning`): the rate is over the counted (GT-collision-free) steps, where VAD
divides its hits by all steps up to t; every valid GT agent is drawn, where VAD draws nuScenes
vehicles and pedestrians only (no barriers / cones).

Only the occupancy of the placed footprint cells is needed, so the grid is never built: each
placed cell's point is tested against every valid agent box, one tensor op for the whole batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

_EDGE_EPS = 1e-9  # inclusive-edge tolerance when rasterizing the footprint (cell units)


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


def cell_points(rows: Tensor, cols: Tensor, grid: VADGrid) -> Tensor:
    """Ego-frame points (..., 2) (m, float64) that grid cells (rows, cols) stand for."""
    return torch.stack(
        [grid.half_range - grid.res * rows.double(), grid.half_range - grid.res * cols.double()], -1
    )


def points_in_agent_boxes(
    points: Tensor, agent_box: Tensor, agent_future: Tensor, agent_valid: Tensor
) -> Tensor:
    """(B, T, N) bool: point ``points[b, t, k]`` (B, T, N, 2) lies inside or on the edge of a valid
    GT agent box at step t. agent_box (B, A, 5) gives length / width (columns 2, 3); agent_future
    (B, A, T, 3) x, y, yaw per step; agent_valid (B, A, T) bool."""
    fut = agent_future.double()
    d = points.double()[:, None] - fut[..., None, :2]  # (B, A, T, N, 2)
    c, s = fut[..., 2:3].cos(), fut[..., 2:3].sin()  # (B, A, T, 1)
    lx = c * d[..., 0] + s * d[..., 1]  # box frame
    ly = -s * d[..., 0] + c * d[..., 1]
    half = agent_box[..., 2:4].double()[:, :, None, None, :] / 2  # (B, A, 1, 1, 2)
    inside = (lx.abs() <= half[..., 0]) & (ly.abs() <= half[..., 1]) & agent_valid.bool()[..., None]
    return inside.any(dim=1)


def grid_collisions(
    ego_xy: Tensor,
    agent_box: Tensor,
    agent_future: Tensor,
    agent_valid: Tensor,
    ego_length: float,
    ego_width: float,
    grid: VADGrid | None = None,
) -> Tensor:
    """(B, T) bool: VAD's grid collision of the ego footprint placed at ``ego_xy`` (B, T, 2) with
    the GT agents at each step (agent arguments as :func:`points_in_agent_boxes`)."""
    grid = grid or VADGrid()
    rows, cols = footprint_grid_cells(ego_xy, footprint_cells(ego_length, ego_width, grid), grid)
    return points_in_agent_boxes(cell_points(rows, cols, grid), agent_box, agent_future, agent_valid).any(
        dim=-1
    )
