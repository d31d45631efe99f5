"""The agent decoder (DETR-style detection + VAD-style interaction and motion) -> E_A.

1. Detection: Q_a queries, each with a reference centre (normalized BEV coordinates, see
   :class:`ntt.model.layers.BEVBox`; learnt, or with ``proposals`` the centre of one of the best
   dense proposals, :mod:`ntt.model.proposals`) whose sine encoding is its positional query, run L decoder
   layers (self-attention, cross-attention to the BEV — global, or deformable around the reference
   centre, :mod:`ntt.model.bev_attention` — FFN). With ``iterative_refine`` each layer's box head
   moves the reference centre for the next layer (Deformable DETR's box refinement, gradients
   stopped between layers); ``aux_outputs`` returns every earlier layer's detections. Heads:
   ``agent_logits`` (C + 1, last = no-object); ``agent_box`` x, y = sigmoid(logit(ref) + delta)
   over the BEV range, length, width = softplus (m), yaw = atan2(predicted sin, predicted cos);
   ``agent_vel`` (m/s, ego frame).
2. Interaction: agent-agent self-attention and agent-map cross-attention to E_M (positions of the
   predicted boxes / map elements, detached, as positional encodings), FFN -> ``agent_tokens`` E_A.
3. Motion: E_A + a learnt mode embedding -> per-step offsets (cumulative sum added to the
   predicted centre: ``motion_modes`` are absolute ego-frame positions) and ``motion_scores``.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE, FUTURE_FRAMES
from ntt.model.bev_attention import bev_cross_attention, read_bev
from ntt.model.layers import (
    MLP,
    BEVBox,
    CrossAttention,
    FeedForward,
    SelfAttention,
    inverse_sigmoid,
    sine_embedding,
)
from ntt.model.proposals import CentreProposalHead, select_proposals
from ntt.vocabulary import AGENT_CLASSES

BOX_PARAMS = 8  # dx, dy (logit space), length, width (pre-softplus), sin, cos, vx, vy


class DetectionLayer(nn.Module):
    """Query self-attention, cross-attention to the BEV, FFN (DETR order).

    forward(x (B, Q, D), pos (B, Q, D), ref (B, Q, 2) normalized reference centres, scene: the
    encoder outputs) -> (B, Q, D).
    """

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
        self.self_attn = SelfAttention(dim, num_heads, dropout)
        self.cross_attn = bev_cross_attention(dim, num_heads, cross_attention, num_sample_points, dropout)
        self.ffn = FeedForward(dim, ffn_dim, dropout)

    def forward(self, x: Tensor, pos: Tensor, ref: Tensor, scene: dict[str, Tensor]) -> Tensor:
        return self.ffn(read_bev(self.cross_attn, self.self_attn(x, pos=pos), pos, ref, scene))


class InteractionLayer(nn.Module):
    """Agent-agent self-attention, agent-map cross-attention, FFN: (B, Q_a, D) -> (B, Q_a, D)."""

    def __init__(self, dim: int, num_heads: int, ffn_dim: int, dropout: float = 0.0):
        super().__init__()
        self.agent_agent = SelfAttention(dim, num_heads, dropout)
        self.agent_map = CrossAttention(dim, num_heads, dropout)
        self.ffn = FeedForward(dim, ffn_dim, dropout)

    def forward(self, x: Tensor, pos: Tensor, map_tokens: Tensor, map_pos: Tensor) -> Tensor:
        x = self.agent_agent(x, pos=pos)
        x = self.agent_map(x, map_tokens, query_pos=pos, key_pos=map_pos)
        return self.ffn(x)


class AgentDecoder(nn.Module):
    """BEV tokens + map decoder outputs -> agent detections, E_A and motion modes.

    Args:
        dim: token width D (must equal the encoder's).
        num_queries: Q_a agent queries.
        num_classes: agent classes C (vehicle, pedestrian, cyclist, obstacle).
        num_layers: detection decoder layers.
        num_interaction_layers: agent-agent / agent-map layers producing E_A.
        num_heads, ffn_dim, dropout: attention sizes.
        cross_attention: ``"global"`` or ``"deformable"`` reading of the BEV (:mod:`ntt.model.bev_attention`).
        num_sample_points: K samples per head of deformable attention.
        iterative_refine: each layer's box head moves the reference centre for the next layer.
        aux_outputs: also return every earlier layer's ``agent_aux_logits`` (B, L - 1, Q, C + 1),
            ``agent_aux_box`` (B, L - 1, Q, 5), ``agent_aux_vel`` (B, L - 1, Q, 2) for deep
            supervision (needs ``iterative_refine``).
        proposals: two-stage queries: a dense head on ``bev_map`` proposes agent centres
            (:mod:`ntt.model.proposals`; outputs ``agent_heatmap``, ``agent_proposal_centre``) and
            the Q best become the queries' reference centres (plus an embedding of their class);
            false: learnt reference centres. Agents closer together than the proposal cells and the
            3 x 3 suppression tell apart (cones, parked bicycles ~0.7 m apart) share proposals.
        proposal_upsample: proposal cells per ``bev_map`` cell and axis (1: the map's cells).
        num_modes: N_a motion modes (6).
        future_steps: motion steps (6, 0.5 s apart).
        pos_scale: ``scale`` (m) of the sine encoding of positions.
        x_range, y_range: the BEV range (m); box centres are a sigmoid over it.
    """

    def __init__(
        self,
        dim: int = 64,
        num_queries: int = 32,
        num_classes: int = len(AGENT_CLASSES),
        num_layers: int = 2,
        num_interaction_layers: int = 1,
        num_heads: int = 4,
        ffn_dim: int = 128,
        dropout: float = 0.0,
        cross_attention: str = "deformable",
        num_sample_points: int = 4,
        iterative_refine: bool = True,
        aux_outputs: bool = True,
        proposals: bool = False,
        proposal_upsample: int = 1,
        num_modes: int = 6,
        future_steps: int = FUTURE_FRAMES,
        pos_scale: float = 1.0,
        x_range: tuple[float, float] = BEV_X_RANGE,
        y_range: tuple[float, float] = BEV_Y_RANGE,
    ):
        super().__init__()
        if num_layers < 1 or num_interaction_layers < 1:
            raise ValueError(f"AgentDecoder needs >= 1 layer, got {num_layers}, {num_interaction_layers}")
        if aux_outputs and not iterative_refine:
            raise ValueError("AgentDecoder aux_outputs needs iterative_refine (a prediction per layer)")
        self.dim, self.num_queries, self.num_classes = dim, num_queries, num_classes
        self.iterative_refine, self.aux_outputs = iterative_refine, aux_outputs
        self.num_modes, self.future_steps, self.pos_scale = num_modes, future_steps, pos_scale
        self.bev_box = BEVBox(tuple(x_range), tuple(y_range))
        self.query_embed = nn.Embedding(num_queries, dim)
        self.ref_embed, self.proposal_head, self.proposal_class = None, None, None
        if proposals:
            box = (tuple(x_range), tuple(y_range))
            self.proposal_head = CentreProposalHead(dim, num_classes, 1, *box, proposal_upsample)
            self.proposal_class = nn.Embedding(num_classes, dim)
        else:
            self.ref_embed = nn.Embedding(num_queries, 2)  # reference centres, logit space
            nn.init.uniform_(self.ref_embed.weight, -2.0, 2.0)
        self.pos_proj = MLP(dim, dim, dim, 2)
        self.layers = nn.ModuleList(
            DetectionLayer(dim, num_heads, ffn_dim, dropout, cross_attention, num_sample_points)
            for _ in range(num_layers)
        )
        self.cls_head = MLP(dim, dim, num_classes + 1, 2)
        self.box_head = MLP(dim, dim, BOX_PARAMS, 2)
        self.interaction = nn.ModuleList(
            InteractionLayer(dim, num_heads, ffn_dim, dropout) for _ in range(num_interaction_layers)
        )
        self.mode_embed = nn.Embedding(num_modes, dim)
        self.traj_head = MLP(dim, dim, future_steps * 2, 2)
        self.score_head = MLP(dim, dim, 1, 2)

    def _initial(self, scene: dict[str, Tensor], b: int) -> tuple[Tensor, Tensor, dict[str, Tensor]]:
        """(content queries (B, Q, D), reference centre logits (B, Q, 2), the dense proposal outputs):
        learnt references, or the selected proposals' centres (detached)."""
        x = self.query_embed.weight.unsqueeze(0).expand(b, -1, -1)
        if self.proposal_head is None:
            return x, self.ref_embed.weight.unsqueeze(0).expand(b, -1, -1), {}
        heatmap, centres = self.proposal_head(scene["bev_map"])
        window = self.proposal_head.window
        chosen, cls, _ = select_proposals(heatmap, centres, self.num_queries, window)  # (B, Q, 1, 2) m
        ref = inverse_sigmoid(self.bev_box.normalize(chosen[:, :, 0]))
        dense = {"agent_heatmap": heatmap, "agent_proposal_centre": centres}
        return x + self.proposal_class(cls), ref, dense

    def _pos(self, xy: Tensor) -> Tensor:
        """Positional query (..., D) of ego-frame positions (..., 2) in meters."""
        return self.pos_proj(sine_embedding(xy, self.dim, self.pos_scale))

    def forward(self, scene: dict[str, Tensor]) -> dict[str, Tensor]:
        bev = scene["bev_tokens"]
        if bev.shape[-1] != self.dim:
            raise ValueError(f"AgentDecoder dim {self.dim} != BEV token width {bev.shape[-1]}")
        b = bev.shape[0]
        x, ref, dense = self._initial(scene, b)  # (B, Q, D), (B, Q, 2) logits
        query_pos = self._pos(self.bev_box.to_meters(ref.sigmoid()))
        layers: list[tuple[Tensor, Tensor, Tensor]] = []  # per layer: features, box params, reference
        for k, layer in enumerate(self.layers):
            x = layer(x, query_pos, ref.sigmoid(), scene)
            if self.iterative_refine or k == len(self.layers) - 1:
                layers.append((x, self.box_head(x), ref))
            if self.iterative_refine and k < len(self.layers) - 1:
                ref = (ref + layers[-1][1][..., 0:2]).detach()  # the next layer's reference centre
                query_pos = self._pos(self.bev_box.to_meters(ref.sigmoid()))
        box, vel = self._boxes(layers[-1][1], layers[-1][2])
        centre = box[..., :2]

        map_pts = scene["map_points"].detach()
        map_pos = self._pos(map_pts.mean(dim=2))  # (B, Q_m, D) at each element's mean point
        agent_pos = self._pos(centre.detach())
        e_a = x
        for layer in self.interaction:
            e_a = layer(e_a, agent_pos, scene["map_tokens"], map_pos)

        mode_feat = e_a.unsqueeze(2) + self.mode_embed.weight  # (B, Q, K, D)
        offsets = self.traj_head(mode_feat).unflatten(-1, (self.future_steps, 2))  # (B, Q, K, T, 2)
        out = {
            "agent_logits": self.cls_head(x),
            "agent_box": box,
            "agent_vel": vel,
            "agent_tokens": e_a,
            "motion_modes": centre[:, :, None, None] + offsets.cumsum(dim=3),
            "motion_scores": self.score_head(mode_feat).squeeze(-1),
            **dense,  # agent_heatmap (B, C, h, w), agent_proposal_centre (B, C, h, w, 1, 2) with proposals
        }
        if self.aux_outputs and len(layers) > 1:
            aux = [self._boxes(p, r) for _, p, r in layers[:-1]]
            out["agent_aux_logits"] = self.cls_head(torch.stack([f for f, _, _ in layers[:-1]], dim=1))
            out["agent_aux_box"] = torch.stack([bx for bx, _ in aux], dim=1)
            out["agent_aux_vel"] = torch.stack([v for _, v in aux], dim=1)
        return out

    def _boxes(self, p: Tensor, ref: Tensor) -> tuple[Tensor, Tensor]:
        """Box head output (B, Q, 8) + reference centre logits (B, Q, 2) -> boxes (B, Q, 5) x, y,
        length, width, yaw (m, rad) and velocities (B, Q, 2) m/s."""
        centre = self.bev_box.to_meters((ref + p[..., 0:2]).sigmoid())
        size = F.softplus(p[..., 2:4])
        yaw = p[..., 4].atan2(p[..., 5])  # atan2(sin, cos)
        return torch.cat([centre, size, yaw.unsqueeze(-1)], dim=-1), p[..., 6:8]


__all__ = ["AgentDecoder", "InteractionLayer"]
