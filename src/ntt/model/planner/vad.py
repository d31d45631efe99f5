"""VAD's planner (the Table 3 baseline): a learnt ego query attends to the agent tokens E_A, then
to the map tokens E_M; an MLP on concat(ego-agent, ego-map) features outputs one plan per
command (3 x k x 2, per-step displacements cumulated), and the command selects the plan.

**LEAK**: ``batch['command']`` comes from the ground-truth future (at test time too).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ntt.frames import FUTURE_FRAMES
from ntt.model.layers import MLP, CrossAttention
from ntt.model.planner.base import PlannerBase, expand_query, offsets_to_plan
from ntt.model.planner.target_cmd import checked_command
from ntt.vocabulary import COMMANDS


def select_mode(plan_modes: Tensor, command: Tensor) -> Tensor:
    """plan_modes (B, 3, k, 2), command (B,) in {0 right, 1 left, 2 straight} -> (B, k, 2)."""
    return plan_modes[torch.arange(plan_modes.shape[0], device=plan_modes.device), command]


class VADPlanner(PlannerBase):
    """forward(scene, batch) -> {plan (B, k, 2), plan_modes (B, 3, k, 2)}.

    Args:
        dim: D.  num_heads: attention heads (default 4).
        use_ego_status: **LEAK** switch, see :class:`PlannerBase` (default False).
        num_steps: k (default 6).
    """

    def __init__(
        self, dim: int = 64, num_heads: int = 4, use_ego_status: bool = False, num_steps: int = FUTURE_FRAMES
    ):
        super().__init__(dim, use_ego_status, num_steps)
        self.ego_query = nn.Parameter(0.02 * torch.randn(dim))
        self.agent_attn = CrossAttention(dim, num_heads)
        self.map_attn = CrossAttention(dim, num_heads)
        self.plan_head = MLP(2 * dim, 2 * dim, len(COMMANDS) * num_steps * 2, num_layers=3, norm=False)

    def forward(self, scene: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        map_tokens, agent_tokens = scene["map_tokens"], scene["agent_tokens"]
        mask = scene.get("scene_mask")
        n_map = map_tokens.shape[1]
        map_mask, agent_mask = (None, None) if mask is None else (mask[:, :n_map], mask[:, n_map:])
        q = self.add_ego_status(expand_query(self.ego_query, map_tokens.shape[0]), batch)[:, None]
        q_agent = self.agent_attn(q, agent_tokens, kv_mask=agent_mask)
        q_map = self.map_attn(q_agent, map_tokens, kv_mask=map_mask)
        offsets = self.plan_head(torch.cat([q_agent, q_map], dim=-1)[:, 0])
        modes = offsets_to_plan(offsets.unflatten(-1, (len(COMMANDS), self.num_steps * 2)), self.num_steps)
        return {"plan": select_mode(modes, checked_command(batch["command"])), "plan_modes": modes}
