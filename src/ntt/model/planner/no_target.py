"""Without the target module (Table 2): the navigation feature P itself is the ego query,
attends to E_s, and an MLP outputs the trajectory directly (the completion head without g_4)."""

from __future__ import annotations

from torch import Tensor

from ntt.frames import FUTURE_FRAMES
from ntt.model.planner.base import PlannerBase, scene_kv
from ntt.model.planner.completion import CompletionHead
from ntt.model.planner.navigation_encoder import EgoPosition, NavigationEncoder


class NoTargetPlanner(PlannerBase):
    """forward(scene, batch) -> {plan (B, k, 2)}.

    Args:
        dim: D.  num_heads: attention heads (default 4).
        p_ego: see :func:`ntt.model.planner.navigation_encoder.ego_position` (default "path_start").
        use_ego_status: **LEAK** switch, see :class:`PlannerBase` (default False).
        position_scale: meters dividing p_ego (default 30).  num_steps: k (default 6).
    """

    def __init__(
        self,
        dim: int = 64,
        num_heads: int = 4,
        p_ego: EgoPosition = "path_start",
        use_ego_status: bool = False,
        position_scale: float = 30.0,
        num_steps: int = FUTURE_FRAMES,
    ):
        super().__init__(dim, use_ego_status, num_steps)
        self.navigation = NavigationEncoder(dim, p_ego, position_scale)
        self.completion = CompletionHead(dim, num_heads, num_steps, use_target=False)

    def forward(self, scene: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        tokens, token_mask = scene_kv(scene)
        p = self.add_ego_status(self.navigation(batch["nav_path"]), batch)
        return {"plan": self.completion(p, tokens, token_mask)}
