"""L_plan (NTT_METHOD.md section 6, VAD's design): constraints against the **predicted** agents
and map, plus L1 imitation. L_plan = 1.0 L_col + 1.0 L_bd + 0.5 L_dir + 1.0 L_reg (the weights
are constructor args; each term returns ``{name: weight * loss}``).

Reduction (all four): the per-step penalty is summed over the valid steps
(``batch['ego_future_mask']``) and averaged over the samples with at least one valid step.
Predictions count when their class probability (softmax without the no-object column) is
>= ``score_threshold``. ``detach_perception`` (default True) stops these losses from moving the
perception outputs (VAD does not detach agents; the planner should avoid agents, not push
them away). With no qualifying agent / map element every term is exactly 0 and finite.
The plan ``outputs['plan']`` (B, k, 2) holds absolute ego-frame waypoints; the ego is at the
origin before step 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import torch
from torch import Tensor

from ntt.losses.base import LossTerm
from ntt.model.planner.base import class_probabilities
from ntt.vocabulary import BOUNDARY, DIVIDER, VEHICLE


def reduce_steps(per_step: Tensor, step_mask: Tensor) -> Tensor:
    """per_step (B, T), step_mask (B, T) bool -> sum over valid steps, mean over valid samples."""
    valid = step_mask.any(dim=-1)
    return torch.where(step_mask, per_step, 0.0).sum() / valid.sum().clamp_min(1)


def plan_segments(plan: Tensor) -> tuple[Tensor, Tensor]:
    """Segment starts and ends (B, k, 2) of the plan, the first starting at the origin."""
    return torch.cat([torch.zeros_like(plan[:, :1]), plan[:, :-1]], dim=1), plan


def polyline_segments(points: Tensor, valid: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Polylines (B, L, P, 2) with valid (B, L) -> starts, ends (B, L * (P - 1), 2) and their mask."""
    n = points.shape[2] - 1
    return (points[:, :, :-1].flatten(1, 2), points[:, :, 1:].flatten(1, 2),
            valid[:, :, None].expand(-1, -1, n).flatten(1, 2))  # fmt: skip


def compact_polylines(points: Tensor, keep: Tensor) -> tuple[Tensor, Tensor]:
    """Move each sample's kept polylines to the front and drop the slots no sample keeps:
    points (B, L, P, 2), keep (B, L) bool -> (B, L', P, 2), (B, L') with L' = the largest
    per-sample count (at least 1). The kept polylines and their order are unchanged, so every
    masked reduction over them gives the same result, on ~L / L' times fewer segments.
    (One host sync for L'.)"""
    count = int(keep.sum(dim=1).max()) if keep.numel() else 0
    order = keep.to(torch.uint8).argsort(dim=1, descending=True, stable=True)[:, : max(count, 1)]
    index = order[:, :, None, None].expand(-1, -1, *points.shape[2:])
    return points.gather(1, index), keep.gather(1, order)


def point_segment_distance(points: Tensor, starts: Tensor, ends: Tensor, eps: float = 1e-12) -> Tensor:
    """Distances (B, T, S) from points (B, T, 2) to segments starts / ends (B, S, 2) (meters)."""
    ab = (ends - starts)[:, None]  # (B, 1, S, 2)
    ap = points[:, :, None] - starts[:, None]  # (B, T, S, 2)
    t = ((ap * ab).sum(-1) / (ab * ab).sum(-1).clamp_min(eps)).clamp(0.0, 1.0)
    return ((ap - t[..., None] * ab) ** 2).sum(-1).add(eps).sqrt()


def segments_intersect(a0: Tensor, a1: Tensor, b0: Tensor, b1: Tensor) -> Tensor:
    """Whether segments a (B, T, 2) and b (B, S, 2) cross: (B, T, S) bool (parallel -> False)."""
    da, db = (a1 - a0)[:, :, None], (b1 - b0)[:, None]
    w = b0[:, None] - a0[:, :, None]
    det = da[..., 0] * db[..., 1] - da[..., 1] * db[..., 0]
    safe = torch.where(det == 0, torch.ones_like(det), det)
    ta = (w[..., 0] * db[..., 1] - w[..., 1] * db[..., 0]) / safe
    tb = (w[..., 0] * da[..., 1] - w[..., 1] * da[..., 0]) / safe
    return (det != 0) & (ta >= 0) & (ta <= 1) & (tb >= 0) & (tb <= 1)


def masked_min(values: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    """Min and argmin over the last dim of the valid entries; +inf (index 0) when none is valid."""
    padded = torch.cat(
        [values.masked_fill(~mask, math.inf), values.new_full((*values.shape[:-1], 1), math.inf)], -1
    )
    best, index = padded.min(dim=-1)
    return best, index.clamp_max(max(values.shape[-1] - 1, 0))


class _PlanTerm(LossTerm):
    def __init__(self, weight: float, score_threshold: float, detach_perception: bool):
        super().__init__()
        if not 0.0 <= score_threshold <= 1.0:
            raise ValueError(f"score_threshold must lie in [0, 1], got {score_threshold}")
        self.weight, self.score_threshold, self.detach_perception = weight, score_threshold, detach_perception

    def _perception(self, t: Tensor) -> Tensor:
        return t.detach() if self.detach_perception else t

    def _map_segments(self, outputs: dict[str, Tensor], cls: int) -> tuple[Tensor, Tensor, Tensor]:
        keep = class_probabilities(outputs["map_logits"].detach())[..., cls] >= self.score_threshold
        return polyline_segments(*compact_polylines(self._perception(outputs["map_points"]), keep))

    def _result(self, per_step: Tensor, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        return {self.name: self.weight * reduce_steps(per_step, batch["ego_future_mask"])}


class PlanCollisionLoss(_PlanTerm):
    """Keep the plan away from the predicted agents' futures (top-scoring motion mode) of
    agents whose top class is in ``agent_classes`` with probability >= ``score_threshold``.

    mode="distance" (default, NTT_METHOD.md): per step max(0, alpha - d), d = distance to the
    nearest such agent at that step. mode="lateral_longitudinal" (VAD's code): among the agents
    within ``alpha`` at that step, max(0, lateral - min |dy|) + max(0, longitudinal - min |dx|).
    Args: weight 1.0, alpha 3.0 m, lateral 1.5 m, longitudinal 3.0 m, score_threshold 0.5,
    agent_classes (vehicle,), detach_perception True.
    """

    name = "plan_col"

    def __init__(
        self,
        weight: float = 1.0,
        alpha: float = 3.0,
        mode: Literal["distance", "lateral_longitudinal"] = "distance",
        lateral: float = 1.5,
        longitudinal: float = 3.0,
        score_threshold: float = 0.5,
        agent_classes: Sequence[int] = (VEHICLE,),
        detach_perception: bool = True,
    ):
        super().__init__(weight, score_threshold, detach_perception)
        if mode not in ("distance", "lateral_longitudinal"):
            raise ValueError(
                f"PlanCollisionLoss mode must be 'distance' or 'lateral_longitudinal', got {mode!r}"
            )
        self.alpha, self.mode, self.lateral, self.longitudinal = alpha, mode, lateral, longitudinal
        self.agent_classes = tuple(int(c) for c in agent_classes)

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        plan = outputs["plan"]
        score, cls = class_probabilities(outputs["agent_logits"].detach()).max(dim=-1)
        keep = (score >= self.score_threshold) & torch.isin(
            cls, torch.tensor(self.agent_classes, device=cls.device)
        )
        modes = self._perception(outputs["motion_modes"])  # (B, A, M, T, 2)
        best = outputs["motion_scores"].detach().argmax(dim=-1)  # (B, A)
        index = best[:, :, None, None, None].expand(-1, -1, 1, *modes.shape[3:])
        future = modes.gather(2, index).squeeze(2).transpose(1, 2)  # (B, T, A, 2)
        delta = plan[:, :, None] - future
        dist = (delta**2).sum(-1).add(1e-12).sqrt()  # (B, T, A)
        near = keep[:, None].expand_as(dist)
        if self.mode == "distance":
            per_step = torch.relu(self.alpha - masked_min(dist, near)[0])
        else:
            near = near & (dist <= self.alpha)
            per_step = torch.relu(self.lateral - masked_min(delta[..., 1].abs(), near)[0]) + torch.relu(
                self.longitudinal - masked_min(delta[..., 0].abs(), near)[0]
            )
        return self._result(per_step, batch)


class PlanBoundaryLoss(_PlanTerm):
    """Keep the plan inside the predicted road boundaries: per step max(0, alpha - d), d = the
    distance from the waypoint to the nearest boundary segment. With ``stop_after_crossing``
    (VAD) the steps from the first plan segment that crosses a boundary onwards are zeroed.
    Args: weight 1.0, alpha 1.0 m, score_threshold 0.5, boundary_class 1, stop_after_crossing
    True, detach_perception True.
    """

    name = "plan_bd"

    def __init__(
        self,
        weight: float = 1.0,
        alpha: float = 1.0,
        score_threshold: float = 0.5,
        boundary_class: int = BOUNDARY,
        stop_after_crossing: bool = True,
        detach_perception: bool = True,
    ):
        super().__init__(weight, score_threshold, detach_perception)
        self.alpha, self.boundary_class, self.stop_after_crossing = alpha, boundary_class, stop_after_crossing

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        plan = outputs["plan"]
        starts, ends, valid = self._map_segments(outputs, self.boundary_class)
        dist = point_segment_distance(plan, starts, ends)
        per_step = torch.relu(self.alpha - masked_min(dist, valid[:, None].expand_as(dist))[0])
        if self.stop_after_crossing:
            a0, a1 = plan_segments(plan.detach())
            crossing = (segments_intersect(a0, a1, starts.detach(), ends.detach()) & valid[:, None]).any(-1)
            per_step = torch.where(crossing.cumsum(dim=1) > 0, 0.0, per_step)
        return self._result(per_step, batch)


class PlanDirectionLoss(_PlanTerm):
    """Align the plan's heading with the nearest predicted lane divider: per step |angle between
    the step direction (w_t - w_{t-1}, w_0 = origin) and the nearest divider segment| wrapped to
    [0, pi/2] (a divider has no driving direction). Ignored where no divider lies within
    ``max_distance``, where the step is shorter than ``min_step``, and for the whole plan when
    its end point is within ``min_motion`` of the origin (VAD: the ego barely moves).
    Args: weight 0.5, max_distance 2.0 m, min_motion 1.0 m, min_step 1e-3 m, score_threshold
    0.5, divider_class 0, detach_perception True.
    """

    name = "plan_dir"

    def __init__(
        self,
        weight: float = 0.5,
        max_distance: float = 2.0,
        min_motion: float = 1.0,
        min_step: float = 1e-3,
        score_threshold: float = 0.5,
        divider_class: int = DIVIDER,
        detach_perception: bool = True,
    ):
        super().__init__(weight, score_threshold, detach_perception)
        self.max_distance, self.min_motion, self.min_step = max_distance, min_motion, min_step
        self.divider_class = divider_class

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        plan = outputs["plan"]
        starts, ends, valid = self._map_segments(outputs, self.divider_class)
        dist = point_segment_distance(plan, starts, ends)
        nearest, index = masked_min(dist, valid[:, None].expand_as(dist))
        seg = (
            (ends - starts).gather(1, index[..., None].expand(-1, -1, 2))
            if starts.shape[1]
            else torch.zeros_like(plan)
        )
        a0, a1 = plan_segments(plan)
        step = a1 - a0
        used = (nearest <= self.max_distance) & (step.detach().norm(dim=-1) >= self.min_step)
        used &= seg.detach().norm(dim=-1) > 0
        used &= (plan[:, -1].detach().norm(dim=-1) >= self.min_motion)[:, None]
        step = torch.where(used[..., None], step, torch.ones_like(step))
        seg = torch.where(used[..., None], seg, torch.ones_like(seg))
        cross = step[..., 0] * seg[..., 1] - step[..., 1] * seg[..., 0]
        angle = torch.atan2(cross, (step * seg).sum(-1))
        wrapped = torch.remainder(angle + math.pi / 2, math.pi) - math.pi / 2
        return self._result(torch.where(used, wrapped.abs(), 0.0), batch)


class PlanRegressionLoss(LossTerm):
    """L1 imitation: per step |x - x_gt| + |y - y_gt| against ``ego_future[..., :2]``.
    Args: weight 1.0."""

    name = "plan_reg"

    def __init__(self, weight: float = 1.0):
        super().__init__()
        self.weight = weight

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        per_step = (outputs["plan"] - batch["ego_future"][..., :2]).abs().sum(dim=-1)
        return {self.name: self.weight * reduce_steps(per_step, batch["ego_future_mask"])}
