"""Map AP: vectorized map elements scored by Chamfer-distance average precision (MapTR protocol).

The protocol of MapTR's ``map_utils`` (``mean_ap.py``, ``tpfp.py``, ``tpfp_chamfer.py``), also
used by VAD, for the 4 map classes (0 divider, 1 boundary, 2 crossing, 3 centerline):

* a decoded element's class is the argmax of its 4 class probabilities
  (:func:`ntt.model.planner.base.class_probabilities`) and its score that probability; elements
  scoring below ``score_threshold`` are dropped;
* both predicted and GT polylines are resampled to ``num_sample_points`` = 100 points evenly
  spaced along their arc length (MapTR with ``eval_use_same_gt_sample_num_flag=True``, as in its
  and VAD's configs); ``None`` uses the 20 given points as they are;
* Chamfer distance (m): the mean of the two directed mean nearest-point distances,
  ``CD(P, G) = (mean_p min_g |p - g| + mean_g min_p |p - g|) / 2``, exactly MapTR's
  ``-(valid_ab + valid_ba) / 2`` over point-to-point distances (``scipy cdist``). It does not
  depend on the order of either polyline's points;
* per sample and class, predictions in score order each take their **nearest GT (smallest CD,
  over all GT of the class)**; a TP if ``CD <= threshold`` and that GT is not yet taken, else an
  FP (MapTR does not fall back to the second nearest GT); see :func:`greedy_match`;
* AP per class and threshold over the whole data set: MapTR's VOC 'area' integral
  (:func:`voc_area_ap`); a class without GT gives NaN and is left out of ``map_map``.

Keys: ``map_ap_<name>_<thr>`` (``thr`` as ``str(float)``: 0.5, 1.0, 1.5), ``map_ap_<name>`` (mean
over thresholds), ``map_map`` (mean over the classes with GT and the thresholds).

Differences from MapTR: MapTR scores come from a sigmoid head and its decoder keeps the top 50
(query, class) pairs, so one query can appear under several classes; here one prediction per
query (softmax argmax). MapTR computes CD only for pairs whose 2 m-buffered lines intersect
(-100 otherwise); here a pair is skipped when a lower bound of its CD (:func:`chamfer_lower_bound`)
exceeds the largest threshold, which provably changes no match (such a pair has CD > every
threshold, so it is never a TP, and a prediction whose nearest GT it would be is an FP at every
threshold whichever GT it is given). Ties in score
are broken by position (stable sort); MapTR's ``np.argsort`` leaves them unspecified.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ntt.metrics.average_precision import MatchedAP, scored_classes, voc_area_ap
from ntt.metrics.subsets import select_samples
from ntt.vocabulary import MAP_CLASSES

PAIR_CHUNK_ELEMENTS = 1 << 22  # point-distance matrix entries per Chamfer chunk (16 MiB in float32)
# The box-gap pre-test keeps pairs up to this relative slack beyond max_distance, so float rounding
# in the mean of chamfer_lower_bound never makes the (weaker) box gap the stricter test.
BOX_GAP_SLACK = 1e-3


def resample_polylines(points: Tensor, num_points: int) -> Tensor:
    """Polylines (..., N, 2) resampled to (..., num_points, 2) points evenly spaced along their
    arc length, first and last kept (shapely's ``interpolate`` at ``linspace(0, length, n)``,
    :func:`ntt.geometry.resample_count` batched). A zero-length polyline gives its first point."""
    n = points.shape[-2]
    seg = (points[..., 1:, :] - points[..., :-1, :]).norm(dim=-1)
    cum = torch.cat([torch.zeros_like(seg[..., :1]), seg.cumsum(dim=-1)], dim=-1)  # (..., N)
    s = torch.linspace(0.0, 1.0, num_points, dtype=points.dtype, device=points.device) * cum[..., -1:]
    end = torch.searchsorted(cum.contiguous(), s.contiguous(), right=True).clamp(1, n - 1)
    start = end - 1
    c0, c1 = cum.gather(-1, start), cum.gather(-1, end)
    frac = ((s - c0) / (c1 - c0).clamp_min(torch.finfo(points.dtype).tiny)).clamp(0.0, 1.0)
    p0 = points.gather(-2, start[..., None].expand(*start.shape, 2))
    p1 = points.gather(-2, end[..., None].expand(*end.shape, 2))
    return p0 + frac[..., None] * (p1 - p0)


def chamfer_distance(a: Tensor, b: Tensor) -> Tensor:
    """Symmetric Chamfer distance (...,) in m of point sets a (..., N, 2) and b (..., K, 2):
    ``(mean_a min_b |a - b| + mean_b min_a |a - b|) / 2`` (MapTR's)."""
    d = torch.cdist(a, b, compute_mode="donot_use_mm_for_euclid_dist")  # exact, no |a|^2 - 2ab + |b|^2
    return 0.5 * (d.amin(dim=-1).mean(dim=-1) + d.amin(dim=-2).mean(dim=-1))


def chamfer_lower_bound(a: Tensor, b: Tensor) -> Tensor:
    """A lower bound (...,) of :func:`chamfer_distance` of a (..., N, 2) and b (..., K, 2), at
    O(N + K) cost: each point's distance to the other set's axis-aligned bounding box instead of
    to its nearest point (the box contains every point of the set, so it is never farther)."""

    def to_box(p: Tensor, other: Tensor) -> Tensor:
        lo, hi = other.amin(dim=-2, keepdim=True), other.amax(dim=-2, keepdim=True)
        return ((lo - p).clamp_min(0.0) + (p - hi).clamp_min(0.0)).norm(dim=-1).mean(dim=-1)

    return 0.5 * (to_box(a, b) + to_box(b, a))


def box_gap(a: Tensor, b: Tensor) -> Tensor:
    """Distance (B, Q, M) in m between the axis-aligned bounding boxes of every a (B, Q, N, 2)
    and b (B, M, K, 2) point set: a lower bound of :func:`chamfer_lower_bound` at O(1) per pair
    (every point of a set lies in its box, so it is at least this far from the other's box)."""
    lo_a, hi_a = a.amin(dim=-2)[:, :, None], a.amax(dim=-2)[:, :, None]  # (B, Q, 1, 2)
    lo_b, hi_b = b.amin(dim=-2)[:, None], b.amax(dim=-2)[:, None]  # (B, 1, M, 2)
    return ((lo_b - hi_a).clamp_min(0.0) + (lo_a - hi_b).clamp_min(0.0)).norm(dim=-1)


def pairwise_chamfer(pred: Tensor, gt: Tensor, pairs: Tensor, max_distance: float) -> Tensor:
    """Chamfer distance (B, Q, M) of predicted (B, Q, N, 2) and GT (B, M, K, 2) polylines for the
    candidate ``pairs`` (B, Q, M) bool; ``inf`` elsewhere and where :func:`chamfer_lower_bound`
    already exceeds ``max_distance`` (such a pair can never match). The pairs whose
    :func:`box_gap` (a weaker bound) exceeds it (with ``BOX_GAP_SLACK``) are dropped first, at
    O(1) per pair: the same result, faster. Computed in chunks of at most PAIR_CHUNK_ELEMENTS
    point distances."""
    pairs = pairs & (box_gap(pred, gt) <= max_distance * (1.0 + BOX_GAP_SLACK))
    b, q, m = pairs.nonzero(as_tuple=True)
    out = torch.full(pairs.shape, torch.inf, dtype=pred.dtype, device=pred.device)
    chunk = max(1, PAIR_CHUNK_ELEMENTS // (pred.shape[-2] * gt.shape[-2]))
    for s in range(0, b.numel(), chunk):
        bi, qi, mi = b[s : s + chunk], q[s : s + chunk], m[s : s + chunk]
        p, g = pred[bi, qi], gt[bi, mi]
        near = chamfer_lower_bound(p, g) <= max_distance
        out[bi[near], qi[near], mi[near]] = chamfer_distance(p[near], g[near])
    return out


def _check_shapes(
    pred_points: Tensor, pred_logits: Tensor, gt_points: Tensor, gt_class: Tensor, gt_mask: Tensor
):
    b, q = pred_points.shape[:2]
    m = gt_points.shape[1] if gt_points.dim() == 4 else -1
    ok = (
        pred_points.dim() == 4
        and pred_points.shape[-1] == 2
        and pred_logits.shape == (b, q, len(MAP_CLASSES) + 1)
        and gt_points.dim() == 4
        and gt_points.shape[0] == b
        and gt_points.shape[-1] == 2
        and gt_class.shape == (b, m)
        and gt_mask.shape == (b, m)
    )
    if not ok:
        raise ValueError(
            "MapAP.update expects pred_points (B, Q, P, 2), pred_logits (B, Q, 5), gt_points (B, M, P, 2), "
            f"gt_class (B, M), gt_mask (B, M); got {tuple(pred_points.shape)}, {tuple(pred_logits.shape)}, "
            f"{tuple(gt_points.shape)}, {tuple(gt_class.shape)}, {tuple(gt_mask.shape)}"
        )


class MapAP(MatchedAP):
    """Chamfer-distance map AP (MapTR protocol, see the module docstring).

    Args:
        thresholds: Chamfer-distance thresholds (m); default MapTR's 0.5, 1.0, 1.5.
        classes: evaluated map class ids (0 divider, 1 boundary, 2 crossing, 3 centerline).
        score_threshold: predictions scoring below it are dropped (default 0: all kept).
        num_sample_points: points each polyline is resampled to before the Chamfer distance
            (MapTR: 100); None = use the given points.
        subset_names: None, or the evaluation subsets whose values are kept apart (matching once
            per batch for all; :class:`~ntt.metrics.subsets.SubsetMetric`).

    ``update(pred_points (B, Q, P, 2), pred_logits (B, Q, 5), gt_points (B, M, P, 2),
    gt_class (B, M) int64, gt_mask (B, M) bool, where (B,) bool | None, subsets (B, S) bool |
    None)``; ``compute()`` -> dict of python floats (``<subset>/<key>`` with ``subset_names``).
    """

    skip_taken = False
    inclusive = True

    def __init__(
        self,
        thresholds: tuple[float, ...] = (0.5, 1.0, 1.5),
        classes: tuple[int, ...] = tuple(range(len(MAP_CLASSES))),
        score_threshold: float = 0.0,
        num_sample_points: int | None = 100,
        **kwargs,
    ) -> None:
        super().__init__(thresholds, classes, len(MAP_CLASSES), **kwargs)
        if not 0.0 <= score_threshold <= 1.0:
            raise ValueError(f"score_threshold must lie in [0, 1], got {score_threshold}")
        if num_sample_points is not None and num_sample_points < 2:
            raise ValueError(f"num_sample_points must be >= 2 or None, got {num_sample_points}")
        self.score_threshold, self.num_sample_points = score_threshold, num_sample_points

    def update(
        self,
        pred_points: Tensor,
        pred_logits: Tensor,
        gt_points: Tensor,
        gt_class: Tensor,
        gt_mask: Tensor,
        where: Tensor | None = None,
        subsets: Tensor | None = None,
    ) -> None:
        _check_shapes(pred_points, pred_logits, gt_points, gt_class, gt_mask)
        member, used = self.membership(pred_points.shape[0], where, subsets, pred_points.device)
        pred_points, pred_logits, gt_points, gt_class, gt_mask = select_samples(
            used, pred_points, pred_logits, gt_points, gt_class, gt_mask
        )
        pred_points, gt_points = pred_points.detach(), gt_points.to(pred_points.dtype)
        score, label = scored_classes(pred_logits.detach())
        keep = score >= self.score_threshold
        if self.num_sample_points is not None:
            pred_points = resample_polylines(pred_points, self.num_sample_points)
            gt_points = resample_polylines(gt_points, self.num_sample_points)
        pairs = self.candidate_pairs(label, keep, gt_class, gt_mask)
        dist = pairwise_chamfer(pred_points, gt_points, pairs, max(self.thresholds))
        self._record(dist, score, label, keep, gt_class, gt_mask, member)

    def average_precision(self, tp, num_gt: int) -> float:
        return voc_area_ap(tp, num_gt)

    def subset_values(self) -> list[dict[str, float]]:
        return self.summary("map", MAP_CLASSES, per_threshold=True)
