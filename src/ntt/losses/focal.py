"""Focal loss and the focal matching cost, on softmax class probabilities.

Every classifier here outputs C + 1 logits, the last being no-object; probabilities are the
softmax over all C + 1 (so a planner reads class scores as ``softmax(logits)[..., :C]``).
"""

from __future__ import annotations

import torch
from torch import Tensor
from torch.nn import functional as F

EPS = 1e-8


def softmax_focal_loss(
    logits: Tensor, target: Tensor, gamma: float = 2.0, class_weight: Tensor | None = None
) -> Tensor:
    """Per-element focal loss ``-w[y] (1 - p_y)^gamma log p_y`` (Lin et al. 2017, softmax form).

    logits (..., C) float, target (...) int64 in [0, C), class_weight (C,) or None (all 1).
    Returns (...) losses (no reduction). gamma = 0 and no weights is the cross-entropy.
    """
    if gamma < 0:
        raise ValueError(f"focal gamma must be >= 0, got {gamma}")
    log_p = F.log_softmax(logits, dim=-1).gather(-1, target.unsqueeze(-1)).squeeze(-1)
    loss = -((1.0 - log_p.exp()) ** gamma) * log_p
    return loss if class_weight is None else loss * class_weight.to(loss)[target]


def focal_class_cost(logits: Tensor, target: Tensor, alpha: float = 0.25, gamma: float = 2.0) -> Tensor:
    """Matching cost (Q, G) of predicting class ``target[g]`` with query ``q`` (Deformable DETR /
    MapTR "FocalLossCost", on softmax probabilities p = softmax(logits)[q, target[g]]):
    ``alpha (1 - p)^gamma (-log p) - (1 - alpha) p^gamma (-log(1 - p))``.

    logits (..., Q, C), target (..., G) int64 in [0, C) -> (..., Q, G), the leading dims shared
    (one sample, or a batch at once). Lower is better.
    """
    probs = logits.softmax(dim=-1)
    p = probs.gather(-1, target.unsqueeze(-2).expand(*probs.shape[:-1], target.shape[-1]))  # (..., Q, G)
    pos = alpha * (1.0 - p) ** gamma * -(p + EPS).log()
    neg = (1.0 - alpha) * p**gamma * -(1.0 - p + EPS).log()
    return pos - neg


def no_object_weights(num_classes: int, no_object_weight: float, device: torch.device) -> Tensor:
    """Class weights (C + 1,): 1 for the C classes, ``no_object_weight`` for the last (no-object)."""
    w = torch.ones(num_classes + 1, device=device)
    w[-1] = no_object_weight
    return w
