"""Pieces every planner shares: the single-layer perceptron, class scores of the decoded scene,
the ego-status switch and the plan decoding.

Plan representation (every planner): the plan head outputs k = 6 per-step displacements
(meters, ego frame at t0); the plan is their cumulative sum, i.e. **absolute waypoints** (B, k, 2)
with the ego at the origin before step 1 (VAD's convention).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ntt.frames import FUTURE_FRAMES
from ntt.model.layers import MLP

EGO_STATUS_DIM = 3  # speed m/s, acceleration m/s^2, yaw rate rad/s (see docs/architecture.md)


def perceptron(in_dim: int, out_dim: int, norm: bool = True) -> nn.Sequential:
    """A single-layer perceptron: Linear (+ LayerNorm) + ReLU (VectorNet's g).

    ``norm=False`` is used where the input is a raw 2-D position: LayerNorm over a linear map of
    a point largely cancels its distance from the origin, which is the information wanted there.
    The ReLU works in place (its input is always a fresh tensor no backward needs).
    """
    layers: list[nn.Module] = [nn.Linear(in_dim, out_dim)]
    if norm:
        layers.append(nn.LayerNorm(out_dim))
    layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


def perceptron_of_concat(g: nn.Sequential, parts: list[Tensor]) -> Tensor:
    """``g(concat(parts, -1))`` for a :func:`perceptron` ``g``, without building the concatenation:
    its Linear is split by input blocks, so a part (B, 1, d_i) shared by every token is
    projected once and broadcast. parts: (B, N | 1, d_i) -> (B, N, out_dim).

    The projections are summed in place into the largest one (fresh products, so autograd is
    unaffected); the bias joins the first part.
    """
    linear = g[0]
    widths = [part.shape[-1] for part in parts]
    if sum(widths) != linear.in_features:
        raise ValueError(
            f"parts have {sum(widths)} features in all, the perceptron takes {linear.in_features}"
        )
    weights = linear.weight.split(widths, dim=1)
    terms = [nn.functional.linear(parts[0], weights[0], linear.bias)]
    terms += [nn.functional.linear(part, w) for part, w in zip(parts[1:], weights[1:], strict=True)]
    out = max(terms, key=Tensor.numel)
    for term in terms:
        if term is not out:
            out.add_(term)
    return g[1:](out)


def class_probabilities(logits: Tensor) -> Tensor:
    """Class probabilities (..., C) of decoded instances from logits (..., C + 1) whose last class
    is no-object (softmax over all C + 1, the no-object column dropped)."""
    return logits.softmax(dim=-1)[..., :-1]


def offsets_to_plan(offsets: Tensor, num_steps: int) -> Tensor:
    """Per-step displacements (B, ..., num_steps * 2) -> absolute waypoints (B, ..., num_steps, 2)
    (cumulative sum over steps)."""
    return offsets.unflatten(-1, (num_steps, 2)).cumsum(dim=-2)


class PlannerBase(nn.Module):
    """Base of every planner: ``forward(scene, batch) -> dict`` with at least ``plan`` (B, k, 2).

    Args:
        dim: token width D of the scene encoder (E_s is (B, Q, D)).
        use_ego_status: **LEAKS THE ANSWER with open-loop L2** ("Is Ego Status All You Need?"):
            when True an MLP embedding of ``batch['ego_status']`` (B, 3) is added to the ego
            query / navigation feature P. Default False.
        num_steps: k, plan waypoints (0.5 s apart; default 6 = 3 s).
    """

    def __init__(self, dim: int, use_ego_status: bool = False, num_steps: int = FUTURE_FRAMES):
        super().__init__()
        if dim <= 0 or num_steps <= 0:
            raise ValueError(f"dim and num_steps must be positive, got dim={dim}, num_steps={num_steps}")
        self.dim, self.num_steps, self.use_ego_status = dim, num_steps, use_ego_status
        self.ego_status_mlp = MLP(EGO_STATUS_DIM, dim, dim, num_layers=2) if use_ego_status else None

    def add_ego_status(self, query: Tensor, batch: dict[str, Tensor]) -> Tensor:
        """query (B, D) (+ MLP(ego_status) when ``use_ego_status``, LEAK) -> (B, D)."""
        if self.ego_status_mlp is None:
            return query
        return query + self.ego_status_mlp(batch["ego_status"].to(query.dtype))


def scene_kv(scene: dict[str, Tensor]) -> tuple[Tensor, Tensor | None]:
    """E_s (B, Q_m + Q_a, D) and its validity mask (B, Q_m + Q_a) bool (True = valid), or None
    when every token is valid (the same attention, without the masking work)."""
    mask = scene.get("scene_mask")
    return scene["scene_tokens"], None if mask is None or bool(mask.all()) else mask


def expand_query(query: Tensor, batch_size: int) -> Tensor:
    """A learnt query (D,) -> (B, D)."""
    return query.unsqueeze(0).expand(batch_size, -1)


def gather_points(points: Tensor, index: Tensor) -> Tensor:
    """points (B, N, 2), index (B,) long -> the indexed points (B, 2)."""
    return torch.gather(points, 1, index.view(-1, 1, 1).expand(-1, 1, points.shape[-1])).squeeze(1)
