"""The target head (NTT_METHOD.md section 4): scores every target candidate.

One block:
    F   = g_1(F_t)                      (first block; later blocks take the previous F_2)
where F_t is each candidate's position, optionally with per-candidate features a planner adds
(``extra_features``: e.g. NTT's arc length along and distance from the navigation path).
    F_1 = g_2(concat(F, P))             (P broadcast to every candidate)
    F_2 = CrossAttention(Q = F_1, K = V = E_s)
then logits = g_3(concat(P, F_1, F_2)) of the last block, softmax over the valid candidates.
The concatenations with P are computed without materialising them (P is projected once per
sample, :func:`ntt.model.planner.base.perceptron_of_concat`).
"Stacked across stages" is read as ``num_blocks`` such blocks chained through F_2.
g_1, g_2: single-layer perceptrons; g_3: two-layer MLP -> 1 logit per candidate, its last
Linear without bias (the softmax is shift invariant: a bias there would never get a gradient).

Target offsets (``offsets=True``; TNT's offset regression, not in the paper): a Linear on g_3's
hidden layer also gives every candidate an offset (dx, dy) in meters, trained on the candidate
nearest the ground-truth end point to reach it (:class:`ntt.losses.target_loss.TargetLoss`); the
target point is then the chosen candidate plus its offset, no longer bound to the candidates'
spacing.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor, nn

from ntt.model.layers import CrossAttention
from ntt.model.planner.base import perceptron, perceptron_of_concat


class TargetScores(NamedTuple):
    """The target head's output: logits (B, N_t); offsets (B, N_t, 2) m, or None without them."""

    logits: Tensor
    offsets: Tensor | None


class TargetBlock(nn.Module):
    """F (B, N_t, D), P (B, D), E_s (B, Q, D) -> (F_1, F_2), each (B, N_t, D)."""

    def __init__(self, dim: int, num_heads: int):
        super().__init__()
        self.g_2 = perceptron(2 * dim, dim)
        self.attn = CrossAttention(dim, num_heads)

    def forward(
        self, f: Tensor, p: Tensor, scene: Tensor, scene_mask: Tensor | None
    ) -> tuple[Tensor, Tensor]:
        f_1 = perceptron_of_concat(self.g_2, [f, p[:, None]])
        return f_1, self.attn(f_1, scene, kv_mask=scene_mask)


class TargetHead(nn.Module):
    """candidates (B, N_t, 2) m, mask (B, N_t), P (B, D), E_s (B, Q, D), E_s mask, extra features
    (B, N_t, F_x) | None -> :class:`TargetScores` (logits (B, N_t), offsets (B, N_t, 2) | None).

    Invalid candidates get the dtype's lowest logit (probability 0 after softmax, still finite).

    Args:
        dim: D.  num_heads: attention heads.  num_blocks: stacked blocks (default 1).
        position_scale: meters dividing candidate positions before g_1 (default 30).
        extra_features: F_x per-candidate features appended to the position (default 0).
        offsets: also regress a per-candidate offset (default False: the paper's head).
    """

    def __init__(
        self,
        dim: int,
        num_heads: int,
        num_blocks: int = 1,
        position_scale: float = 30.0,
        extra_features: int = 0,
        offsets: bool = False,
    ):
        super().__init__()
        if num_blocks < 1:
            raise ValueError(f"TargetHead num_blocks must be >= 1, got {num_blocks}")
        self.position_scale, self.extra_features = position_scale, extra_features
        self.g_1 = perceptron(2 + extra_features, dim, norm=False)
        self.blocks = nn.ModuleList([TargetBlock(dim, num_heads) for _ in range(num_blocks)])
        self.g_3 = nn.Sequential(perceptron(3 * dim, dim), nn.Linear(dim, 1, bias=False))
        self.g_off = nn.Linear(dim, 2) if offsets else None

    def forward(
        self,
        candidates: Tensor,
        mask: Tensor,
        p: Tensor,
        scene: Tensor,
        scene_mask: Tensor | None,
        extra: Tensor | None = None,
    ) -> TargetScores:
        """``extra`` (B, N_t, F_x): the per-candidate features (None when F_x = 0)."""
        f_t = candidates / self.position_scale
        if self.extra_features:
            if extra is None or extra.shape[-1] != self.extra_features:
                raise ValueError(f"TargetHead needs {self.extra_features} extra candidate features")
            f_t = torch.cat([f_t, extra], dim=-1)
        f = self.g_1(f_t)
        for block in self.blocks:
            f_1, f = block(f, p, scene, scene_mask)
        hidden = perceptron_of_concat(self.g_3[0], [p[:, None], f_1, f])
        logits = self.g_3[1](hidden).squeeze(-1).masked_fill(~mask, torch.finfo(hidden.dtype).min)
        return TargetScores(logits, None if self.g_off is None else self.g_off(hidden))
