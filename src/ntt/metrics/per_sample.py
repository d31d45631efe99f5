"""Per-sample planning scores: the planning metrics of :mod:`ntt.metrics.planning` for each sample
(the same primitives, so the value of a one-sample batch equals the metric), for pictures, worst
samples and paired comparisons (:mod:`ntt.evaluation.paired`).

**L2 up to 3 s** (ST-P3 / VAD: the mean of the 6 step errors, the metric's ``l2_3s``) and the
**collision rate up to 3 s** (the fraction of the counted steps, those where the GT ego box does
not collide, at which the plan's box overlaps a GT agent; the box metric's ``col_3s`` / 100) with
its flag (any colliding counted step). Only samples with a full 3 s future are scored; the others
are NaN.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor

from ntt.metrics.planning import (
    HEADING_MIN_STEP,
    HORIZONS_S,
    STEPS_PER_SECOND,
    ego_agent_collisions,
    plan_headings,
)
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH

STEPS = HORIZONS_S[-1] * STEPS_PER_SECOND  # 6 steps = 3 s


def sample_scores(
    plan: Tensor,
    batch: Mapping[str, Tensor],
    ego_length: float = EGO_LENGTH,
    ego_width: float = EGO_WIDTH,
    min_step: float = HEADING_MIN_STEP,
) -> dict[str, Tensor]:
    """Per-sample scores of ``plan`` (B, 6, 2) against ``batch`` (the collated batch contract).

    Returns (B,) tensors: ``l2`` (m, mean of the 6 step errors), ``col_rate`` (fraction in [0, 1]
    of the counted steps that collide; NaN when no step is counted), ``collided`` (bool, any
    colliding counted step), ``full`` (bool, a full 3 s future); and ``hit_steps`` (B, 6) bool,
    the colliding counted steps. ``l2`` / ``col_rate`` are NaN where ``full`` is False. Ego box
    ``ego_length`` x ``ego_width`` m, placed with the plan's headings, as in ``PlanCollision``.
    """
    gt, gt_mask = batch["ego_future"][:, :STEPS], batch["ego_future_mask"][:, :STEPS]
    plan = plan[:, :STEPS, :2].to(gt.dtype)
    full = gt_mask.bool().all(dim=-1)
    nan = torch.full_like(full, torch.nan, dtype=torch.float64)
    l2 = torch.where(full, (plan - gt[..., :2]).double().norm(dim=-1).mean(dim=-1), nan)
    valid = batch["agent_future_mask"].bool()[:, :, :STEPS] & batch["agent_mask"].bool()[..., None]
    box, fut = batch["agent_box"], batch["agent_future"][:, :, :STEPS]
    size = (ego_length, ego_width)
    plan_hit = ego_agent_collisions(plan, plan_headings(plan, min_step), box, fut, valid, *size)
    counted = ~ego_agent_collisions(gt[..., :2], gt[..., 2], box, fut, valid, *size)  # as PlanCollision
    hits = (plan_hit & counted).sum(dim=1)
    n = counted.sum(dim=1)
    rate = torch.where(full & (n > 0), hits.double() / n.clamp(min=1), nan)
    hit_steps = plan_hit & counted & full[:, None]
    return {
        "l2": l2,
        "col_rate": rate,
        "collided": hit_steps.any(dim=1),
        "full": full,
        "hit_steps": hit_steps,
    }
