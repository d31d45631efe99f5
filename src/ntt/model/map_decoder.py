"""The map decoder (MapTR-style): BEV tokens -> vectorized map elements and the map tokens E_M.

Queries are hierarchical: query (q, g) = instance embedding q + point embedding g, for Q_m
instances x G point queries. Each point query regresses ``points_per_query`` consecutive points
of its instance (G = P / points_per_query; MapTR is points_per_query = 1, i.e. one query per
point, P = 20; the CPU default 4 cuts the decoder's tokens 4x at a small cost in shape freedom).
Each point query carries a reference point (normalized BEV coordinates in [0, 1]^2,
u = (x - x_min) / (x_max - x_min), v likewise for y; the mean of its points), whose sine
encoding is its positional query. A layer runs (MapTRv2's decoupled self-attention, which is
cheaper than MapTR's full self-attention over Q_m * P queries and as accurate)

    inter-instance self-attention (same point index, across instances)
    intra-instance self-attention (same instance, across its points)
    cross-attention of every point query to the BEV tokens (+ their positional encodings)
    FFN

and, with ``iterative_refine``, a per-layer head predicts the points from the references
(Deformable-DETR style: ``points = sigmoid(logit(ref.detach()) + delta)``, the new reference =
their mean); without it one head predicts the points from the initial references after the
last layer. Class logits come from the instance features
(mean over its point queries); these instance features are the map tokens E_M.

Initial reference points are learnt (one per point query, as MapTR), or, with ``proposals``
(two-stage), the points of the Q best dense proposals (:mod:`ntt.model.proposals`): the first
layer then moves each of a query's points from the proposal's own point, later layers from their
point query's reference, as before.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE
from ntt.model.bev_attention import bev_cross_attention, read_bev
from ntt.model.layers import (
    MLP,
    BEVBox,
    FeedForward,
    SelfAttention,
    inverse_sigmoid,
    sine_embedding,
)
from ntt.model.proposals import CentreProposalHead, select_proposals
from ntt.vocabulary import MAP_CLASSES


class MapDecoderLayer(nn.Module):
    """One decoder layer over point queries (B, Q, P, D); see the module docstring."""

    def __init__(
        self,
        dim: int,
        num_heads: int,
        ffn_dim: int,
        dropout: float = 0.0,
        cross_attention: str = "global",
        num_sample_points: int = 4,
    ):
        super().__init__()
        self.inter = SelfAttention(dim, num_heads, dropout)
        self.intra = SelfAttention(dim, num_heads, dropout)
        self.cross = bev_cross_attention(dim, num_heads, cross_attention, num_sample_points, dropout)
        self.ffn = FeedForward(dim, ffn_dim, dropout)

    def forward(self, x: Tensor, pos: Tensor, ref: Tensor, scene: dict[str, Tensor]) -> Tensor:
        """x, pos (B, Q, P, D); ref (B, Q, P, 2) normalized reference points; scene: the encoder outputs."""
        b, q, p, d = x.shape
        inter = lambda t: t.transpose(1, 2).reshape(b * p, q, d)  # noqa: E731
        x = self.inter(inter(x), pos=inter(pos)).reshape(b, p, q, d).transpose(1, 2)
        x = self.intra(x.reshape(b * q, p, d), pos=pos.reshape(b * q, p, d)).reshape(b, q, p, d)
        x = read_bev(
            self.cross, x.reshape(b, q * p, d), pos.reshape(b, q * p, d), ref.reshape(b, q * p, 2), scene
        )
        return self.ffn(x).reshape(b, q, p, d)


class MapDecoder(nn.Module):
    """BEV tokens -> ``map_logits`` (B, Q_m, C+1; last = no-object), ``map_points`` (B, Q_m, P, 2) m,
    ``map_tokens`` (B, Q_m, D) = E_M.

    Args:
        dim: token width D (must equal the encoder's).
        num_queries: Q_m map instance queries.
        num_points: P points per element (20, as the Sample).
        points_per_query: consecutive points regressed by one point query (divides P; 1 = MapTR).
        num_classes: map classes C (divider, boundary, crossing, centerline).
        num_layers, num_heads, ffn_dim, dropout: decoder size.
        iterative_refine: per-layer reference-point refinement (else one head after the last layer).
        cross_attention: ``"global"`` (attend to every BEV token) or ``"deformable"`` (sample the
            BEV map around each point query's reference point; :mod:`ntt.model.bev_attention`).
        num_sample_points: K samples per head of deformable attention.
        aux_outputs: also return every earlier layer's prediction (``map_aux_logits``,
            ``map_aux_points``) for deep supervision (needs ``iterative_refine``).
        proposals: two-stage queries: a dense head on ``bev_map`` proposes elements
            (:mod:`ntt.model.proposals`; outputs ``map_heatmap``, ``map_proposal_points``) and
            the Q best become the queries' initial points (plus an embedding of their class);
            false: learnt initial reference points.
        proposal_upsample: proposal cells per ``bev_map`` cell and axis (1: the map's cells;
            2 on the default 2 m map: 1 m proposal cells, where adjacent lanes no longer share one).
        pos_scale: ``scale`` (m) of the sine encoding of reference points.
        x_range, y_range: the BEV range (m); points are a sigmoid over it.
    """

    def __init__(
        self,
        dim: int = 64,
        num_queries: int = 32,
        num_points: int = 20,
        points_per_query: int = 4,
        num_classes: int = len(MAP_CLASSES),
        num_layers: int = 2,
        num_heads: int = 4,
        ffn_dim: int = 128,
        dropout: float = 0.0,
        iterative_refine: bool = True,
        cross_attention: str = "deformable",
        num_sample_points: int = 4,
        aux_outputs: bool = True,
        proposals: bool = False,
        proposal_upsample: int = 1,
        pos_scale: float = 1.0,
        x_range: tuple[float, float] = BEV_X_RANGE,
        y_range: tuple[float, float] = BEV_Y_RANGE,
    ):
        super().__init__()
        if num_layers < 1:
            raise ValueError(f"MapDecoder needs num_layers >= 1, got {num_layers}")
        if points_per_query < 1 or num_points % points_per_query:
            raise ValueError(f"points_per_query {points_per_query} must divide num_points {num_points}")
        self.dim, self.num_queries, self.num_points = dim, num_queries, num_points
        if aux_outputs and not iterative_refine:
            raise ValueError("MapDecoder aux_outputs needs iterative_refine (a prediction per layer)")
        self.num_classes, self.points_per_query = num_classes, points_per_query
        self.aux_outputs = aux_outputs
        self.pos_scale, self.iterative_refine = pos_scale, iterative_refine
        self.bev_box = BEVBox(tuple(x_range), tuple(y_range))
        self.instance_embed = nn.Embedding(num_queries, dim)
        self.point_embed = nn.Embedding(num_points // points_per_query, dim)
        self.pos_proj = MLP(dim, dim, dim, 2)
        self.layers = nn.ModuleList(
            MapDecoderLayer(dim, num_heads, ffn_dim, dropout, cross_attention, num_sample_points)
            for _ in range(num_layers)
        )
        num_heads_reg = num_layers if iterative_refine else 1
        self.reg_heads = nn.ModuleList(MLP(dim, dim, 2 * points_per_query, 2) for _ in range(num_heads_reg))
        self.cls_head = MLP(dim, dim, num_classes + 1, 2)
        self.ref_init, self.proposal_head, self.proposal_class = None, None, None
        if proposals:
            box = (tuple(x_range), tuple(y_range))
            self.proposal_head = CentreProposalHead(dim, num_classes, num_points, *box, proposal_upsample)
            self.proposal_class = nn.Embedding(num_classes, dim)
        else:
            self.ref_init = nn.Linear(dim, 2)  # learnt initial reference points

    def _query_pos(self, ref: Tensor) -> Tensor:
        return self.pos_proj(sine_embedding(self.bev_box.to_meters(ref), self.dim, self.pos_scale))

    def _points(self, anchor: Tensor, delta: Tensor) -> Tensor:
        """Anchor points (B, Q, G, ppq or 1, 2) + head output (B, Q, G, 2 * ppq) -> normalized points
        (B, Q, G, ppq, 2): each point moves from its anchor (a point query's reference, or the
        proposal's own points) in logit space."""
        return (inverse_sigmoid(anchor) + delta.unflatten(-1, (self.points_per_query, 2))).sigmoid()

    def _initial(self, scene: dict[str, Tensor], x: Tensor) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        """(content queries (B, Q, G, D), first anchor points (B, Q, G, ppq or 1, 2), the dense
        proposal outputs): learnt references, or the selected proposals (detached)."""
        if self.proposal_head is None:
            return x, self.ref_init(x).sigmoid().unsqueeze(-2), {}
        heatmap, points = self.proposal_head(scene["bev_map"])
        dense = {"map_heatmap": heatmap, "map_proposal_points": points}
        points, cls, _ = select_proposals(heatmap, points, self.num_queries, self.proposal_head.window)
        anchor = self.bev_box.normalize(points).unflatten(2, (-1, self.points_per_query))  # (B, Q, G, ppq, 2)
        return x + self.proposal_class(cls)[:, :, None], anchor, dense

    def forward(self, scene: dict[str, Tensor]) -> dict[str, Tensor]:
        bev = scene["bev_tokens"]
        if bev.shape[-1] != self.dim:
            raise ValueError(f"MapDecoder dim {self.dim} != BEV token width {bev.shape[-1]}")
        b = bev.shape[0]
        query = self.instance_embed.weight[:, None] + self.point_embed.weight[None]  # (Q, G, D)
        x, first, dense = self._initial(scene, query.unsqueeze(0).expand(b, -1, -1, -1))
        ref = first.mean(dim=-2)  # (B, Q, G, 2) normalized
        layer_points: list[Tensor] = []  # (B, Q, P, 2) normalized, per layer
        layer_tokens: list[Tensor] = []  # (B, Q, D) instance features, per layer
        for k, layer in enumerate(self.layers):
            # later layers refine from the last references, gradients stop (Deformable DETR)
            anchor = first if k == 0 else ref.detach().unsqueeze(-2)
            x = layer(x, self._query_pos(ref), anchor.mean(dim=-2), scene)
            if self.iterative_refine:
                points = self._points(anchor, self.reg_heads[k](x))
                ref = points.mean(dim=-2)
                layer_points.append(points.flatten(2, 3))
                layer_tokens.append(x.mean(dim=2))
        if not self.iterative_refine:
            layer_points.append(self._points(first, self.reg_heads[0](x)).flatten(2, 3))
            layer_tokens.append(x.mean(dim=2))
        tokens = layer_tokens[-1]  # (B, Q, D) instance features = E_M
        out = {
            "map_logits": self.cls_head(tokens),
            "map_points": self.bev_box.to_meters(layer_points[-1]),  # (B, Q, P, 2)
            "map_tokens": tokens,
            **dense,  # map_heatmap (B, C, h, w), map_proposal_points (B, C, h, w, P, 2) with proposals
        }
        if self.aux_outputs and len(self.layers) > 1:  # (B, L - 1, Q, C + 1), (B, L - 1, Q, P, 2)
            out["map_aux_logits"] = self.cls_head(torch.stack(layer_tokens[:-1], dim=1))
            out["map_aux_points"] = self.bev_box.to_meters(torch.stack(layer_points[:-1], dim=1))
        return out


__all__ = ["MapDecoder", "MapDecoderLayer"]
