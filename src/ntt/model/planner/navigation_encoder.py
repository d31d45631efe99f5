"""The navigation feature P (NTT_METHOD.md section 3): a VectorNet polyline subgraph over the
*directions* of the navigation path (the route can be off by meters, its direction much less).

    d_i = p_{i+1} - p_i,  h_i = atan2(d_i.y, d_i.x),  v_i = [d_i, cos h_i, sin h_i]   (m nodes)
    F^{l+1} = concat(g_n(F^l), maxpool_nodes(g_n(F^l)) broadcast)                     (2 layers)
    P = maxpool_nodes(F^2) + g_e(p_ego)
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor, nn

from ntt.model.planner.base import perceptron

NODE_FEATURES = 4
EgoPosition = Literal["path_start", "origin"]


def navigation_node_features(nav_path: Tensor) -> Tensor:
    """Node features v_i = [d_i.x, d_i.y, cos h_i, sin h_i] (B, m, 4) of a path (B, m + 1, 2)
    (ego frame, meters); h_i = atan2(d_i.y, d_i.x) (atan2(0, 0) = 0 for a repeated point)."""
    if nav_path.dim() != 3 or nav_path.shape[-1] != 2 or nav_path.shape[1] < 2:
        raise ValueError(f"nav_path must be (B, m + 1 >= 2, 2), got {tuple(nav_path.shape)}")
    d = nav_path[:, 1:] - nav_path[:, :-1]
    h = torch.atan2(d[..., 1], d[..., 0])
    return torch.cat([d, torch.cos(h)[..., None], torch.sin(h)[..., None]], dim=-1)


def ego_position(nav_path: Tensor, p_ego: EgoPosition) -> Tensor:
    """p_ego (B, 2) in meters.

    ``"path_start"`` (default): the ego position relative to the path's start point,
    ``-nav_path[:, 0]`` (the ego is the origin of the frame the path is given in) - tells the
    planner how far (e.g. laterally) the ego is from the route.
    ``"origin"``: the paper's literal p_ego in the ego frame, always (0, 0): uninformative,
    g_e then adds a learnt constant.
    """
    if p_ego == "path_start":
        return -nav_path[:, 0]
    if p_ego == "origin":
        return torch.zeros_like(nav_path[:, 0])
    raise ValueError(f"p_ego must be 'path_start' or 'origin', got {p_ego!r}")


class SubgraphLayer(nn.Module):
    """One VectorNet subgraph layer: F (B, m, in_dim) -> concat(g_n(F), maxpool(g_n(F))) (B, m, 2 * hidden);
    g_n = Linear + LayerNorm + ReLU."""

    def __init__(self, in_dim: int, hidden_dim: int):
        super().__init__()
        self.g_n = perceptron(in_dim, hidden_dim, norm=True)

    def forward(self, nodes: Tensor) -> Tensor:
        h = self.g_n(nodes)
        pooled = h.max(dim=1, keepdim=True).values.expand_as(h)
        return torch.cat([h, pooled], dim=-1)


class NavigationEncoder(nn.Module):
    """nav_path (B, m + 1, 2) -> P (B, dim).

    Args:
        dim: width of P (= scene token width D); must be even (each layer outputs
            concat of two dim / 2 halves).
        p_ego: how p_ego is measured, see :func:`ego_position` (default ``"path_start"``).
        position_scale: meters dividing p_ego before g_e (default 30 = half the BEV length).
    """

    def __init__(self, dim: int, p_ego: EgoPosition = "path_start", position_scale: float = 30.0):
        super().__init__()
        if dim % 2:
            raise ValueError(f"NavigationEncoder dim must be even, got {dim}")
        if position_scale <= 0:
            raise ValueError(f"position_scale must be positive, got {position_scale}")
        ego_position(torch.zeros(1, 2, 2), p_ego)  # validates the option early
        self.p_ego, self.position_scale = p_ego, position_scale
        self.layers = nn.ModuleList([SubgraphLayer(NODE_FEATURES, dim // 2), SubgraphLayer(dim, dim // 2)])
        self.g_e = perceptron(2, dim, norm=False)

    def subgraph(self, nav_path: Tensor) -> Tensor:
        """F^2 (B, m, dim) of the two subgraph layers."""
        f = navigation_node_features(nav_path)
        for layer in self.layers:
            f = layer(f)
        return f

    def forward(self, nav_path: Tensor) -> Tensor:
        p_ego = ego_position(nav_path, self.p_ego) / self.position_scale
        return self.subgraph(nav_path).max(dim=1).values + self.g_e(p_ego)
