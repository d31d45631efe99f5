"""Hungarian matching of decoded queries to ground-truth instances, and the shared agent assignment.

An *assignment* is an int64 tensor (B, Q): for each query the index (into the padded GT axis)
of the GT instance it is matched to, or -1. The costs are computed for the whole
batch at once; matching runs per sample with ``scipy.optimize.linear_sum_assignment`` on one CPU
numpy copy of the detached costs.

The agent assignment is computed once per forward and shared by :class:`AgentDetectionLoss` and
:class:`MotionLoss`: :func:`agent_assignment` caches it in the model outputs under
``outputs[AGENT_MATCH_KEY]`` ("agent_match", (B, Q_a) int64). Both losses must therefore use
the same :class:`AgentMatcher` (whichever runs first computes it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from torch import Tensor

from ntt.losses.focal import focal_class_cost

AGENT_MATCH_KEY = "agent_match"


def batched_assignment(cost: Tensor, gt_mask: Tensor) -> Tensor:
    """Assignment (B, Q) int64 (-1 = unmatched) from the batch's costs.

    cost (B, Q, G) of query q against padded GT g (computed for the whole batch at once; entries
    of padding GT are ignored); gt_mask (B, G) bool marks valid GT. One CPU copy of the costs,
    then ``linear_sum_assignment`` per sample on its valid columns. ValueError on a non-finite
    cost of a valid pair (a NaN prediction would otherwise be matched arbitrarily).
    """
    b_size, q_size = cost.shape[:2]
    costs, valid = cost.detach().cpu().double().numpy(), gt_mask.cpu().numpy()
    assign = np.full((b_size, q_size), -1, dtype=np.int64)
    for b in range(b_size):
        gt_idx = np.flatnonzero(valid[b])
        if gt_idx.size == 0:
            continue
        c = costs[b][:, gt_idx]
        if not np.isfinite(c).all():
            raise ValueError("matching cost contains NaN or inf (diverged predictions?)")
        rows, cols = linear_sum_assignment(c)
        assign[b, rows] = gt_idx[cols]
    return torch.from_numpy(assign).to(gt_mask.device)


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

        mask = batch["agent_mask"]
        with torch.no_grad():
            cls = focal_class_cost(logits, gt_class.clamp(0, logits.shape[-1] - 1), self.alpha, self.gamma)
            l1 = torch.cdist(centre, gt_centre.to(centre), p=1)  # (B, Q, G)
            cost = self.cls_weight * cls + self.centre_weight * l1
        return batched_assignment(cost, mask)


def agent_assignment(outputs: dict[str, Tensor], batch: dict[str, Tensor], matcher: AgentMatcher) -> Tensor:
    """The agent assignment (B, Q_a), computed by ``matcher`` once and cached in ``outputs``."""
    if AGENT_MATCH_KEY not in outputs:
        outputs[AGENT_MATCH_KEY] = matcher(outputs, batch)
    return outputs[AGENT_MATCH_KEY]
