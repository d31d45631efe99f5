"""Motion forecasting metrics of the decoded agents: minADE, minFDE, miss rate (VAD / ViP3D style).

Protocol (end-to-end: the forecasts of *detected* agents are scored against the GT agents they
are matched to at t0):

* predictions scoring (max class probability) >= ``score_threshold`` are candidates;
* every valid GT agent of an evaluated class (default vehicle, pedestrian, cyclist) is matched
  one-to-one to a candidate of any class whose t0 centre lies within ``match_radius`` m
  (inclusive), greedily by distance (closest pair first; :func:`greedy_nearest_assignment`);
* for a matched agent with at least one valid future step (``gt_future_mask``), with the
  ``motion_modes`` positions and the GT future both absolute in the ego frame:
  minADE = min over modes of the mean displacement over the valid steps;
  minFDE = min over modes of the displacement at the last valid step (the two minima may pick
  different modes); a miss when minFDE > ``miss_threshold``.

Keys: ``motion_minade``, ``motion_minfde`` (m, mean over the matched agents with a valid future),
``motion_mr`` (% of those with a miss), ``motion_match_rate`` (% of evaluated GT agents matched).
NaN where nothing was counted. ``motion_scores`` are not used: like VAD, min over all modes.

Differences from VAD (``VAD.py``: ``assign_pred_to_gt_vip3d``, ``compute_motion_metric_vip3d``):
VAD matches by Hungarian assignment (``linear_sum_assignment``, distances above 2 m capped), not
greedily; keeps predictions scoring > 0.6 (here >= 0.5); matches only predictions *and* GT of
dynamic classes (here predictions of every class); reports car (all vehicles) and pedestrian
separately, cyclists excluded (here one pool over ``classes``); takes minADE over the first n
valid steps (the same when the valid steps are a prefix, as in this data); counts minFDE and MR
only for GT with all 6 future steps valid, at step 6 (here every counted agent, at its last valid
step); and also reports EPA = (hits - 0.5 FP) / GT, not computed here.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ntt.losses.motion_loss import last_valid_step
from ntt.metrics.average_precision import scored_classes
from ntt.metrics.detection_ap import check_agent_shapes
from ntt.metrics.subsets import SubsetMetric, select_samples
from ntt.vocabulary import AGENT_CLASSES


def greedy_nearest_assignment(dist: Tensor, radius: float) -> Tensor:
    """One-to-one assignment (B, A) int64 of GT a to prediction q (-1 = none) from distances
    dist (B, Q, A) (``inf`` = not allowed): repeatedly the closest free pair within ``radius``
    (inclusive) is matched, ties by the lower (q, a) index."""
    b, q, a = dist.shape
    match = torch.full((b, a), -1, dtype=torch.int64, device=dist.device)
    if q == 0 or a == 0:
        return match
    dist = dist.masked_fill(dist > radius, torch.inf)
    rows = torch.arange(b, device=dist.device)
    for _ in range(min(q, a)):
        d, flat = dist.flatten(1).min(dim=1)
        hit = torch.isfinite(d)
        if not bool(hit.any()):
            break
        bi, qi, ai = rows[hit], flat[hit] // a, flat[hit] % a
        match[bi, ai] = qi
        dist[bi, qi, :] = torch.inf
        dist[bi, :, ai] = torch.inf
    return match


def min_displacements(modes: Tensor, gt: Tensor, valid: Tensor) -> tuple[Tensor, Tensor]:
    """minADE and minFDE (N,) float64 in m of forecasts modes (N, K, T, 2) against GT futures
    gt (N, T, 2) whose valid steps are ``valid`` (N, T) bool (at least one per row): the min over
    modes of the mean displacement over the valid steps, and of the displacement at the last
    valid step. Invalid GT steps may hold anything (even NaN)."""
    err = (modes.double() - gt[:, None].double()).norm(dim=-1)  # (N, K, T)
    ade = torch.where(valid[:, None], err, 0.0).sum(dim=-1) / valid.sum(dim=-1, keepdim=True)
    last = last_valid_step(valid)[:, None, None].expand(-1, err.shape[1], 1)
    return ade.amin(dim=-1), err.gather(-1, last).squeeze(-1).amin(dim=-1)


class MotionMetrics(SubsetMetric):
    """minADE / minFDE / miss rate / match rate of the forecasts (see the module docstring).

    Args:
        match_radius: max t0 centre distance (m) of a prediction matched to a GT agent (VAD: 2).
        miss_threshold: minFDE (m) above which a matched agent is a miss (VAD: 2).
        score_threshold: min class probability of a prediction to be matched.
        classes: GT agent class ids evaluated (default vehicle, pedestrian, cyclist).
        subset_names: None, or the evaluation subsets whose values are kept apart (matching once
            per batch for all; :class:`~ntt.metrics.subsets.SubsetMetric`).

    ``update(pred_box (B, Q, 5), pred_logits (B, Q, 5), motion_modes (B, Q, K, T, 2),
    motion_scores (B, Q, K), gt_box (B, A, 5), gt_class (B, A), gt_future (B, A, T, >= 2),
    gt_future_mask (B, A, T), gt_mask (B, A), where (B,) | None, subsets (B, S) | None)``.
    States: per-subset (S,) float64 sums.
    """

    def __init__(
        self,
        match_radius: float = 2.0,
        miss_threshold: float = 2.0,
        score_threshold: float = 0.5,
        classes: tuple[int, ...] = (0, 1, 2),
        subset_names: tuple[str, ...] | None = None,
        **kwargs,
    ) -> None:
        super().__init__(subset_names, **kwargs)
        if match_radius <= 0 or miss_threshold <= 0:
            raise ValueError(
                f"match_radius and miss_threshold must be > 0, got {match_radius}, {miss_threshold}"
            )
        if not 0.0 <= score_threshold <= 1.0:
            raise ValueError(f"score_threshold must lie in [0, 1], got {score_threshold}")
        if not classes or any(not 0 <= int(c) < len(AGENT_CLASSES) for c in classes):
            raise ValueError(f"classes must be agent class ids in [0, {len(AGENT_CLASSES)}), got {classes}")
        self.match_radius, self.miss_threshold, self.score_threshold = (
            match_radius,
            miss_threshold,
            score_threshold,
        )
        self.classes = tuple(int(c) for c in classes)
        for name in ("sum_ade", "sum_fde", "misses", "num_counted", "num_gt", "num_matched"):
            zeros = torch.zeros(self.num_subsets, dtype=torch.float64)
            self.add_state(name, default=zeros, dist_reduce_fx="sum")

    def update(
        self,
        pred_box: Tensor,
        pred_logits: Tensor,
        motion_modes: Tensor,
        motion_scores: Tensor,
        gt_box: Tensor,
        gt_class: Tensor,
        gt_future: Tensor,
        gt_future_mask: Tensor,
        gt_mask: Tensor,
        where: Tensor | None = None,
        subsets: Tensor | None = None,
    ) -> None:
        check_agent_shapes("MotionMetrics", pred_box, pred_logits, gt_box, gt_class, gt_mask)
        b, q, a = *pred_box.shape[:2], gt_box.shape[1]
        if (
            motion_modes.dim() != 5
            or motion_modes.shape[:2] != (b, q)
            or motion_modes.shape[-1] != 2
            or motion_scores.shape != motion_modes.shape[:3]
            or gt_future.shape[:3] != (b, a, motion_modes.shape[3])
            or gt_future_mask.shape != gt_future.shape[:3]
        ):
            raise ValueError(
                "MotionMetrics.update expects motion_modes (B, Q, K, T, 2), motion_scores (B, Q, K), "
                f"gt_future (B, A, T, >=2), gt_future_mask (B, A, T); got {tuple(motion_modes.shape)}, "
                f"{tuple(motion_scores.shape)}, {tuple(gt_future.shape)}, {tuple(gt_future_mask.shape)}"
            )
        member, used = self.membership(b, where, subsets, pred_box.device)
        pred_box, pred_logits, motion_modes, gt_box, gt_class, gt_future, gt_future_mask, gt_mask = (
            select_samples(
                used,
                pred_box,
                pred_logits,
                motion_modes,
                gt_box,
                gt_class,
                gt_future,
                gt_future_mask,
                gt_mask,
            )
        )
        score, _ = scored_classes(pred_logits.detach())
        evaluated = gt_mask.bool() & torch.isin(gt_class, torch.tensor(self.classes, device=gt_class.device))
        xy = pred_box[..., :2].detach()
        dist = torch.cdist(xy, gt_box[..., :2].to(xy.dtype), compute_mode="donot_use_mm_for_euclid_dist")
        allowed = (score >= self.score_threshold)[:, :, None] & evaluated[:, None, :]
        match = greedy_nearest_assignment(dist.masked_fill(~allowed, torch.inf), self.match_radius)  # (B, A)
        matched = match >= 0

        steps = gt_future_mask.bool().sum(dim=-1)  # (B, A)
        counted = matched & (steps > 0)
        bi, ai = counted.nonzero(as_tuple=True)
        min_ade, min_fde = min_displacements(
            motion_modes.detach()[bi, match[bi, ai]], gt_future[bi, ai, :, :2], gt_future_mask.bool()[bi, ai]
        )
        in_subset = member[bi]  # (N, S): the subsets of each counted agent's sample
        miss = min_fde > self.miss_threshold
        for s in range(self.num_subsets):
            # the subset's agents in the order they have when it is matched alone: same float64 sums
            sel = in_subset[:, s]
            self.sum_ade[s] += min_ade[sel].sum()
            self.sum_fde[s] += min_fde[sel].sum()
            self.misses[s] += miss[sel].sum()
        per_sample = torch.stack([counted.sum(dim=1), evaluated.sum(dim=1), matched.sum(dim=1)])  # (3, B)
        counts = per_sample.double() @ member.double()  # (3, S) integer counts: exact
        self.num_counted += counts[0]
        self.num_gt += counts[1]
        self.num_matched += counts[2]

    def subset_values(self) -> list[dict[str, float]]:
        def ratio(num: Tensor, den: Tensor, scale: float = 1.0) -> float:
            return float(scale * num / den) if den > 0 else float("nan")

        return [
            {
                "motion_minade": ratio(self.sum_ade[s], self.num_counted[s]),
                "motion_minfde": ratio(self.sum_fde[s], self.num_counted[s]),
                "motion_mr": ratio(self.misses[s], self.num_counted[s], 100.0),
                "motion_match_rate": ratio(self.num_matched[s], self.num_gt[s], 100.0),
            }
            for s in range(self.num_subsets)
        ]
