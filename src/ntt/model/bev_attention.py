"""Decoder queries reading the BEV: global cross-attention to every token, or deformable attention.

:func:`bev_cross_attention` makes the cross-attention of the map and agent decoders, :func:`read_bev`
runs it; ``kind`` picks

- ``"global"``: every query attends to every BEV token (DETR; ``bev_tokens`` + ``bev_pos``);
- ``"deformable"``: single-scale deformable attention over the BEV feature map ``bev_map``
  (Deformable DETR, Zhu et al. 2021), described next.

A query reads no global softmax over every BEV token: each of its H heads takes K bilinear samples
of the value map at learnt offsets around the query's **reference point** and mixes them with
learnt weights (a softmax over the K samples):

    out_h = sum_k  w_hk(q) * V_h(ref + delta_hk(q)),     [w_h1 .. w_hK] = softmax(W_w q)

where ``delta_hk(q) = W_o q`` is in feature-map cells. Localised reading is what lets DETR-style
decoders converge in a few epochs (and what MapTR / VAD use); on CPU it is also cheaper than
global attention (Q * H * K samples instead of Q * N scores).

Coordinates: references are normalized BEV coordinates ``(u, v)`` in [0, 1]^2 (u along x, v along y,
see :class:`ntt.model.layers.BEVBox`). The value map is in raster order (:mod:`ntt.frames`: row 0 =
front edge x_max, column 0 = left edge y_max), so row fraction = 1 - u and column fraction = 1 - v.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from ntt.model.layers import CrossAttention

CROSS_ATTENTION_KINDS = ("global", "deformable")


def bev_grid(uv: Tensor) -> Tensor:
    """Normalized BEV coordinates (..., 2) (u along x, v along y) -> ``grid_sample`` coordinates
    (..., 2) = (column, row) in [-1, 1] of a raster-ordered map (``align_corners=False``)."""
    return torch.stack([1.0 - 2.0 * uv[..., 1], 1.0 - 2.0 * uv[..., 0]], dim=-1)


class DeformableAttention(nn.Module):
    """Single-scale deformable attention with residual and LayerNorm.

    forward(query (B, L, D), ref (B, L, 2) normalized BEV coordinates, value_map (B, D, h, w) raster
    order, query_pos (B, L, D) | None) -> (B, L, D). Samples outside the map read zeros.

    Args:
        dim: token width D.
        num_heads: H heads (D / H channels each).
        num_points: K samples per head.
        dropout: dropout on the attention output.
    """

    def __init__(self, dim: int, num_heads: int, num_points: int = 4, dropout: float = 0.0):
        super().__init__()
        if dim % num_heads != 0:
            raise ValueError(f"dim {dim} is not divisible by num_heads {num_heads}")
        if num_points < 1:
            raise ValueError(f"DeformableAttention needs num_points >= 1, got {num_points}")
        self.num_heads, self.num_points = num_heads, num_points
        self.offsets = nn.Linear(dim, num_heads * num_points * 2)
        self.weights = nn.Linear(dim, num_heads * num_points)
        self.value_proj = nn.Linear(dim, dim)
        self.out_proj = nn.Linear(dim, dim)
        self.norm = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)
        self._reset_offsets()

    def _reset_offsets(self) -> None:
        """Deformable DETR's start: head h samples along direction 2 pi h / H at 1 .. K cells, all
        samples weighted equally."""
        nn.init.zeros_(self.offsets.weight)
        angle = torch.arange(self.num_heads, dtype=torch.float32) * (2.0 * math.pi / self.num_heads)
        direction = torch.stack([angle.cos(), angle.sin()], dim=-1)  # (H, 2)
        steps = torch.arange(1, self.num_points + 1, dtype=torch.float32)  # (K,)
        with torch.no_grad():
            self.offsets.bias.copy_((direction[:, None] * steps[None, :, None]).flatten())
        nn.init.zeros_(self.weights.weight)
        nn.init.zeros_(self.weights.bias)

    def forward(
        self, query: Tensor, ref: Tensor, value_map: Tensor, query_pos: Tensor | None = None
    ) -> Tensor:
        b, length, d = query.shape
        _, _, h, w = value_map.shape
        heads, k = self.num_heads, self.num_points
        q = query if query_pos is None else query + query_pos
        cells = torch.tensor([h, w], dtype=ref.dtype, device=ref.device)  # cells per unit u, v
        offsets = self.offsets(q).view(b, length, heads, k, 2) / cells  # (B, L, H, K, 2) normalized
        weights = self.weights(q).view(b, length, heads, k).softmax(dim=-1)
        grid = bev_grid(ref[:, :, None, None] + offsets)  # (B, L, H, K, 2)
        grid = grid.permute(0, 2, 1, 3, 4).reshape(b * heads, length, k, 2)
        value = self.value_proj(value_map.flatten(2).transpose(1, 2))  # (B, h * w, D)
        value = value.transpose(1, 2).reshape(b * heads, d // heads, h, w)
        sampled = F.grid_sample(value, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
        # sampled (B * H, D / H, L, K) x weights (B * H, 1, L, K) -> (B, L, D)
        weights = weights.permute(0, 2, 1, 3).reshape(b * heads, 1, length, k)
        out = (sampled * weights).sum(dim=-1).view(b, d, length).transpose(1, 2)
        return self.norm(query + self.dropout(self.out_proj(out)))


def bev_cross_attention(
    dim: int, num_heads: int, kind: str = "global", num_points: int = 4, dropout: float = 0.0
) -> nn.Module:
    """The attention module of ``kind`` (module docstring); :func:`read_bev` runs it. A global one
    is a plain :class:`CrossAttention`, so its parameter names are those of earlier checkpoints."""
    if kind not in CROSS_ATTENTION_KINDS:
        raise ValueError(f"unknown cross_attention {kind!r}, expected one of {CROSS_ATTENTION_KINDS}")
    if kind == "global":
        return CrossAttention(dim, num_heads, dropout)
    return DeformableAttention(dim, num_heads, num_points, dropout)


def read_bev(
    attn: nn.Module, query: Tensor, query_pos: Tensor, ref: Tensor, scene: dict[str, Tensor]
) -> Tensor:
    """Queries (B, L, D) with their positional encodings (B, L, D) and normalized BEV reference
    points (B, L, 2) (read by deformable attention only) -> the BEV through ``attn``: (B, L, D)."""
    if isinstance(attn, DeformableAttention):
        return attn(query, ref, scene["bev_map"], query_pos=query_pos)
    return attn(query, scene["bev_tokens"], query_pos=query_pos, key_pos=scene["bev_pos"])


__all__ = ["CROSS_ATTENTION_KINDS", "DeformableAttention", "bev_cross_attention", "bev_grid", "read_bev"]
