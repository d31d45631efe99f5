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

With a head that regresses target offsets (outputs ``target_offsets`` (B, N_t, 2) m; TNT), the
sub-term ``target_offset`` (times ``offset_weight``) is the smooth L1 (beta 1 m, summed over x
and y) between the offset of the candidate nearest the end point and the end point minus that
candidate, averaged over the same samples.
"""

from __future__ import annotations

from typing import Literal

import torch
import torch.nn.functional as F
from torch import Tensor

from ntt.losses.base import LossTerm
from ntt.model.planner.candidates import nearest_candidate

TARGET_KEYS = ("target_candidates", "target_logits", "target_mask")


class TargetLoss(LossTerm):
    """Args: weight (default 1.0), mode ("soft" default | "bce" the paper | "nll"), eps: probability clamp
    (1e-6), sigma: width (m) of the soft label (mode "soft", default 1.0), offset_weight: weight of
    the ``target_offset`` sub-term (default 1.0; computed when the outputs hold offsets)."""

    name = "target"
    MODES = ("bce", "nll", "soft")

    def __init__(
        self,
        weight: float = 1.0,
        mode: Literal["bce", "nll", "soft"] = "soft",
        eps: float = 1e-6,
        sigma: float = 1.0,
        offset_weight: float = 1.0,
    ):
        super().__init__()
        if mode not in self.MODES:
            raise ValueError(f"TargetLoss mode must be one of {self.MODES}, got {mode!r}")
        if sigma <= 0:
            raise ValueError(f"TargetLoss sigma must be > 0, got {sigma}")
        self.weight, self.mode, self.eps, self.sigma = weight, mode, eps, sigma
        self.offset_weight = offset_weight

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        missing = [k for k in TARGET_KEYS if k not in outputs]
        if missing:
            raise ValueError(f"TargetLoss needs a target planner's outputs; missing {missing}")
        cand, mask = outputs["target_candidates"], outputs["target_mask"]
        logits = outputs["target_logits"].masked_fill(~mask, torch.finfo(outputs["target_logits"].dtype).min)
        end = batch["ego_future"][:, -1, :2]
        log_p = logits.log_softmax(dim=-1)
        label = nearest_candidate(cand, mask, end)
        if self.mode == "soft":  # no one-hot label: every candidate weighted by its distance
            d2 = ((cand - end[:, None].to(cand)) ** 2).sum(-1)  # (B, N_t) m^2
            q = (-d2 / (2 * self.sigma**2)).masked_fill(~mask, torch.finfo(d2.dtype).min).softmax(dim=-1)
            per_sample = -(q * log_p.masked_fill(~mask, 0.0)).sum(dim=-1)
        else:
            per_sample = -log_p.gather(1, label[:, None]).squeeze(1)
            if self.mode == "bce":
                negative = mask.clone()
                negative[torch.arange(len(label), device=label.device), label] = False
                log_not_p = torch.log1p(-log_p.exp().clamp(max=1.0 - self.eps))
                per_sample = per_sample - torch.where(negative, log_not_p, 0.0).sum(dim=-1)
        valid = batch["ego_future_mask"][:, -1] & mask.any(dim=-1)
        count = valid.sum().clamp_min(1)
        terms = {self.name: self.weight * torch.where(valid, per_sample, 0.0).sum() / count}
        if outputs.get("target_offsets") is not None:
            index = label[:, None, None].expand(-1, 1, 2)
            chosen = cand.gather(1, index).squeeze(1)  # (B, 2) the candidate nearest the end point
            offset = outputs["target_offsets"].gather(1, index).squeeze(1)
            err = F.smooth_l1_loss(offset, (end.to(cand) - chosen), reduction="none", beta=1.0).sum(-1)
            terms["target_offset"] = self.offset_weight * torch.where(valid, err, 0.0).sum() / count
        return terms
