"""NTT: navigation path -> target point -> trajectory (NTT_METHOD.md sections 3-5).

:class:`TargetPlanner` is the two-step planner with the intent feature P left abstract; the
Table 3 variants only change where P comes from:
``NTTPlanner`` (the navigation path), ``TargetEmbPlanner`` (a learnt embedding),
``TargetCmdPlanner`` (the command, LEAK).

Teacher forcing (``teacher_forcing``, the class default True, as DenseTNT; the paper is silent;
the planner configs set False, chosen by the target search of docs/results.md): in training,
completion is conditioned on the candidate nearest the ground-truth 3 s end point (samples without
a valid 3 s future fall back to the predicted target); without it, and in eval always, on the
predicted target p_t = argmax of the target probabilities. The output ``target_point`` is always
the *predicted* target.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import Tensor

from ntt.frames import FUTURE_FRAMES
from ntt.model.planner.base import PlannerBase, gather_points, scene_kv
from ntt.model.planner.candidates import CandidateConfig, TargetCandidateSampler, nearest_candidate
from ntt.model.planner.completion import CompletionHead
from ntt.model.planner.frozen import FrozenTargetPlanner
from ntt.model.planner.navigation_encoder import EgoPosition, NavigationEncoder
from ntt.model.planner.target_head import TargetHead
from ntt.planning.polyline import project_points


class TargetPlanner(PlannerBase):
    """Intent P -> target candidates -> target head -> completion.

    forward(scene, batch) -> {plan (B, k, 2), target_candidates (B, N_t, 2), target_logits (B, N_t),
    target_mask (B, N_t), target_point (B, 2)}; see the module docstring for teacher forcing.

    Args:
        dim: D.  num_heads: attention heads (default 4).
        num_blocks: stacked target-head blocks (default 1).
        candidates: :class:`CandidateConfig` or a mapping of its fields (default: its defaults).
        teacher_forcing: see the module docstring (default True).
        use_ego_status: **LEAK** switch, see :class:`PlannerBase` (default False).
        position_scale: meters dividing positions fed to perceptrons (default 30).
        num_steps: k (default 6).
        candidate_features: F_x, the width of :meth:`candidate_features` (set by a subclass).
    """

    traceable = True  # plan_from_candidates makes no data-dependent Python decision (frozen())

    def __init__(
        self,
        dim: int = 64,
        num_heads: int = 4,
        num_blocks: int = 1,
        candidates: CandidateConfig | Mapping | None = None,
        teacher_forcing: bool = True,
        use_ego_status: bool = False,
        position_scale: float = 30.0,
        num_steps: int = FUTURE_FRAMES,
        candidate_features: int = 0,
    ):
        super().__init__(dim, use_ego_status, num_steps)
        self.teacher_forcing = teacher_forcing
        self.sampler = TargetCandidateSampler(candidates)
        self.target_head = TargetHead(dim, num_heads, num_blocks, position_scale, candidate_features)
        self.completion = CompletionHead(dim, num_heads, num_steps, True, position_scale)

    def intent(self, batch: dict[str, Tensor]) -> Tensor:
        """The intent feature P (B, D) that conditions target and trajectory."""
        raise NotImplementedError

    def candidate_features(self, batch: dict[str, Tensor], cand: Tensor) -> Tensor | None:
        """Per-candidate features (B, N_t, F_x) beside the position (None: none, F_x = 0)."""
        return None

    def frozen(self) -> FrozenTargetPlanner:
        """An inference fast path with the same outputs as this planner in eval mode (switches it
        to eval): :class:`ntt.model.planner.frozen.FrozenTargetPlanner` (a traced, frozen snapshot
        of the current weights)."""
        return FrozenTargetPlanner(self.eval())

    def forward(self, scene: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        tokens, token_mask = scene_kv(scene)
        cand, cand_mask = self.sampler(scene["map_logits"], scene["map_points"])
        return self.plan_from_candidates(batch, tokens, token_mask, cand, cand_mask)

    def plan_from_candidates(
        self,
        batch: dict[str, Tensor],
        tokens: Tensor,
        token_mask: Tensor | None,
        cand: Tensor,
        cand_mask: Tensor,
    ) -> dict[str, Tensor]:
        """Everything after the sampler: E_s (B, Q, D) with its mask (B, Q) | None (see
        :func:`scene_kv`), candidates (B, N_t, 2) m and their mask (B, N_t) -> the forward's dict.
        Its Python decisions depend on shapes only, never on values (what :meth:`frozen` traces)."""
        p = self.add_ego_status(self.intent(batch), batch)
        logits = self.target_head(
            cand, cand_mask, p, tokens, token_mask, self.candidate_features(batch, cand)
        )
        predicted = logits.argmax(dim=-1)
        target_point = conditioning = gather_points(cand, predicted)
        if self.training and self.teacher_forcing:
            gt_index = nearest_candidate(cand, cand_mask, batch["ego_future"][:, -1, :2])
            conditioning = gather_points(cand, gt_index.where(batch["ego_future_mask"][:, -1], predicted))
        plan = self.completion(p, tokens, token_mask, conditioning)
        return {
            "plan": plan,
            "target_candidates": cand,
            "target_logits": logits,
            "target_mask": cand_mask,
            "target_point": target_point,
        }


class NTTPlanner(TargetPlanner):
    """NTT: P = NavigationEncoder(batch['nav_path']) (the navigation path, section 3).

    Extra args: p_ego (``"path_start"`` default, or ``"origin"``), see
    :func:`ntt.model.planner.navigation_encoder.ego_position`; path_features (default True; False
    is the paper's F_t = positions only): also give the target head each candidate's place relative to
    the navigation path, its arc length along the path from the path's start and its distance
    from the path (both / ``position_scale``): a target "on the route, v * 3 s ahead" is then a
    simple function of the features instead of something g_1 .. g_3 must compute from two
    positions. Others as :class:`TargetPlanner`.
    """

    def __init__(
        self, dim: int = 64, *, p_ego: EgoPosition = "path_start", path_features: bool = True, **kwargs: Any
    ):
        super().__init__(dim, candidate_features=2 if path_features else 0, **kwargs)
        self.path_features = path_features
        self.navigation = NavigationEncoder(dim, p_ego, self.target_head.position_scale)

    def intent(self, batch: dict[str, Tensor]) -> Tensor:
        return self.navigation(batch["nav_path"])

    def candidate_features(self, batch: dict[str, Tensor], cand: Tensor) -> Tensor | None:
        """(arc length along, distance from) the navigation path (B, N_t, 2) / position_scale."""
        if not self.path_features:
            return None
        distance, along = project_points(batch["nav_path"].to(cand), cand)
        return torch.stack([along, distance], dim=-1) / self.target_head.position_scale
