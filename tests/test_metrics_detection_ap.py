"""DetectionAP (nuScenes protocol): hand-worked AP values, matching rules, and the devkit's loops
re-written in plain python as a reference on random inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from ap_helpers import exactly, logits_for

from ntt.metrics.average_precision import nuscenes_ap
from ntt.metrics.detection_ap import DetectionAP


def boxes(xy: list[tuple[float, float]]) -> torch.Tensor:
    """Boxes (1, N, 5) at the given centres (4 m x 2 m, yaw 0)."""
    out = torch.zeros(1, len(xy), 5)
    out[0, :, :2] = torch.tensor(xy, dtype=torch.float32).reshape(-1, 2)
    out[0, :, 2:4] = torch.tensor([4.0, 2.0])
    return out


def run_det(pred_xy, cls, prob, gt_xy, gt_cls, **kw) -> dict[str, float]:
    m = DetectionAP(**kw)
    m.update(
        boxes(pred_xy),
        logits_for(cls, prob)[None],
        boxes(gt_xy),
        torch.tensor([gt_cls]),
        torch.ones(1, len(gt_xy), dtype=torch.bool),
    )
    return m.compute()


def test_nuscenes_ap_hand_worked():
    assert nuscenes_ap(np.array([True]), 1) == pytest.approx(1.0)
    # TP then FP, 1 GT: precision 1 below recall 1 (np.interp's left value), 0.5 at recall 1:
    # 89 bins of (1 - 0.1) and one of (0.5 - 0.1) over 90 bins, / 0.9
    assert nuscenes_ap(np.array([True, False]), 1) == pytest.approx((89 * 0.9 + 0.4) / 90 / 0.9)
    # FP then TP, 1 GT: precision rises linearly 0 -> 0.5 over recall 0 -> 1, p(k) = 0.005 k;
    # sum_{k=21}^{100} (0.005 k - 0.1) = 16.2 over 90 bins, / 0.9 = 0.2
    assert nuscenes_ap(np.array([False, True]), 1) == pytest.approx(0.2)
    assert nuscenes_ap(np.array([False, False]), 1) == 0.0  # no TP
    # half the GT found at precision 1: bins 11..50 at 0.9, 51..100 at 0 (beyond max recall)
    assert nuscenes_ap(np.array([True]), 2) == pytest.approx(40 * 0.9 / 90 / 0.9)
    with pytest.raises(ValueError):
        nuscenes_ap(np.array([True]), 1, min_precision=1.0)


def test_perfect_and_ordered_detections():
    out = run_det(
        [(1, 2), (10, -3), (-5, 5), (20, 0)],
        [0, 1, 2, 3],
        [0.9, 0.8, 0.7, 0.6],
        [(1, 2), (10, -3), (-5, 5), (20, 0)],
        [0, 1, 2, 3],
    )
    assert set(out) == {"det_ap_vehicle", "det_ap_pedestrian", "det_ap_cyclist", "det_ap_obstacle", "det_map"}
    assert all(v == pytest.approx(1.0) for v in out.values())
    tp_fp = run_det([(1, 2), (10, 10)], [0, 0], [0.9, 0.8], [(1, 2)], [0])
    fp_tp = run_det([(1, 2), (10, 10)], [0, 0], [0.8, 0.9], [(1, 2)], [0])
    assert tp_fp["det_ap_vehicle"] == pytest.approx((89 * 0.9 + 0.4) / 90 / 0.9)
    assert fp_tp["det_ap_vehicle"] == pytest.approx(0.2)


def test_thresholds_are_strict_and_averaged():
    # centre 1.0 m off: not a TP at 0.5 or 1.0 (strict <), a TP at 2 and 4
    out = run_det([(1, 3)], [1], [0.9], [(1, 2)], [1])
    assert out["det_ap_pedestrian"] == pytest.approx(0.5)
    out = run_det([(1, 3)], [1], [0.9], [(1, 2)], [1], thresholds=(1.0,))
    assert out["det_ap_pedestrian"] == 0.0


def test_other_class_fp_duplicates_and_nearest_free_gt():
    out = run_det([(1, 2)], [1], [0.9], [(1, 2)], [0])  # a pedestrian on a vehicle
    assert out["det_ap_vehicle"] == 0.0
    assert np.isnan(out["det_ap_pedestrian"]) and out["det_map"] == 0.0  # mean over classes with GT
    two_on_one = run_det([(1, 2), (1, 2.1)], [0, 0], [0.9, 0.8], [(1, 2)], [0])
    assert two_on_one["det_ap_vehicle"] == pytest.approx((89 * 0.9 + 0.4) / 90 / 0.9)
    # nuScenes: the second prediction takes the nearest GT not yet taken (0.3 m away: a TP at >= 0.5)
    out = run_det([(0, 0), (0, 0.1)], [0, 0], [0.9, 0.8], [(0, 0), (0, 0.4)], [0, 0])
    assert out["det_ap_vehicle"] == pytest.approx(1.0)


def random_det_case(seed: int, B: int = 5, Q: int = 12, A: int = 8) -> dict[str, torch.Tensor]:
    """GT agents with noisy detections (some of the wrong class), duplicates and clutter."""
    g = torch.Generator().manual_seed(seed)
    gt = torch.zeros(B, A, 5)
    gt[..., :2] = torch.rand(B, A, 2, generator=g) * torch.tensor([60.0, 30.0]) - torch.tensor([30.0, 15.0])
    gt[:, 1::2, :2] = gt[:, ::2, :2] + torch.randn(B, A // 2, 2, generator=g)  # close neighbours
    gt[..., 2:4] = torch.tensor([4.0, 2.0])
    gt_class = torch.randint(0, 4, (B, A), generator=g)
    gt_mask = torch.rand(B, A, generator=g) > 0.2
    src = torch.randint(0, A, (B, Q), generator=g)
    rows = torch.arange(B)[:, None]
    pred = gt[rows, src].clone()
    pred[..., :2] += torch.randn(B, Q, 2, generator=g) * torch.rand(B, Q, 1, generator=g) * 3
    clutter = torch.rand(B, Q, generator=g) > 0.8
    pred[clutter, :2] = torch.rand(int(clutter.sum()), 2, generator=g) * 40 - 20
    logits = torch.randn(B, Q, 5, generator=g)
    right = torch.rand(B, Q, generator=g) > 0.3
    logits[right] += 3 * torch.nn.functional.one_hot(gt_class[rows, src][right], 5)
    return {"pred_box": pred, "pred_logits": logits, "gt_box": gt, "gt_class": gt_class, "gt_mask": gt_mask}


def reference_det_ap(batches, thresholds, classes) -> dict[tuple[int, float], float]:
    """The devkit's ``accumulate`` + ``calc_ap`` loops over samples and predictions."""
    preds, gts = [], {}  # preds: (sample, score, class, x, y); gts: sample -> [(class, x, y)]
    sample = 0
    for case in batches:
        for b in range(case["pred_box"].shape[0]):
            probs = torch.softmax(case["pred_logits"][b].double(), -1)[:, :4]
            for q in range(probs.shape[0]):
                x, y = case["pred_box"][b, q, :2].tolist()
                preds.append((sample, float(probs[q].max()), int(probs[q].argmax()), x, y))
            gts[sample] = [
                (int(case["gt_class"][b, a]), *case["gt_box"][b, a, :2].tolist())
                for a in range(case["gt_box"].shape[1])
                if case["gt_mask"][b, a]
            ]
            sample += 1
    out = {}
    for c in classes:
        npos = sum(1 for s in gts for g in gts[s] if g[0] == c)
        mine = sorted((p for p in preds if p[2] == c), key=lambda p: -p[1])
        for thr in thresholds:
            if npos == 0:
                out[c, thr] = float("nan")
                continue
            taken, tp = set(), []
            for s, _, _, x, y in mine:
                best, best_j = np.inf, None
                for j, (gc, gx, gy) in enumerate(gts[s]):
                    d = float(np.hypot(gx - x, gy - y))
                    if gc == c and (s, j) not in taken and d < best:
                        best, best_j = d, j
                hit = best < thr
                if hit:
                    taken.add((s, best_j))
                tp.append(hit)
            if not any(tp):
                out[c, thr] = 0.0
                continue
            tpc = np.cumsum(tp).astype(float)
            fpc = np.cumsum(np.logical_not(tp)).astype(float)
            prec = np.interp(np.linspace(0, 1, 101), tpc / npos, tpc / (tpc + fpc), right=0)
            prec = prec[11:] - 0.1
            prec[prec < 0] = 0
            out[c, thr] = float(np.mean(prec)) / 0.9
    return out


def test_matches_devkit_reference_on_random_inputs():
    thresholds, classes = (0.5, 1.0, 2.0, 4.0), (0, 1, 2, 3)
    batches = [random_det_case(seed) for seed in (7, 8, 9)]
    m = DetectionAP(thresholds, classes)
    for case in batches:
        m.update(**case)
    out = m.compute()
    ref = reference_det_ap(batches, thresholds, classes)
    names = ("vehicle", "pedestrian", "cyclist", "obstacle")
    for c in classes:
        assert out[f"det_ap_{names[c]}"] == pytest.approx(np.mean([ref[c, t] for t in thresholds]))
    assert out["det_map"] == pytest.approx(np.nanmean(list(ref.values())))
    assert 0.05 < out["det_map"] < 0.95


def test_where_batches_and_padding():
    case = random_det_case(11, B=6)
    whole = DetectionAP()
    whole.update(**case)
    split = DetectionAP()
    for s in (slice(0, 2), slice(2, 3), slice(3, 6)):
        split.update(**{k: v[s] for k, v in case.items()})
    assert split.compute() == exactly(whole.compute())

    where = torch.tensor([False, True, True, False, True, False])
    selected, subset = DetectionAP(), DetectionAP()
    selected.update(**case, where=where)
    subset.update(**{k: v[where] for k, v in case.items()})
    assert selected.compute() == exactly(subset.compute())
    assert selected.compute() != exactly(whole.compute())
    nothing = DetectionAP()
    nothing.update(**case, where=torch.zeros(6, dtype=torch.bool))
    assert all(np.isnan(v) for v in nothing.compute().values())  # no GT: NaN, not 0

    padded = dict(case)  # padded GT exactly under the predictions changes nothing
    padded["gt_box"] = torch.cat([case["gt_box"], case["pred_box"][:, :4]], dim=1)
    padded["gt_class"] = torch.cat([case["gt_class"], case["pred_logits"][:, :4, :4].argmax(-1)], dim=1)
    padded["gt_mask"] = torch.cat([case["gt_mask"], torch.zeros(6, 4, dtype=torch.bool)], dim=1)
    again = DetectionAP()
    again.update(**padded)
    assert again.compute() == exactly(whole.compute())


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        DetectionAP(thresholds=(0.5, -1.0))
    with pytest.raises(ValueError):
        DetectionAP(min_precision=1.0)
    with pytest.raises(ValueError, match="gt_class"):
        DetectionAP().update(
            torch.zeros(1, 3, 5),
            torch.zeros(1, 3, 5),
            torch.zeros(1, 2, 5),
            torch.zeros(1, 3, dtype=torch.int64),
            torch.ones(1, 2, dtype=torch.bool),
        )
