"""Average precision of scored, class-labelled predictions matched greedily to ground truth.

Shared by :class:`ntt.metrics.map_ap.MapAP` (MapTR's protocol) and
:class:`ntt.metrics.detection_ap.DetectionAP` (the nuScenes detection protocol). Both:

1. give every prediction a class (the argmax class) and a score (its probability);
2. per sample, visit the predictions in descending score order and match each to a ground-truth
   element of the same class when their distance passes the threshold (one GT per prediction,
   one prediction per GT); a matched prediction is a true positive (TP), any other a false
   positive (FP). Matching runs once per distance threshold;
3. per class, sort every prediction of the data set by score and compute the AP of the
   resulting precision-recall curve.

The two protocols differ in the matching rule (``skip_taken``, ``inclusive``) and in the AP
integral (:func:`voc_area_ap`, :func:`nuscenes_ap`); see those and :func:`greedy_match`.

The metric states are per-prediction ``cat`` lists (score, class, TP per threshold, the subsets
of its sample) and GT counts per (subset, class) (``sum``), so the metric syncs across devices;
the matching runs in ``update``, once per batch for every subset
(:class:`~ntt.metrics.subsets.SubsetMetric`): matching is per sample, so a subset's AP is the AP
of the predictions and GT of its samples.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from ntt.metrics.subsets import SubsetMetric
from ntt.model.planner.base import class_probabilities


def greedy_match(
    dist: Tensor, score: Tensor, thresholds: Tensor, *, skip_taken: bool, inclusive: bool
) -> Tensor:
    """True positives (B, P, T) bool of predictions matched greedily in score order.

    Args:
        dist: (B, P, G) distance (m) of prediction p to GT g of the same sample; ``inf`` where the
            pair may not match (other class, padded GT, dropped prediction).
        score: (B, P) prediction scores; higher is visited first (stable sort: ties by index).
        thresholds: (T,) distance thresholds (m); matching runs independently per threshold.
        skip_taken: True = nuScenes (``accumulate`` in the devkit): the prediction takes the
            nearest GT **not yet taken**. False = MapTR (``custom_tpfp_gen``): the prediction's
            nearest GT over all GT is fixed first; if that GT is already taken it is an FP, even
            when another free GT is within the threshold.
        inclusive: True = a match needs ``dist <= threshold`` (MapTR: ``-chamfer >= -thr``);
            False = ``dist < threshold`` (nuScenes).
    """
    b, p, g = dist.shape
    t = thresholds.numel()
    tp = torch.zeros(b, p, t, dtype=torch.bool, device=dist.device)
    if b == 0 or p == 0 or g == 0:
        return tp
    # A prediction that can match nothing changes nothing: visit those last and stop before them.
    can_match = torch.isfinite(dist).any(dim=-1)
    key = torch.where(can_match, score, torch.full_like(score, -torch.inf))
    order = torch.sort(key, dim=1, descending=True, stable=True).indices  # (B, P)
    steps = int(can_match.sum(dim=1).max())
    taken = torch.zeros(b, t, g, dtype=torch.bool, device=dist.device)
    rows, cols = torch.arange(b, device=dist.device), torch.arange(t, device=dist.device)
    best_d, best_g = dist.min(dim=-1)  # (B, P): MapTR's fixed nearest GT
    thr = thresholds.to(dist.dtype)
    for r in range(steps):
        q = order[:, r]
        if skip_taken:
            d, gt = dist[rows, q][:, None, :].masked_fill(taken, torch.inf).min(dim=-1)  # (B, T)
            free = torch.ones_like(d, dtype=torch.bool)
        else:
            d, gt = best_d[rows, q][:, None].expand(b, t), best_g[rows, q][:, None].expand(b, t)
            free = ~taken.gather(2, gt[..., None]).squeeze(-1)
        close = d <= thr if inclusive else d < thr
        hit = close & free  # (B, T)
        taken[rows[:, None], cols[None, :], gt] |= hit
        tp[rows, q] = hit
    return tp


def voc_area_ap(tp: np.ndarray, num_gt: int) -> float:
    """MapTR's AP (``average_precision(mode='area')``, the VOC 2010+ / mmdet 'area' method).

    tp: (N,) bool, the data set's predictions of one class in descending score order. Precision
    is made monotone from the right (the envelope), then integrated over recall steps, with
    recall padded by 0 and 1 and precision by 0 and 0.
    """
    tp = np.asarray(tp, dtype=np.float64)
    tpc, fpc = np.cumsum(tp), np.cumsum(1.0 - tp)
    eps = np.finfo(np.float32).eps
    recall = tpc / max(num_gt, eps)
    precision = tpc / np.maximum(tpc + fpc, eps)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.maximum.accumulate(np.concatenate([[0.0], precision, [0.0]])[::-1])[::-1]
    i = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[i + 1] - mrec[i]) * mpre[i + 1]))


def check_clipping(min_recall: float, min_precision: float) -> None:
    """Raise ValueError unless 0 <= min_recall <= 1 and 0 <= min_precision < 1 (nuScenes AP)."""
    if not 0 <= min_precision < 1 or not 0 <= min_recall <= 1:
        raise ValueError(
            f"need 0 <= min_recall <= 1 and 0 <= min_precision < 1, got {min_recall}, {min_precision}"
        )


def nuscenes_ap(tp: np.ndarray, num_gt: int, min_recall: float = 0.1, min_precision: float = 0.1) -> float:
    """The nuScenes devkit's AP (``accumulate`` + ``calc_ap``).

    tp: (N,) bool in descending score order. Precision is linearly interpolated (``np.interp``,
    0 beyond the highest recall reached; no monotone envelope) at the 101 recalls 0, 0.01, .., 1;
    the bins at recall <= ``min_recall`` are dropped, ``min_precision`` is subtracted (negative ->
    0) and the mean is rescaled by ``1 / (1 - min_precision)``. No TP at all gives 0.
    """
    check_clipping(min_recall, min_precision)
    tp = np.asarray(tp, dtype=np.float64)
    if tp.sum() == 0:
        return 0.0
    tpc, fpc = np.cumsum(tp), np.cumsum(1.0 - tp)
    precision = np.interp(np.linspace(0.0, 1.0, 101), tpc / float(num_gt), tpc / (tpc + fpc), right=0)
    precision = precision[round(100 * min_recall) + 1 :] - min_precision
    return float(np.mean(np.clip(precision, 0.0, None))) / (1.0 - min_precision)


def scored_classes(logits: Tensor) -> tuple[Tensor, Tensor]:
    """Score (..., ) and class (...,) int64 of decoded instances from logits (..., C + 1) whose
    last column is no-object: the argmax of the C class probabilities and that probability."""
    return class_probabilities(logits).max(dim=-1)


def _cat(state: Tensor | list[Tensor], empty: Tensor) -> Tensor:
    """A ``cat`` state as one tensor (a list before sync, a tensor after); ``empty`` if no item."""
    if isinstance(state, Tensor):
        return state
    return torch.cat(state) if state else empty


class MatchedAP(SubsetMetric):
    """Base of the AP metrics: records (score, class, TP per threshold, subsets of the sample) per
    prediction and the GT count per (subset, class); :meth:`ap_tables` gives AP (S, C, T), NaN for
    a class without GT in the subset.

    Subclasses set ``skip_taken`` / ``inclusive`` (see :func:`greedy_match`) and
    :meth:`average_precision`, and call :meth:`_record` from ``update``. ``subset_names``: see
    :class:`~ntt.metrics.subsets.SubsetMetric`.
    """

    skip_taken: bool
    inclusive: bool

    def __init__(
        self,
        thresholds: tuple[float, ...],
        classes: tuple[int, ...],
        num_classes: int,
        subset_names: tuple[str, ...] | None = None,
        **kwargs,
    ) -> None:
        super().__init__(subset_names, **kwargs)
        if not thresholds or any(float(t) <= 0 for t in thresholds):
            raise ValueError(f"thresholds must be a non-empty list of positive distances, got {thresholds}")
        if (
            not classes
            or len(set(classes)) != len(classes)
            or any(not 0 <= int(c) < num_classes for c in classes)
        ):
            raise ValueError(f"classes must be distinct ids in [0, {num_classes}), got {classes}")
        self.thresholds = tuple(float(t) for t in thresholds)
        self.classes = tuple(int(c) for c in classes)
        self.num_classes = num_classes
        self.add_state("score", default=[], dist_reduce_fx="cat")
        self.add_state("label", default=[], dist_reduce_fx="cat")
        self.add_state("tp", default=[], dist_reduce_fx="cat")
        self.add_state("member", default=[], dist_reduce_fx="cat")  # (N, S) uint8: sample in subset
        self.add_state(
            "num_gt",
            default=torch.zeros(self.num_subsets, len(self.classes), dtype=torch.float64),
            dist_reduce_fx="sum",
        )

    def candidate_pairs(self, label: Tensor, keep: Tensor, gt_class: Tensor, gt_valid: Tensor) -> Tensor:
        """(B, P, G) bool: prediction p (class ``label``, kept by ``keep`` (B, P)) may match GT g
        (``gt_class``, ``gt_valid`` (B, G)): same evaluated class, both valid."""
        keep = self._evaluated(label, keep)
        gt_valid = self._evaluated(gt_class, gt_valid)
        return keep[:, :, None] & gt_valid[:, None, :] & (label[:, :, None] == gt_class[:, None, :])

    def _evaluated(self, label: Tensor, valid: Tensor) -> Tensor:
        """``valid`` restricted to the evaluated classes (same shape, bool)."""
        return valid.bool() & torch.isin(label, torch.tensor(self.classes, device=label.device))

    def _record(
        self,
        dist: Tensor,
        score: Tensor,
        label: Tensor,
        keep: Tensor,
        gt_class: Tensor,
        gt_valid: Tensor,
        member: Tensor,
    ) -> None:
        """Match and store one batch. dist (B, P, G) m (any value outside the candidate pairs),
        score / label / keep (B, P), gt_class / gt_valid (B, G), member (B, S) bool: the
        subsets of each sample."""
        pairs = self.candidate_pairs(label, keep, gt_class, gt_valid)
        dist = dist.masked_fill(~pairs, torch.inf)
        thr = torch.tensor(self.thresholds, device=dist.device)
        tp = greedy_match(dist, score, thr, skip_taken=self.skip_taken, inclusive=self.inclusive)
        kept = self._evaluated(label, keep)
        self.score.append(score[kept].detach().float())
        self.label.append(label[kept])
        self.tp.append(tp[kept].to(torch.uint8))
        self.member.append(member[:, None, :].expand(-1, kept.shape[1], -1)[kept].to(torch.uint8))
        classes = torch.tensor(self.classes, device=gt_class.device)
        per_sample = (gt_valid.bool()[..., None] & (gt_class[..., None] == classes)).sum(dim=1)  # (B, C)
        self.num_gt += member.T.double() @ per_sample.double()  # integer counts: exact in float64

    def average_precision(self, tp: np.ndarray, num_gt: int) -> float:
        """AP of one class at one threshold from tp (N,) bool in descending score order."""
        raise NotImplementedError

    def ap_tables(self) -> np.ndarray:
        """AP (S, C, T) float64 per subset, evaluated class and threshold; NaN for a class
        without GT in the subset."""
        score = _cat(self.score, torch.zeros(0)).cpu().numpy()
        label = _cat(self.label, torch.zeros(0, dtype=torch.int64)).cpu().numpy()
        tp = _cat(self.tp, torch.zeros(0, len(self.thresholds), dtype=torch.uint8)).cpu().numpy().astype(bool)
        member = _cat(self.member, torch.zeros(0, self.num_subsets, dtype=torch.uint8)).cpu().numpy()
        num_gt = self.num_gt.cpu().numpy()
        out = np.full((self.num_subsets, len(self.classes), len(self.thresholds)), np.nan)
        for s in range(self.num_subsets):
            in_subset = member[:, s].astype(bool)
            for i, c in enumerate(self.classes):
                if num_gt[s, i] == 0:
                    continue
                sel = in_subset & (label == c)
                order = np.argsort(-score[sel], kind="stable")
                cls_tp = tp[sel][order]
                for j in range(len(self.thresholds)):
                    out[s, i, j] = self.average_precision(cls_tp[:, j], int(num_gt[s, i]))
        return out

    def summary(self, prefix: str, names: tuple[str, ...], per_threshold: bool) -> list[dict[str, float]]:
        """Per subset: ``{prefix}_ap_{name}[_{thr}]`` and ``{prefix}_map`` (mean over the classes
        that have GT and every threshold; NaN if no class has GT). ``names`` is indexed by class id."""
        values = []
        for table in self.ap_tables():
            out: dict[str, float] = {}
            for i, c in enumerate(self.classes):
                if per_threshold:
                    out.update(
                        {
                            f"{prefix}_ap_{names[c]}_{t}": float(table[i, j])
                            for j, t in enumerate(self.thresholds)
                        }
                    )
                out[f"{prefix}_ap_{names[c]}"] = float(table[i].mean())
            has_gt = ~np.isnan(table[:, 0])
            out[f"{prefix}_map"] = float(table[has_gt].mean()) if has_gt.any() else float("nan")
            values.append(out)
        return values
