"""Detection AP of the decoded agents, nuScenes protocol (centre-distance matching).

As the nuScenes devkit (``nuscenes/eval/detection/algo.py``: ``accumulate``, ``calc_ap`` with
``min_recall = min_precision = 0.1``), for the 4 agent classes (``AGENT_CLASSES``: vehicle,
pedestrian, cyclist, obstacle):

* a decoded agent's class is the argmax of its 4 class probabilities, its score that probability;
* per class and distance threshold (0.5, 1, 2, 4 m), the data set's predictions in descending
  score order each take the **nearest not-yet-taken GT** of the same class in the same sample by
  2-D centre distance; a TP if that distance is **< threshold** (strict), else an FP;
* AP: precision linearly interpolated at recalls 0 .. 1 in steps of 0.01 (0 beyond the highest
  recall, no monotone envelope), the bins at recall <= 0.1 dropped, 0.1 subtracted from
  precision (negative -> 0), mean rescaled by 1 / 0.9 (:func:`nuscenes_ap`); no TP gives 0;
* ``det_ap_<name>`` = mean over the thresholds; ``det_map`` = mean over the classes with GT
  (nuScenes' mAP, mean over classes and thresholds). A class without GT gives NaN.

Differences from the devkit: one prediction per query (softmax argmax; nuScenes detectors emit
top-k (query, class) pairs with sigmoid scores); no per-class detection range or
"GT box without lidar points" filter (the BEV range already bounds every box); no 500-boxes
cap; ties in score broken by query index (stable sort; the devkit takes the higher index first).
"""

from __future__ import annotations

import torch
from torch import Tensor

from ntt.metrics.average_precision import (
    MatchedAP,
    check_clipping,
    nuscenes_ap,
    scored_classes,
)
from ntt.metrics.subsets import select_samples
from ntt.vocabulary import AGENT_CLASSES


def check_agent_shapes(
    name: str, pred_box: Tensor, pred_logits: Tensor, gt_box: Tensor, gt_class: Tensor, gt_mask: Tensor
):
    """Raise ValueError unless pred_box (B, Q, 5), pred_logits (B, Q, 5), gt_box (B, A, 5),
    gt_class (B, A), gt_mask (B, A)."""
    b, q = pred_box.shape[:2]
    a = gt_box.shape[1] if gt_box.dim() == 3 else -1
    ok = (
        pred_box.dim() == 3
        and pred_box.shape[-1] >= 2
        and pred_logits.shape == (b, q, len(AGENT_CLASSES) + 1)
        and gt_box.dim() == 3
        and gt_box.shape[0] == b
        and gt_class.shape == (b, a)
        and gt_mask.shape == (b, a)
    )
    if not ok:
        raise ValueError(
            f"{name}.update expects pred_box (B, Q, 5), pred_logits (B, Q, 5), gt_box (B, A, 5), "
            f"gt_class (B, A), gt_mask (B, A); got {tuple(pred_box.shape)}, {tuple(pred_logits.shape)}, "
            f"{tuple(gt_box.shape)}, {tuple(gt_class.shape)}, {tuple(gt_mask.shape)}"
        )


class DetectionAP(MatchedAP):
    """Centre-distance detection AP (nuScenes protocol, see the module docstring).

    Args:
        thresholds: centre-distance thresholds (m); default nuScenes' 0.5, 1, 2, 4.
        classes: evaluated agent class ids (0 vehicle, 1 pedestrian, 2 cyclist, 3 obstacle).
        min_recall, min_precision: the devkit's clipping of the precision-recall curve (0.1, 0.1).
        subset_names: None, or the evaluation subsets whose values are kept apart (matching once
            per batch for all; :class:`~ntt.metrics.subsets.SubsetMetric`).

    ``update(pred_box (B, Q, 5), pred_logits (B, Q, 5), gt_box (B, A, 5), gt_class (B, A),
    gt_mask (B, A), where (B,) bool | None, subsets (B, S) bool | None)``; only box columns 0, 1
    (x, y) are used. ``compute()`` -> ``det_ap_<class name>``, ``det_map`` (python floats;
    ``<subset>/<key>`` with ``subset_names``).
    """

    skip_taken = True
    inclusive = False

    def __init__(
        self,
        thresholds: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0),
        classes: tuple[int, ...] = tuple(range(len(AGENT_CLASSES))),
        min_recall: float = 0.1,
        min_precision: float = 0.1,
        **kwargs,
    ) -> None:
        super().__init__(thresholds, classes, len(AGENT_CLASSES), **kwargs)
        check_clipping(min_recall, min_precision)
        self.min_recall, self.min_precision = min_recall, min_precision

    def update(
        self,
        pred_box: Tensor,
        pred_logits: Tensor,
        gt_box: Tensor,
        gt_class: Tensor,
        gt_mask: Tensor,
        where: Tensor | None = None,
        subsets: Tensor | None = None,
    ) -> None:
        check_agent_shapes("DetectionAP", pred_box, pred_logits, gt_box, gt_class, gt_mask)
        member, used = self.membership(pred_box.shape[0], where, subsets, pred_box.device)
        pred_box, pred_logits, gt_box, gt_class, gt_mask = select_samples(
            used, pred_box, pred_logits, gt_box, gt_class, gt_mask
        )
        score, label = scored_classes(pred_logits.detach())
        xy = pred_box[..., :2].detach()
        dist = torch.cdist(xy, gt_box[..., :2].to(xy.dtype), compute_mode="donot_use_mm_for_euclid_dist")
        keep = torch.ones_like(score, dtype=torch.bool)
        self._record(dist, score, label, keep, gt_class, gt_mask, member)

    def average_precision(self, tp, num_gt: int) -> float:
        return nuscenes_ap(tp, num_gt, self.min_recall, self.min_precision)

    def subset_values(self) -> list[dict[str, float]]:
        return self.summary("det", AGENT_CLASSES, per_threshold=False)
