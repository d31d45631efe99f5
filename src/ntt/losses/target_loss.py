"""L_target (NTT_METHOD.md section 4): the candidate nearest the ground-truth 3 s end point
(``ego_future[:, -1, :2]``) is labelled 1, every other valid candidate 0.

``mode="bce"`` (the paper): binary cross-entropy between the softmax probabilities p_j
over the valid candidates and the one-hot label, summed over candidates:
    -log p_label - sum_{j != label} log(1 - p_j).
``mode="nll"`` (DenseTNT): -log p_label.
``mode="soft"`` (default): cross-entropy against a soft label around the end point,
    -sum_j q_j log p_j,   q_j = softmax_j(-d_j^2 / (2 sigma^2)) over the valid candidates,
d_j the candidate's distance (m) to the GT end point: candidates within about sigma of it share
the label (a miss is > 2 m), so a near-miss is not penalised like a far one and every step
trains several scores; as sigma -> 0 it becomes ``nll``.
All three are averaged over the samples with a valid 3 s future; samples without one are skipped
(the term is 0 when no sample is valid). Returns ``{"target": weight * loss}``.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor

from ntt.losses.base import LossTerm
from ntt.model.planner.candidates import nearest_candidate

TARGET_KEYS = ("target_candidates", "target_logits", "target_mask")


class TargetLoss(LossTerm):
    """Args: weight (default 1.0), mode ("soft" default | "bce" the paper | "nll"), eps: probability clamp
    (1e-6), sigma: width (m) of the soft label (mode "soft", default 1.0)."""

    name = "target"
    MODES = ("bce", "nll", "soft")

    def __init__(
        self,
        weight: float = 1.0,
        mode: Literal["bce", "nll", "soft"] = "soft",
        eps: float = 1e-6,
        sigma: float = 1.0,
    ):
        super().__init__()
        if mode not in self.MODES:
            raise ValueError(f"TargetLoss mode must be one of {self.MODES}, got {mode!r}")
        if sigma <= 0:
            raise ValueError(f"TargetLoss sigma must be > 0, got {sigma}")
        self.weight, self.mode, self.eps, self.sigma = weight, mode, eps, sigma

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        missing = [k for k in TARGET_KEYS if k not in outputs]
        if missing:
            raise ValueError(f"TargetLoss needs a target planner's outputs; missing {missing}")
        cand, mask = outputs["target_candidates"], outputs["target_mask"]
        logits = outputs["target_logits"].masked_fill(~mask, torch.finfo(outputs["target_logits"].dtype).min)
        end = batch["ego_future"][:, -1, :2]
        log_p = logits.log_softmax(dim=-1)
        if self.mode == "soft":  # no one-hot label: every candidate weighted by its distance
            d2 = ((cand - end[:, None].to(cand)) ** 2).sum(-1)  # (B, N_t) m^2
            q = (-d2 / (2 * self.sigma**2)).masked_fill(~mask, torch.finfo(d2.dtype).min).softmax(dim=-1)
            per_sample = -(q * log_p.masked_fill(~mask, 0.0)).sum(dim=-1)
        else:
            label = nearest_candidate(cand, mask, end)
            per_sample = -log_p.gather(1, label[:, None]).squeeze(1)
            if self.mode == "bce":
                negative = mask.clone()
                negative[torch.arange(len(label), device=label.device), label] = False
                log_not_p = torch.log1p(-log_p.exp().clamp(max=1.0 - self.eps))
                per_sample = per_sample - torch.where(negative, log_not_p, 0.0).sum(dim=-1)
        valid = batch["ego_future_mask"][:, -1] & mask.any(dim=-1)
        loss = torch.where(valid, per_sample, 0.0).sum() / valid.sum().clamp_min(1)
        return {self.name: self.weight * loss}
