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
the *predicted* target: the chosen candidate, plus its regressed offset with ``target_offsets``
(:mod:`ntt.model.planner.target_head`; the outputs then also hold ``target_offsets``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import Tensor

from ntt.frames import FUTURE_FRAMES, KEYFRAME_DT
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
    target_mask (B, N_t), target_point (B, 2), with offsets target_offsets (B, N_t, 2)}; see the
    module docstring for teacher forcing.

    Args:
        dim: D.  num_heads: attention heads (default 4).
        num_blocks: stacked target-head blocks (default 1).
        candidates: :class:`CandidateConfig` or a mapping of its fields (default: its defaults).
        teacher_forcing: see the module docstring (default True).
        target_offsets: regress a per-candidate offset and add it to the chosen candidate
            (default False: the paper's target is a candidate).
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
        target_offsets: bool = False,
        use_ego_status: bool = False,
        position_scale: float = 30.0,
        num_steps: int = FUTURE_FRAMES,
        candidate_features: int = 0,
    ):
        super().__init__(dim, use_ego_status, num_steps)
        self.teacher_forcing = teacher_forcing
        self.sampler = TargetCandidateSampler(candidates)
        self.target_head = TargetHead(
            dim, num_heads, num_blocks, position_scale, candidate_features, offsets=target_offsets
        )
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
        logits, offsets = self.target_head(
            cand, cand_mask, p, tokens, token_mask, self.candidate_features(batch, cand)
        )
        predicted = logits.argmax(dim=-1)
        target_point = gather_points(cand if offsets is None else cand + offsets, predicted)
        conditioning = target_point.detach()  # the offsets learn from their own loss only
        if self.training and self.teacher_forcing:
            gt_index = nearest_candidate(cand, cand_mask, batch["ego_future"][:, -1, :2])
            conditioning = gather_points(cand, gt_index.where(batch["ego_future_mask"][:, -1], predicted))
        plan = self.completion(p, tokens, token_mask, conditioning)
        out = {
            "plan": plan,
            "target_candidates": cand,
            "target_logits": logits,
            "target_mask": cand_mask,
            "target_point": target_point,
        }
        return out if offsets is None else {**out, "target_offsets": offsets}


class NTTPlanner(TargetPlanner):
    """NTT: P = NavigationEncoder(batch['nav_path']) (the navigation path, section 3).

    Extra args: p_ego (``"path_start"`` default, or ``"origin"``), see
    :func:`ntt.model.planner.navigation_encoder.ego_position`; path_features (default True; False
    is the paper's F_t = positions only): also give the target head each candidate's place relative to
    the navigation path, its arc length along the path from the path's start and its distance
    from the path (both / ``position_scale``): a target "on the route, v * 3 s ahead" is then a
    simple function of the features instead of something g_1 .. g_3 must compute from two
    positions. signed_distance (default False): that distance carries its side (+ left of the
    path, - right), which the traffic side decides (the road-level path runs along the road's
    centre). progress_prior (default False; needs path_features and ``use_ego_status``):
    **LEAK (ego status)**, a third feature, each candidate's arc length along the path minus the
    constant-speed progress v * k * 0.5 s (v = ``ego_status`` speed): how far the candidate lies
    ahead of or behind where the current speed would take the ego, so that the head scores a
    deceleration or an acceleration rather than a distance. Others as :class:`TargetPlanner`.
    """

    def __init__(
        self,
        dim: int = 64,
        *,
        p_ego: EgoPosition = "path_start",
        path_features: bool = True,
        signed_distance: bool = False,
        progress_prior: bool = False,
        **kwargs: Any,
    ):
        if progress_prior and not (path_features and kwargs.get("use_ego_status")):
            raise ValueError(
                "NTTPlanner progress_prior reads the ego speed along the path: it needs path_features=true "
                "and use_ego_status=true (LEAK)"
            )
        features = (3 if progress_prior else 2) if path_features else 0
        super().__init__(dim, candidate_features=features, **kwargs)
        self.path_features, self.signed_distance = path_features, signed_distance
        self.progress_prior = progress_prior
        self.navigation = NavigationEncoder(dim, p_ego, self.target_head.position_scale)

    def intent(self, batch: dict[str, Tensor]) -> Tensor:
        return self.navigation(batch["nav_path"])

    def candidate_features(self, batch: dict[str, Tensor], cand: Tensor) -> Tensor | None:
        """(arc length along, distance from) the navigation path, with the progress prior its
        third column (LEAK: ego status), (B, N_t, F_x) / position_scale."""
        if not self.path_features:
            return None
        distance, along = project_points(batch["nav_path"].to(cand), cand, signed=self.signed_distance)
        features = [along, distance]
        if self.progress_prior:  # LEAK: the ego status' speed
            horizon = self.num_steps * KEYFRAME_DT
            features.append(along - batch["ego_status"][:, :1].to(cand) * horizon)
        return torch.stack(features, dim=-1) / self.target_head.position_scale
