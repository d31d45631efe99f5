"""Small building blocks shared by the scene encoder, the decoders and the planners.

Every attention block here is *post-norm* (DETR style): ``x = LayerNorm(x + sublayer(x))``.
Masks follow one convention everywhere: ``True = valid`` (the opposite of
``nn.MultiheadAttention``'s ``key_padding_mask``); the conversion happens only in this file.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE


class MLP(nn.Sequential):
    """``num_layers`` Linear layers: (Linear + LayerNorm + ReLU) x (num_layers - 1), then a plain Linear.

    ``num_layers=1`` is a single Linear(in_dim, out_dim). ``norm=False`` drops the LayerNorms.
    Input (..., in_dim) -> output (..., out_dim).
    """

    def __init__(self, in_dim: int, hidden_dim: int, out_dim: int, num_layers: int, norm: bool = True):
        if num_layers < 1:
            raise ValueError(f"MLP needs num_layers >= 1, got {num_layers}")
        layers: list[nn.Module] = []
        d = in_dim
        for _ in range(num_layers - 1):
            layers.append(nn.Linear(d, hidden_dim))
            if norm:
                layers.append(nn.LayerNorm(hidden_dim))
            layers.append(nn.ReLU(inplace=True))
            d = hidden_dim
        layers.append(nn.Linear(d, out_dim))
        super().__init__(*layers)


def sine_embedding(xy: Tensor, dim: int, scale: float, temperature: float = 10000.0) -> Tensor:
    """Sine/cosine embedding of 2-D positions (DETR style).

    xy: (..., 2) positions (meters in the ego frame, or any unit). Each coordinate is embedded with
    ``dim / 4`` frequencies ``f_k = temperature ** (-k / (dim / 4)) / scale`` (rad per unit),
    k = 0 .. dim/4 - 1: the highest frequency is ``1 / scale``, so ``scale`` ~ the smallest
    length to resolve (e.g. 1 m); the lower frequencies cover the whole BEV extent.
    Returns (..., dim): [sin(x f), cos(x f), sin(y f), cos(y f)], each block dim / 4 wide.
    """
    if dim % 4 != 0:
        raise ValueError(f"sine_embedding needs dim divisible by 4, got {dim}")
    if scale <= 0:
        raise ValueError(f"sine_embedding needs scale > 0, got {scale}")
    n = dim // 4
    freq = temperature ** (-torch.arange(n, device=xy.device, dtype=xy.dtype) / n) / scale  # (n,)
    px = xy[..., 0:1] * freq  # (..., n)
    py = xy[..., 1:2] * freq
    return torch.cat([px.sin(), px.cos(), py.sin(), py.cos()], dim=-1)


def _with_pos(x: Tensor, pos: Tensor | None) -> Tensor:
    return x if pos is None else x + pos


class CrossAttention(nn.Module):
    """Multi-head attention of queries to a key/value set, with residual and LayerNorm.

    forward(query (B, Q, D), key_value (B, N, D), kv_mask (B, N) bool True=valid | None,
    query_pos (B, Q, D) | None, key_pos (B, N, D) | None) -> (B, Q, D).
    Positional encodings are added to queries and keys, not to values. A sample whose keys are
    all invalid gets a zero attention output (the residual passes the query through), never NaN.
    (Own projections around ``F.scaled_dot_product_attention``: on CPU this avoids most of
    ``nn.MultiheadAttention``'s layout copies.)
    """

    def __init__(self, dim: int, num_heads: int, dropout: float = 0.0):
        super().__init__()
        if dim % num_heads != 0:
            raise ValueError(f"dim {dim} is not divisible by num_heads {num_heads}")
        self.num_heads, self.dropout_p = num_heads, dropout
        self.q_proj, self.k_proj = nn.Linear(dim, dim), nn.Linear(dim, dim)
        self.v_proj, self.out_proj = nn.Linear(dim, dim), nn.Linear(dim, dim)
        self.norm = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)

    def _heads(self, x: Tensor) -> Tensor:
        """(B, L, D) -> (B, H, L, D / H)."""
        return x.unflatten(-1, (self.num_heads, -1)).transpose(1, 2)

    def forward(
        self,
        query: Tensor,
        key_value: Tensor,
        kv_mask: Tensor | None = None,
        query_pos: Tensor | None = None,
        key_pos: Tensor | None = None,
    ) -> Tensor:
        attn_mask = empty = None
        if kv_mask is not None:
            empty = ~kv_mask.any(dim=1)  # (B,) samples with no valid key
            # A fully masked row would give a NaN softmax: let it attend to all, zero it below.
            attn_mask = (kv_mask | empty[:, None])[:, None, None, :]  # (B, 1, 1, N) True = attend
        out = F.scaled_dot_product_attention(
            self._heads(self.q_proj(_with_pos(query, query_pos))),
            self._heads(self.k_proj(_with_pos(key_value, key_pos))),
            self._heads(self.v_proj(key_value)),
            attn_mask=attn_mask,
            dropout_p=self.dropout_p if self.training else 0.0,
        )
        out = self.out_proj(out.transpose(1, 2).flatten(2))
        if empty is not None:
            out = out.masked_fill(empty[:, None, None], 0.0)
        return self.norm(query + self.dropout(out))


class SelfAttention(CrossAttention):
    """Self-attention among a token set: forward(x (B, Q, D), mask (B, Q) | None, pos | None) -> (B, Q, D)."""

    def forward(self, x: Tensor, mask: Tensor | None = None, pos: Tensor | None = None) -> Tensor:  # type: ignore[override]
        return super().forward(x, x, kv_mask=mask, query_pos=pos, key_pos=pos)


class FeedForward(nn.Module):
    """Position-wise FFN with residual and LayerNorm: (..., D) -> (..., D)."""

    def __init__(self, dim: int, hidden_dim: int, dropout: float = 0.0):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(dim, hidden_dim), nn.ReLU(inplace=True), nn.Dropout(dropout), nn.Linear(hidden_dim, dim)
        )
        self.norm = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: Tensor) -> Tensor:
        return self.norm(x + self.dropout(self.net(x)))


def inverse_sigmoid(x: Tensor, eps: float = 1e-5) -> Tensor:
    """logit(x) with x clamped to [eps, 1 - eps]; the inverse of torch.sigmoid."""
    x = x.clamp(eps, 1.0 - eps)
    return torch.log(x / (1.0 - x))


class BEVBox:
    """The BEV range as a normalization: meters <-> [0, 1]^2 (u along x, v along y)."""

    def __init__(
        self, x_range: tuple[float, float] = BEV_X_RANGE, y_range: tuple[float, float] = BEV_Y_RANGE
    ):
        if not (x_range[0] < x_range[1] and y_range[0] < y_range[1]):
            raise ValueError(f"bad BEV range x {x_range}, y {y_range}")
        self.x_range, self.y_range = tuple(x_range), tuple(y_range)
        self.low = torch.tensor([x_range[0], y_range[0]], dtype=torch.float32)
        self.size = torch.tensor([x_range[1] - x_range[0], y_range[1] - y_range[0]], dtype=torch.float32)

    def to_meters(self, uv: Tensor) -> Tensor:
        """(..., 2) normalized -> meters."""
        return self.low.to(uv) + uv * self.size.to(uv)

    def normalize(self, xy: Tensor) -> Tensor:
        """(..., 2) meters -> normalized (not clamped)."""
        return (xy - self.low.to(xy)) / self.size.to(xy)

    def cell_centres(self, h: int, w: int) -> Tensor:
        """Centres (h * w, 2) m of an h x w grid over the range, raster order (:func:`token_centres`)."""
        return token_centres(h, w, self.x_range, self.y_range)


def token_centres(h: int, w: int, x_range: tuple[float, float], y_range: tuple[float, float]) -> Tensor:
    """Ego-frame centres (h * w, 2) in meters of an h x w token grid over the BEV range, raster order."""
    (x_min, x_max), (y_min, y_max) = x_range, y_range
    i = torch.arange(h, dtype=torch.float32)
    j = torch.arange(w, dtype=torch.float32)
    x = x_max - (i + 0.5) * (x_max - x_min) / h
    y = y_max - (j + 0.5) * (y_max - y_min) / w
    return torch.stack(torch.meshgrid(x, y, indexing="ij"), dim=-1).reshape(h * w, 2)


__all__ = [
    "MLP",
    "token_centres",
    "CrossAttention",
    "SelfAttention",
    "FeedForward",
    "sine_embedding",
    "inverse_sigmoid",
    "BEVBox",
]
