"""Heading error of the plan (degrees): against the navigation path and against the GT headings.

* ``heading_err_deg``: for each waypoint of the plan that moved (:func:`waypoint_moves`), the
  absolute wrapped difference between the plan heading (:func:`plan_headings`) and the tangent
  direction of the **reference navigation path** at its point nearest to the waypoint (the
  direction of the nearest path segment; on a tie, the earlier segment). The reference path is an
  explicit argument: the evaluation passes the CLEAN path, so a plan made from a perturbed path is
  judged against the clean one.
* ``heading_err_gt_deg``: the same difference against the GT heading (yaw of ``ego_future``) at
  the same step.

Per sample the mean over its moved waypoints, then the mean over samples (samples whose plan
never moves are left out). Only samples with a full 3 s GT future count; NaN when none.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torchmetrics import Metric

from ntt.metrics.planning import HEADING_MIN_STEP, full_future, plan_headings, waypoint_moves

MIN_SEGMENT = 1e-6  # m, path segments shorter than this have no direction and are skipped


def wrap(a: Tensor) -> Tensor:
    """Angles (radians) wrapped to (-pi, pi] (torch twin of :func:`ntt.frames.wrap_angle`)."""
    return math.pi - torch.remainder(math.pi - a, 2 * math.pi)


def nearest_tangent(points: Tensor, path: Tensor) -> Tensor:
    """(B, T) direction (rad) of the segment of ``path`` (B, P, 2) nearest to each of ``points``
    (B, T, 2). Raises ValueError when a path has no segment longer than ``MIN_SEGMENT``."""
    a, d = path[:, :-1].double(), (path[:, 1:] - path[:, :-1]).double()  # (B, S, 2)
    len2 = (d**2).sum(-1)
    ok = len2 > MIN_SEGMENT**2
    if not ok.any(dim=1).all():
        raise ValueError("reference path with no segment longer than 1e-6 m: it has no direction")
    rel = points.double()[:, :, None] - a[:, None]  # (B, T, S, 2)
    t = ((rel * d[:, None]).sum(-1) / len2.clamp_min(MIN_SEGMENT**2)[:, None]).clamp(0.0, 1.0)
    dist2 = ((rel - t[..., None] * d[:, None]) ** 2).sum(-1)
    nearest = dist2.masked_fill(~ok[:, None], torch.inf).argmin(dim=-1)  # (B, T)
    heading = torch.atan2(d[..., 1], d[..., 0])  # (B, S)
    return heading.gather(1, nearest)


class HeadingError(Metric):
    """``heading_err_deg`` (vs the reference path) and ``heading_err_gt_deg`` (vs the GT headings).

    ``update(plan (B, 6, 2), gt (B, 6, 3), gt_mask (B, 6), reference_path (B, P, 2), where (B,) |
    None)``; ``min_step`` (m, default :data:`~ntt.metrics.planning.HEADING_MIN_STEP`) is the move
    below which a waypoint keeps the previous heading and is not scored (as :func:`plan_headings`).
    """

    full_state_update = False

    def __init__(self, min_step: float = HEADING_MIN_STEP, **kwargs) -> None:
        super().__init__(**kwargs)
        self.min_step = min_step
        for name in ("sum_path", "sum_gt", "count"):
            self.add_state(name, default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(
        self, plan: Tensor, gt: Tensor, gt_mask: Tensor, reference_path: Tensor, where: Tensor | None = None
    ) -> None:
        keep = full_future(gt_mask, where)
        pl = plan[keep, :, :2]
        moved = waypoint_moves(pl, self.min_step)
        heading = plan_headings(pl, self.min_step).double()
        n = moved.sum(dim=1)
        has = n > 0
        for state, target in (
            ("sum_path", nearest_tangent(pl, reference_path[keep])),
            ("sum_gt", gt[keep, :, 2].double()),
        ):
            err = torch.rad2deg(wrap(heading - target).abs()) * moved
            setattr(self, state, getattr(self, state) + (err[has].sum(dim=1) / n[has]).sum())
        self.count += has.sum()

    def compute(self) -> dict[str, Tensor]:
        c = torch.where(self.count > 0, self.count, torch.nan)
        return {
            "heading_err_deg": (self.sum_path / c).float(),
            "heading_err_gt_deg": (self.sum_gt / c).float(),
        }
