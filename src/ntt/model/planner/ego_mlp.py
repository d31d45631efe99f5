"""AD-MLP, the "Is Ego Status All You Need?" baseline: an MLP from the ego's own motion to the plan.

**LEAKS THE ANSWER with open-loop L2 (EGO STATUS)**: it reads only ``batch['ego_history']``
(the past 2 s of ego poses) and ``batch['ego_status']`` (speed, acceleration, yaw rate at t0),
never the scene nor the navigation path. On nuScenes-like open-loop data this alone reaches
competitive L2 - the point of the baseline: a planner's L2 gain over it is what the scene and
the intent buy. Its collision rate shows what ignoring the scene costs.

    x    = concat(flatten(ego_history) (4 x 3), ego_status (3))       (B, 15)
    plan = cumsum_k(MLP(x) as k per-step displacements (k, 2))        (B, k, 2)
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ntt.frames import FUTURE_FRAMES, HISTORY_FRAMES
from ntt.model.layers import MLP
from ntt.model.planner.base import EGO_STATUS_DIM, offsets_to_plan


class EgoMLPPlanner(nn.Module):
    """forward(scene, batch) -> {plan (B, k, 2)} from ``ego_history`` (B, 4, 3) and ``ego_status``
    (B, 3) only (**LEAK**, see the module docstring); ``scene`` is not read.

    Not a :class:`~ntt.model.planner.base.PlannerBase`: it has no scene-token width D (its width
    is ``hidden_dim``, independent of the encoder) and ego status is its input, not a switch on a
    query.

    Args:
        hidden_dim: width of the hidden layers (default 256).
        num_layers: Linear layers of the MLP, >= 2 (default 3: Linear + LayerNorm + ReLU twice,
            then a Linear to the k x 2 displacements).
        use_ego_status: **LEAK**: also read ``ego_status`` (default True, AD-MLP); False reads
            the past poses only (still EGO STATUS-like: the past motion).
        num_steps: k plan waypoints (default 6).
    """

    def __init__(
        self,
        hidden_dim: int = 256,
        num_layers: int = 3,
        use_ego_status: bool = True,
        num_steps: int = FUTURE_FRAMES,
    ):
        super().__init__()
        if hidden_dim <= 0 or num_layers < 2 or num_steps <= 0:
            raise ValueError(
                "EgoMLPPlanner needs hidden_dim > 0, num_layers >= 2 and num_steps > 0, got "
                f"hidden_dim={hidden_dim}, num_layers={num_layers}, num_steps={num_steps}"
            )
        self.num_steps, self.use_ego_status = num_steps, use_ego_status
        in_dim = HISTORY_FRAMES * 3 + (EGO_STATUS_DIM if use_ego_status else 0)
        self.mlp = MLP(in_dim, hidden_dim, num_steps * 2, num_layers)

    def forward(self, scene: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        history = batch["ego_history"]
        if history.dim() != 3 or history.shape[1:] != (HISTORY_FRAMES, 3):
            raise ValueError(f"ego_history must be (B, {HISTORY_FRAMES}, 3), got {tuple(history.shape)}")
        parts = [history.flatten(1)]
        if self.use_ego_status:
            parts.append(batch["ego_status"].to(history.dtype))  # LEAK (ego status)
        return {"plan": offsets_to_plan(self.mlp(torch.cat(parts, dim=-1)), self.num_steps)}
