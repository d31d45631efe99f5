"""Hungarian matching of decoded queries to ground-truth instances, and the shared agent assignment.

An *assignment* is an int64 tensor (B, Q): for each query the index (into the padded GT axis)
of the GT instance it is matched to, or -1. Matching runs per sample with
``scipy.optimize.linear_sum_assignment`` on CPU numpy copies of the detached costs.

The agent assignment is computed once per forward and shared by :class:`AgentDetectionLoss` and
:class:`MotionLoss`: :func:`agent_assignment` caches it in the model outputs under
``outputs[AGENT_MATCH_KEY]`` ("agent_match", (B, Q_a) int64). Both losses must therefore use
the same :class:`AgentMatcher` (whichever runs first computes it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from torch import Tensor

from ntt.losses.focal import focal_class_cost

AGENT_MATCH_KEY = "agent_match"


def hungarian_match(cost: Tensor) -> tuple[Tensor, Tensor]:
    """Minimum-cost one-to-one matching of a cost matrix (Q, G).

    Returns (query_idx, gt_idx), int64 (min(Q, G),) each, sorted by query. Raises ValueError on
    a non-finite cost (a NaN prediction would otherwise be matched arbitrarily).
    """
    c = cost.detach().cpu().double().numpy()
    if c.size and not np.isfinite(c).all():
        raise ValueError("matching cost contains NaN or inf (diverged predictions?)")
    rows, cols = linear_sum_assignment(c)
    to_long = lambda a: torch.as_tensor(a, dtype=torch.int64, device=cost.device)  # noqa: E731
    return to_long(rows), to_long(cols)


def batched_assignment(
    num_queries: int, gt_mask: Tensor, sample_cost: Callable[[int, Tensor], Tensor]
) -> Tensor:
    """Assignment (B, Q) int64 (-1 = unmatched) from per-sample costs.

    gt_mask (B, G) bool marks valid GT; ``sample_cost(b, gt_idx)`` returns the cost (Q, len(gt_idx))
    of sample b against its valid GT instances ``gt_idx`` (indices into the padded axis).
    """
    assign = torch.full((gt_mask.shape[0], num_queries), -1, dtype=torch.int64, device=gt_mask.device)
    with torch.no_grad():
        for b in range(gt_mask.shape[0]):
            gt_idx = gt_mask[b].nonzero().squeeze(1)
            if gt_idx.numel() == 0:
                continue
            q, g = hungarian_match(sample_cost(b, gt_idx))
            assign[b, q] = gt_idx[g]
    return assign


def class_targets(assign: Tensor, gt_class: Tensor, no_object: int) -> Tensor:
    """Per-query class labels (B, Q): the matched GT's class, ``no_object`` where unmatched."""
    matched = gt_class.gather(1, assign.clamp_min(0)) if gt_class.shape[1] else torch.zeros_like(assign)
    return torch.where(assign >= 0, matched, torch.full_like(assign, no_object))


def gather_matched(values: Tensor, assign: Tensor) -> tuple[Tensor, Tensor]:
    """(query indices (K, 2) as (b, q), GT values (K, ...)) of the K matched queries.

    values (B, G, ...) padded GT; assign (B, Q).
    """
    bq = (assign >= 0).nonzero()
    return bq, values[bq[:, 0], assign[bq[:, 0], bq[:, 1]]]


@dataclass(frozen=True)
class AgentMatcher:
    """Agent matching cost: ``cls_weight * focal_class_cost + centre_weight * L1(centre, m)``.

    Defaults follow VAD's detection matcher (class cost 2.0, box cost 0.25); focal alpha 0.25,
    gamma 2.0.
    """

    cls_weight: float = 2.0
    centre_weight: float = 0.25
    alpha: float = 0.25
    gamma: float = 2.0

    def __call__(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> Tensor:
        logits, centre = outputs["agent_logits"], outputs["agent_box"][..., :2]
        gt_centre, gt_class = batch["agent_box"][..., :2], batch["agent_class"]

        def cost(b: int, gt_idx: Tensor) -> Tensor:
            cls = focal_class_cost(logits[b], gt_class[b, gt_idx], self.alpha, self.gamma)
            l1 = torch.cdist(centre[b], gt_centre[b, gt_idx].to(centre), p=1)
            return self.cls_weight * cls + self.centre_weight * l1

        return batched_assignment(logits.shape[1], batch["agent_mask"], cost)


def agent_assignment(outputs: dict[str, Tensor], batch: dict[str, Tensor], matcher: AgentMatcher) -> Tensor:
    """The agent assignment (B, Q_a), computed by ``matcher`` once and cached in ``outputs``."""
    if AGENT_MATCH_KEY not in outputs:
        outputs[AGENT_MATCH_KEY] = matcher(outputs, batch)
    return outputs[AGENT_MATCH_KEY]
