"""Off-road rates of the plan at 1 / 2 / 3 s, two definitions (percent; see NTT_METHOD.md s. 7).

* ``offroad_{1,2,3}s`` (raster): per sample, the fraction of the waypoints up to t that lie on a
  non-drivable cell of the GT drivable raster (``batch['raster'][:, 0] < 0.5``; ego-frame raster
  of :mod:`ntt.frames`: row 0 = front edge, column 0 = left edge). A step counts only when both the
  plan and the GT waypoints lie inside the raster and the GT waypoint is on drivable area (a GT
  already off the drivable area says the raster is wrong there, not the plan); samples with no
  counted step are left out.
* ``boundary_cross_{1,2,3}s`` (vector map): the share of samples whose plan polyline (the ego
  origin, then the waypoints up to t) crosses a GT road boundary segment (``map_class`` 1, valid
  in ``map_mask``), among the samples whose GT polyline up to t crosses none. "Crosses" is a
  proper crossing: the two segments' interiors intersect (touching or collinear overlap does not
  count, nor does a waypoint that does not move).

``*_avg`` is the mean over the three horizons. Only samples with a full 3 s GT future count (as
every planning metric); NaN when nothing was counted. States are sums (they sync by sum).
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE, RASTER_RES
from ntt.metrics.planning import HORIZONS_S, STEPS_PER_SECOND, full_future
from ntt.vocabulary import BOUNDARY

DRIVABLE_THRESHOLD = 0.5  # a raster cell is drivable when channel 0 >= this


def raster_values(
    xy: Tensor, raster: Tensor, x_max: float, y_max: float, res: float
) -> tuple[Tensor, Tensor]:
    """(value, inside), each (B, T): the cell of ``raster`` (B, H, W) under each point ``xy``
    (B, T, 2) (ego frame, m; cell ``i = floor((x_max - x) / res)``, ``j = floor((y_max - y) / res)``)
    and whether the point lies inside the raster (value 0 where not)."""
    B, H, W = raster.shape
    i = torch.floor((x_max - xy[..., 0].double()) / res).long()
    j = torch.floor((y_max - xy[..., 1].double()) / res).long()
    inside = (i >= 0) & (i < H) & (j >= 0) & (j < W)
    flat = (i.clamp(0, H - 1) * W + j.clamp(0, W - 1)).flatten(1)  # (B, T)
    value = raster.flatten(1).gather(1, flat).view_as(i)
    return torch.where(inside, value, torch.zeros_like(value)), inside


def _cross(o: Tensor, a: Tensor, b: Tensor) -> Tensor:
    """z of (a - o) x (b - o), broadcast over leading dims (..., 2) -> (...)."""
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def path_crosses_segments(path: Tensor, seg_a: Tensor, seg_b: Tensor, seg_valid: Tensor) -> Tensor:
    """(B, T) bool: segment t of the polyline origin -> ``path`` (B, T, 2) properly crosses any valid
    segment ``seg_a -> seg_b`` (B, S, 2) (``seg_valid`` (B, S) bool)."""
    path = path.double()
    p = torch.cat([torch.zeros_like(path[:, :1]), path[:, :-1]], dim=1)[:, :, None]  # (B, T, 1, 2)
    q = path[:, :, None]
    r, s = seg_a.double()[:, None], seg_b.double()[:, None]  # (B, 1, S, 2)
    straddle_rs = _cross(p, q, r) * _cross(p, q, s) < 0
    straddle_pq = _cross(r, s, p) * _cross(r, s, q) < 0
    return (straddle_rs & straddle_pq & seg_valid.bool()[:, None]).any(dim=-1)


class OffRoad(Metric):
    """Off-road rates (%) ``offroad_*`` (drivable raster) and ``boundary_cross_*`` (GT boundaries).

    ``update(plan (B, 6, 2), gt (B, 6, >=2), gt_mask (B, 6), drivable (B, H, W) (raster channel 0,
    float in [0, 1] or uint8 0 / 255), map_points (B, M, P, 2), map_class (B, M), map_mask (B, M),
    where (B,) | None)``. The raster geometry (``x_range``, ``y_range`` m, ``res`` m per cell)
    defaults to :mod:`ntt.frames` and must match the raster's shape.
    """

    full_state_update = False

    def __init__(
        self,
        x_range: tuple[float, float] = BEV_X_RANGE,
        y_range: tuple[float, float] = BEV_Y_RANGE,
        res: float = RASTER_RES,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        self.shape = (round((x_range[1] - x_range[0]) / res), round((y_range[1] - y_range[0]) / res))
        if res <= 0 or min(self.shape) <= 0:
            raise ValueError(f"bad raster geometry: x {x_range}, y {y_range}, res {res}")
        self.x_max, self.y_max, self.res = float(x_range[1]), float(y_range[1]), float(res)
        n = len(HORIZONS_S)
        for name in ("offroad_sum", "offroad_count", "cross_hits", "cross_count"):
            self.add_state(name, default=torch.zeros(n, dtype=torch.float64), dist_reduce_fx="sum")

    def update(
        self,
        plan: Tensor,
        gt: Tensor,
        gt_mask: Tensor,
        drivable: Tensor,
        map_points: Tensor,
        map_class: Tensor,
        map_mask: Tensor,
        where: Tensor | None = None,
    ) -> None:
        if tuple(drivable.shape[-2:]) != self.shape:
            raise ValueError(f"drivable raster {tuple(drivable.shape)} does not match the grid {self.shape}")
        keep = full_future(gt_mask, where)
        pl, gl = plan[keep, :, :2], gt[keep, :, :2]
        geo = (self.x_max, self.y_max, self.res)
        raster = drivable[keep].float()
        plan_val, plan_in = raster_values(pl, raster, *geo)
        gt_val, gt_in = raster_values(gl, raster, *geo)
        counted = plan_in & gt_in & (gt_val >= DRIVABLE_THRESHOLD)
        off = counted & (plan_val < DRIVABLE_THRESHOLD)

        pts = map_points[keep]
        seg_valid = ((map_class[keep] == BOUNDARY) & map_mask[keep].bool())[..., None]
        seg_valid = seg_valid.expand(-1, -1, pts.shape[2] - 1).flatten(1)
        seg_a, seg_b = pts[:, :, :-1].flatten(1, 2), pts[:, :, 1:].flatten(1, 2)
        plan_cross = path_crosses_segments(pl, seg_a, seg_b, seg_valid)
        gt_cross = path_crosses_segments(gl, seg_a, seg_b, seg_valid)
        for i, h in enumerate(HORIZONS_S):
            k = h * STEPS_PER_SECOND
            n = counted[:, :k].sum(dim=1)
            has = n > 0
            self.offroad_sum[i] += (off[has, :k].sum(dim=1).double() / n[has]).sum()
            self.offroad_count[i] += has.sum()
            clean = ~gt_cross[:, :k].any(dim=1)
            self.cross_hits[i] += (plan_cross[:, :k].any(dim=1) & clean).sum()
            self.cross_count[i] += clean.sum()

    def compute(self) -> dict[str, Tensor]:
        out = {}
        for name, num, den in (
            ("offroad", self.offroad_sum, self.offroad_count),
            ("boundary_cross", self.cross_hits, self.cross_count),
        ):
            rate = 100.0 * num / torch.where(den > 0, den, torch.nan)
            out.update({f"{name}_{h}s": rate[i].float() for i, h in enumerate(HORIZONS_S)})
            out[f"{name}_avg"] = rate.mean().float()
        return out
