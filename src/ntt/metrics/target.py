"""Target-point metrics for planners that output ``target_point`` (B, 2) (NTT, target_*).

* ``target_err`` (m): mean over samples of ||target_point - GT end point|| (``ego_future[:, -1, :2]``,
  the 3 s waypoint the target loss labels);
* ``target_miss`` (%): share of samples whose error exceeds ``miss_m`` (default 2 m).

Only samples with a full 3 s GT future count; NaN when none. States are sums.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric

from ntt.metrics.planning import full_future


class TargetError(Metric):
    """``target_err`` (m) and ``target_miss`` (%). ``update(target_point (B, 2), gt (B, 6, >=2),
    gt_mask (B, 6), where (B,) | None)``."""

    full_state_update = False

    def __init__(self, miss_m: float = 2.0, **kwargs) -> None:
        super().__init__(**kwargs)
        if miss_m <= 0:
            raise ValueError(f"target miss threshold must be > 0 m, got {miss_m}")
        self.miss_m = miss_m
        for name in ("sum_err", "misses", "count"):
            self.add_state(name, default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, target_point: Tensor, gt: Tensor, gt_mask: Tensor, where: Tensor | None = None) -> None:
        keep = full_future(gt_mask, where)
        err = (target_point[keep, :2] - gt[keep, -1, :2]).double().norm(dim=-1)
        self.sum_err += err.sum()
        self.misses += (err > self.miss_m).sum()
        self.count += keep.sum()

    def compute(self) -> dict[str, Tensor]:
        c = torch.where(self.count > 0, self.count, torch.nan)
        return {"target_err": (self.sum_err / c).float(), "target_miss": (100.0 * self.misses / c).float()}
