"""Trajectory completion (NTT_METHOD.md section 5):

    Q_ego  = P + g_4(p_t)                               (g_4: two-layer MLP)
    Q'_ego = CrossAttention(Q = Q_ego, K = V = E_s)
    T_hat  = g_5(concat(Q_ego, Q'_ego)) -> (k, 2)       (g_5: three-layer MLP)

With ``use_target=False`` (the no-target ablation, Table 2) there is no g_4 and Q_ego = P.
T_hat is decoded as per-step displacements, cumulated into absolute waypoints
(:func:`ntt.model.planner.base.offsets_to_plan`).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ntt.model.layers import MLP, CrossAttention
from ntt.model.planner.base import offsets_to_plan


class CompletionHead(nn.Module):
    """P (B, D), E_s (B, Q, D), mask (B, Q) | None, p_t (B, 2) m | None -> plan (B, k, 2) m.

    Args:
        dim: D.  num_heads: attention heads.  num_steps: k (default 6).
        use_target: add g_4(p_t) to the query (default True).
        position_scale: meters dividing p_t before g_4 (default 30).
    """

    def __init__(
        self,
        dim: int,
        num_heads: int,
        num_steps: int = 6,
        use_target: bool = True,
        position_scale: float = 30.0,
    ):
        super().__init__()
        self.num_steps, self.position_scale = num_steps, position_scale
        self.g_4 = MLP(2, dim, dim, num_layers=2) if use_target else None
        self.attn = CrossAttention(dim, num_heads)
        self.g_5 = MLP(2 * dim, dim, num_steps * 2, num_layers=3)

    def forward(
        self, p: Tensor, scene: Tensor, scene_mask: Tensor | None, target_point: Tensor | None = None
    ) -> Tensor:
        if (self.g_4 is None) != (target_point is None):
            raise ValueError("CompletionHead: pass target_point exactly when built with use_target=True")
        q = p if self.g_4 is None else p + self.g_4(target_point / self.position_scale)
        q_attn = self.attn(q[:, None], scene, kv_mask=scene_mask)[:, 0]
        return offsets_to_plan(self.g_5(torch.cat([q, q_attn], dim=-1)), self.num_steps)
