"""Exit metrics of decision samples (``batch['decision']``, :mod:`ntt.sample.decision`): which
exit of the junction ahead a plan ends in, and whether that is the exit of the route.

**The exit of a plan** (:func:`plan_exits`): the distance from the plan's last waypoint (3 s) to
an exit is the smallest distance from that point to a segment of one of the exit's lanes
(``exit_lanes`` (B, K, P, 2), each lane's exit ``exit_lane_exit`` (B, K), ``exit_lane_mask``
(B, K)). The plan's exit is the nearest exit, or **none** when that distance exceeds
``radius_m`` (the plan ends on no exit lane) or the second-nearest exit is less than
``separation_m`` farther (the plan ends where the exits' lanes have not parted yet).

Keys (only samples with a full 3 s future count, as for the planning metrics):

* ``exit_match`` (%): of the decision samples, those whose plan exit is the route's (exit 0);
* ``exit_none`` (%): of the decision samples, those whose plan ends in no exit;
* ``exit_match_decided`` (%): of the decision samples whose ground-truth 3 s end point lies in
  the route's exit by the same rule, those whose plan exit is the route's: ``exit_match`` without
  the samples where even the GT ends before the exits part (derived from the GT future: an
  evaluation subset, never a model input). Only when ``update`` gets the GT (``gt``);
* ``exit_swap_follow`` (%): of the decision samples whose navigation path was swapped for
  another exit's (``nav_exit`` (B,) int64 > 0, :func:`ntt.planning.nav_perturb.swap_exit`),
  those whose plan exit is the swapped-in exit; only where a path was swapped (the key is left
  out otherwise, so that evaluations without the swap, training validation among them, do not
  log a value that cannot exist).

States are sums.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric

from ntt.metrics.planning import full_future
from ntt.planning.polyline import project_points

NONE = -1  # plan_exits' value for a plan that ends in no exit


def plan_exits(
    end: Tensor, lanes: Tensor, lane_exit: Tensor, lane_mask: Tensor, radius_m: float, separation_m: float
) -> Tensor:
    """The exit (B,) int64 of plans ending at ``end`` (B, 2), or :data:`NONE` (module docstring);
    lanes (B, K, P >= 2, 2), lane_exit (B, K) int64, lane_mask (B, K) bool."""
    b, k, p, _ = lanes.shape
    dist = project_points(lanes.reshape(b * k, p, 2), end.repeat_interleave(k, dim=0)[:, None])[0]
    dist = dist.view(b, k).masked_fill(~lane_mask.bool(), torch.inf)
    exits = max(int(lane_exit.max()) + 1 if lane_exit.numel() else 1, 2)
    per_exit = torch.full((b, exits), torch.inf, dtype=dist.dtype, device=dist.device)
    per_exit = per_exit.scatter_reduce(1, lane_exit.long().clamp_min(0), dist, reduce="amin")
    near, which = per_exit.topk(2, dim=1, largest=False)
    ok = (near[:, 0] <= radius_m) & (near[:, 1] - near[:, 0] >= separation_m)
    return torch.where(ok, which[:, 0], NONE)


class ExitMatch(Metric):
    """``exit_match``, ``exit_none``, ``exit_match_decided``, ``exit_swap_follow`` (%).
    ``update(plan (B, 6, 2), gt_mask (B, 6), decision (B,) bool, exit_lanes (B, K, P, 2),
    exit_lane_exit (B, K), exit_lane_mask (B, K), nav_exit (B,) int64 | None (None: every path is
    the route's), where (B,) | None, gt (B, 6, >= 2) | None (None: no exit_match_decided))``."""

    full_state_update = False

    def __init__(self, radius_m: float = 2.5, separation_m: float = 1.0, **kwargs) -> None:
        super().__init__(**kwargs)
        if radius_m <= 0 or separation_m < 0:
            raise ValueError(f"exit radius must be > 0 and separation >= 0 m, got {radius_m}, {separation_m}")
        self.radius_m, self.separation_m = radius_m, separation_m
        states = ("matches", "nones", "count", "follows", "swapped")
        states += ("decided_matches", "decided", "gt_updates")
        for name in states:
            self.add_state(name, default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(
        self,
        plan: Tensor,
        gt_mask: Tensor,
        decision: Tensor,
        exit_lanes: Tensor,
        exit_lane_exit: Tensor,
        exit_lane_mask: Tensor,
        nav_exit: Tensor | None = None,
        where: Tensor | None = None,
        gt: Tensor | None = None,
    ) -> None:
        keep = full_future(gt_mask, where) & decision.bool()
        junction = (
            exit_lanes[keep],
            exit_lane_exit[keep],
            exit_lane_mask[keep],
            self.radius_m,
            self.separation_m,
        )
        exits = plan_exits(plan[keep, -1, :2], *junction)
        if gt is not None:
            decided = plan_exits(gt[keep, -1, :2], *junction) == 0
            self.decided += decided.sum()
            self.decided_matches += (decided & (exits == 0)).sum()
            self.gt_updates += 1
        shown = torch.zeros_like(exits) if nav_exit is None else nav_exit[keep].long()
        self.matches += (exits == 0).sum()
        self.nones += (exits == NONE).sum()
        self.count += keep.sum()
        self.follows += ((exits == shown) & (shown > 0)).sum()
        self.swapped += (shown > 0).sum()

    def compute(self) -> dict[str, Tensor]:
        c = torch.where(self.count > 0, self.count, torch.nan)
        out = {
            "exit_match": (100.0 * self.matches / c).float(),
            "exit_none": (100.0 * self.nones / c).float(),
        }
        if self.gt_updates > 0:
            d = torch.where(self.decided > 0, self.decided, torch.nan)
            out["exit_match_decided"] = (100.0 * self.decided_matches / d).float()
        if self.swapped > 0:
            out["exit_swap_follow"] = (100.0 * self.follows / self.swapped).float()
        return out
