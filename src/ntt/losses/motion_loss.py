"""L_agent (motion part): minFDE-mode regression + mode classification, VAD style.

For every matched query whose GT agent has at least one valid future step:

* trajectories are compared **relative to their own agent centre** (prediction: ``motion_modes``
  minus the predicted centre; GT: ``agent_future`` minus the GT box centre), as VAD does, so a
  detection error is not counted twice and the motion loss does not move the detection;
* the minFDE mode k* is the mode closest (Euclidean) to the GT at its last valid step;
* ``motion_reg``: L1 (|dx| + |dy|, meters) of mode k*, mean over the valid steps, mean over agents;
* ``motion_cls``: softmax focal loss of ``motion_scores`` with label k* (gamma 0 = cross-entropy),
  mean over agents.

Defaults follow VAD (both weights 0.2, focal gamma 2). The agent assignment is shared with
:class:`AgentDetectionLoss` (see :mod:`ntt.losses.matching`).
"""

from __future__ import annotations

import torch
from torch import Tensor

from ntt.losses.base import LossTerm
from ntt.losses.focal import softmax_focal_loss
from ntt.losses.matching import AgentMatcher, agent_assignment, gather_matched


def last_valid_step(mask: Tensor) -> Tensor:
    """Index (...,) of the last True along the last dim of a bool mask (..., T) (T - 1 if none)."""
    t = mask.shape[-1]
    return t - 1 - mask.flip(-1).long().argmax(dim=-1)


def min_fde_mode(pred: Tensor, gt: Tensor, mask: Tensor) -> Tensor:
    """The minFDE mode (K_agents,) of predictions (K_agents, M, T, 2) vs GT (K_agents, T, 2) whose
    valid steps are ``mask`` (K_agents, T): the mode nearest the GT at its last valid step."""
    t = last_valid_step(mask)
    idx = t[:, None, None, None].expand(-1, pred.shape[1], 1, 2)
    end_pred = pred.gather(2, idx).squeeze(2)  # (K, M, 2)
    end_gt = gt.gather(1, t[:, None, None].expand(-1, 1, 2))  # (K, 1, 2)
    return (end_pred - end_gt).norm(dim=-1).argmin(dim=-1)


class MotionLoss(LossTerm):
    """Motion loss -> {"motion_reg", "motion_cls"}.

    Args:
        reg_weight, cls_weight: sub-term weights.
        gamma: focal gamma of the mode classification (0 = cross-entropy).
        matcher: the agent matching cost (must equal AgentDetectionLoss's; default AgentMatcher()).
    """

    name = "motion"

    def __init__(
        self,
        reg_weight: float = 0.2,
        cls_weight: float = 0.2,
        gamma: float = 2.0,
        matcher: AgentMatcher | None = None,
    ):
        super().__init__()
        self.reg_weight, self.cls_weight, self.gamma = reg_weight, cls_weight, gamma
        self.matcher = matcher or AgentMatcher()

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        modes, scores = outputs["motion_modes"], outputs["motion_scores"]
        assign = agent_assignment(outputs, batch, self.matcher)
        bq, gt_future = gather_matched(batch["agent_future"], assign)
        _, gt_mask = gather_matched(batch["agent_future_mask"], assign)
        _, gt_box = gather_matched(batch["agent_box"], assign)
        keep = gt_mask.any(dim=-1)
        bq, gt_future, gt_mask, gt_box = bq[keep], gt_future[keep], gt_mask[keep], gt_box[keep]
        if len(bq) == 0:  # differentiable zeros
            return {"motion_reg": modes.sum() * 0.0, "motion_cls": scores.sum() * 0.0}

        b, q = bq[:, 0], bq[:, 1]
        pred = modes[b, q] - outputs["agent_box"][b, q, None, None, :2]  # (K, M, T, 2)
        gt = (gt_future[..., :2] - gt_box[:, None, :2]).to(pred)  # (K, T, 2)
        best = min_fde_mode(pred.detach(), gt, gt_mask)  # (K,)
        err = (pred[torch.arange(len(best), device=best.device), best] - gt).abs().sum(dim=-1)  # (K, T)
        valid = gt_mask.to(err.dtype)
        reg = ((err * valid).sum(dim=-1) / valid.sum(dim=-1)).mean()
        cls = softmax_focal_loss(scores[b, q], best, self.gamma).mean()
        return {"motion_reg": self.reg_weight * reg, "motion_cls": self.cls_weight * cls}
