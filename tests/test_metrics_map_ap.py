"""MapAP (MapTR protocol) and the shared AP machinery: hand-worked cases, invariants, and a slow
pure-python reference on random inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from ap_helpers import P, exactly, line, logits_for

from ntt.geometry import resample_count
from ntt.metrics.average_precision import greedy_match, voc_area_ap
from ntt.metrics.map_ap import (
    MapAP,
    box_gap,
    chamfer_distance,
    chamfer_lower_bound,
    pairwise_chamfer,
    resample_polylines,
)


def run_map(preds, cls, prob, gts, gt_cls, **kw) -> dict[str, float]:
    """MapAP on one sample: preds / gts lists of (P, 2) polylines."""
    m = MapAP(**kw)
    pp = torch.stack(preds)[None] if preds else torch.zeros(1, 0, P, 2)
    lg = logits_for(cls, prob)[None] if preds else torch.zeros(1, 0, 5)
    m.update(
        pp, lg, torch.stack(gts)[None], torch.tensor([gt_cls]), torch.ones(1, len(gts), dtype=torch.bool)
    )
    return m.compute()


# ---------------------------------------------------------------- geometry


def test_chamfer_distance_hand_worked():
    a = torch.tensor([[0.0, 0.0], [2.0, 0.0]])
    b = torch.tensor([[0.0, 0.0], [0.0, 3.0]])
    # a -> b: 0 and 2 (mean 1); b -> a: 0 and 3 (mean 1.5); CD = (1 + 1.5) / 2
    assert chamfer_distance(a, b).item() == pytest.approx(1.25)
    assert chamfer_distance(b, a).item() == pytest.approx(1.25)
    assert chamfer_distance(line(0, 0, 10, 0), line(0, 1, 10, 1)).item() == pytest.approx(1.0, abs=1e-6)
    assert chamfer_distance(line(0, 0, 10, 0), line(0, 0, 10, 0)).item() == 0.0


def test_resample_matches_geometry_reference_and_handles_degenerate_polylines():
    g = torch.Generator().manual_seed(0)
    pts = torch.randn(6, 9, 2, generator=g, dtype=torch.float64) * 5
    pts[1, 3] = pts[1, 2]  # a repeated vertex (zero-length segment)
    pts[2] = pts[2, :1]  # every point equal (zero length)
    pts[3, -1] = pts[3, -2]  # zero-length last segment
    out = resample_polylines(pts, 31)
    for i in range(len(pts)):
        np.testing.assert_allclose(out[i].numpy(), resample_count(pts[i].numpy(), 31), atol=1e-9)


def test_chamfer_invariant_to_point_order():
    g = torch.Generator().manual_seed(1)
    a = torch.randn(4, P, 2, generator=g).cumsum(dim=1)
    b = torch.randn(4, P, 2, generator=g).cumsum(dim=1)
    base = chamfer_distance(resample_polylines(a, 100), resample_polylines(b, 100))
    flipped = chamfer_distance(resample_polylines(a.flip(1), 100), resample_polylines(b, 100))
    torch.testing.assert_close(base, flipped, atol=1e-5, rtol=0)
    torch.testing.assert_close(chamfer_distance(a, b), chamfer_distance(a.flip(1), b.flip(1)))
    # and through the metric: a reversed prediction is still a TP
    gt = line(0, 0, 12, 3)
    assert run_map([gt.flip(0) + 0.2], [0], [0.9], [gt], [0])["map_ap_divider"] == pytest.approx(1.0)


def test_chamfer_lower_bound_and_skipped_pairs():
    g = torch.Generator().manual_seed(2)
    a = torch.randn(200, 15, 2, generator=g).cumsum(dim=1)
    b = torch.randn(200, 15, 2, generator=g).cumsum(dim=1) + torch.randn(200, 1, 2, generator=g) * 3
    assert (chamfer_lower_bound(a, b) <= chamfer_distance(a, b) + 1e-6).all()
    assert (chamfer_lower_bound(a, b) > 1.0).any()  # the bound does prune

    a = torch.stack([line(0, 0, 10, 0), line(0, 20, 10, 20)])[None]  # (1, 2, P, 2)
    b = torch.stack([line(0, 0.5, 10, 0.5), line(0, 2.5, 10, 2.5)])[None]
    pairs = torch.ones(1, 2, 2, dtype=torch.bool)
    d = pairwise_chamfer(a, b, pairs, max_distance=1.5)
    assert d[0, 0, 0].item() == pytest.approx(0.5, abs=1e-6)
    assert torch.isinf(d[0, 0, 1]) and torch.isinf(d[0, 1]).all()  # bounds 2.5 m and more: skipped
    assert pairwise_chamfer(a, b, pairs, max_distance=3.0)[0, 0, 1].item() == pytest.approx(2.5, abs=1e-6)
    pairs[0, 0, 0] = False
    assert torch.isinf(pairwise_chamfer(a, b, pairs, max_distance=1.5)[0, 0, 0])  # not a candidate


def test_box_gap_prefilter_changes_no_distance():
    g = torch.Generator().manual_seed(7)
    pred = torch.randn(3, 9, 12, 2, generator=g).cumsum(dim=2) + torch.randn(3, 9, 1, 2, generator=g) * 4
    gt = torch.randn(3, 7, 12, 2, generator=g).cumsum(dim=2) + torch.randn(3, 7, 1, 2, generator=g) * 4
    p, q = pred[:, :, None], gt[:, None]  # every (B, Q, M) pair, broadcast
    assert (box_gap(pred, gt) <= chamfer_lower_bound(p, q) + 1e-6).all()
    pairs = torch.rand(3, 9, 7, generator=g) > 0.2
    for max_distance in (0.5, 1.5, 3.0):
        near = pairs & (chamfer_lower_bound(p, q) <= max_distance)  # the definition, no pre-test
        expected = torch.where(near, chamfer_distance(p, q), torch.inf)
        got = pairwise_chamfer(pred, gt, pairs, max_distance)
        assert torch.equal(got, expected)
        assert (box_gap(pred, gt)[pairs] > max_distance).any()  # the pre-test does drop pairs


# ---------------------------------------------------------------- AP integral and matching rules


def test_voc_area_ap_hand_worked():
    assert voc_area_ap(np.array([True]), 1) == pytest.approx(1.0)
    assert voc_area_ap(np.array([True, False]), 1) == pytest.approx(1.0)  # envelope keeps precision 1
    assert voc_area_ap(np.array([False, True]), 1) == pytest.approx(0.5)
    assert voc_area_ap(np.array([True, False]), 2) == pytest.approx(0.5)
    assert voc_area_ap(np.array([False, True]), 2) == pytest.approx(0.25)
    assert voc_area_ap(np.array([True, False, True]), 2) == pytest.approx(0.5 + 0.5 * 2 / 3)
    assert voc_area_ap(np.zeros(0, dtype=bool), 3) == 0.0


def test_greedy_match_maptr_vs_nuscenes_rule():
    # pred 0 (score .9) is nearest GT 0; pred 1 (score .8) is nearest GT 0 too, GT 1 also in range
    dist = torch.tensor([[[0.1, 5.0], [0.2, 0.4]]])
    score = torch.tensor([[0.9, 0.8]])
    thr = torch.tensor([0.5])
    maptr = greedy_match(dist, score, thr, skip_taken=False, inclusive=True)
    nusc = greedy_match(dist, score, thr, skip_taken=True, inclusive=False)
    assert maptr[0, :, 0].tolist() == [True, False]  # MapTR: nearest GT taken -> FP
    assert nusc[0, :, 0].tolist() == [True, True]  # nuScenes: next free GT
    # score order, not index order, decides who takes the GT
    flipped = greedy_match(dist, torch.tensor([[0.1, 0.8]]), thr, skip_taken=False, inclusive=True)
    assert flipped[0, :, 0].tolist() == [False, True]
    # inclusive vs strict at the threshold
    at = torch.tensor([[[0.5]]])
    assert greedy_match(at, torch.ones(1, 1), thr, skip_taken=False, inclusive=True).item()
    assert not greedy_match(at, torch.ones(1, 1), thr, skip_taken=True, inclusive=False).item()


# ---------------------------------------------------------------- MapAP hand-worked


def test_perfect_predictions_give_ap_one():
    gts = [line(0, 0, 10, 0), line(0, 5, 10, 6), line(-5, -5, -5, 5), line(0, -8, 20, -8)]
    out = run_map(gts, [0, 1, 2, 3], [0.9, 0.8, 0.7, 0.6], gts, [0, 1, 2, 3])
    assert all(v == pytest.approx(1.0) for v in out.values())
    assert set(out) == {
        f"map_ap_{n}{s}"
        for n in ("divider", "boundary", "crossing", "centerline")
        for s in ("", "_0.5", "_1.0", "_1.5")
    } | {"map_map"}


def test_tp_then_fp_and_fp_then_tp():
    gt = line(0, 0, 10, 0)
    near, far = gt + torch.tensor([0.0, 0.1]), gt + torch.tensor([0.0, 5.0])
    assert run_map([near, far], [0, 0], [0.9, 0.8], [gt], [0])["map_ap_divider"] == pytest.approx(1.0)
    assert run_map([near, far], [0, 0], [0.8, 0.9], [gt], [0])["map_ap_divider"] == pytest.approx(0.5)
    # a prediction 1.2 m off: TP only at 1.5 m
    off = gt + torch.tensor([0.0, 1.2])
    out = run_map([off], [0], [0.9], [gt], [0])
    assert [out[f"map_ap_divider_{t}"] for t in (0.5, 1.0, 1.5)] == pytest.approx([0.0, 0.0, 1.0])
    assert out["map_ap_divider"] == pytest.approx(1 / 3)


def test_maptr_rule_nearest_gt_taken_is_fp_and_threshold_inclusive():
    gts = [line(0, 0, 10, 0), line(0, 0.8, 10, 0.8)]
    # A (0.9) takes GT 0; B (0.8) is nearest GT 0 (0.3 m) though GT 1 is 0.5 m away: FP in MapTR
    preds = [gts[0] + torch.tensor([0.0, 0.1]), gts[0] + torch.tensor([0.0, 0.3])]
    out = run_map(preds, [0, 0], [0.9, 0.8], gts, [0, 0])
    assert out["map_ap_divider_0.5"] == pytest.approx(0.5)  # TP, FP with 2 GT
    # CD exactly equal to the threshold is a match (MapTR: -CD >= -threshold)
    out = run_map([gts[0] + torch.tensor([0.0, 0.5])], [0], [0.9], [gts[0]], [0])
    assert out["map_ap_divider_0.5"] == pytest.approx(1.0)


def test_other_class_is_fp_and_class_without_gt_is_nan():
    gt = line(0, 0, 10, 0)
    out = run_map([gt], [1], [0.9], [gt], [0])  # a perfect boundary on a divider
    assert out["map_ap_divider"] == 0.0
    assert math.isnan(out["map_ap_boundary"]) and math.isnan(out["map_ap_crossing_0.5"])
    assert out["map_map"] == 0.0  # only the divider has GT
    out = run_map([gt, gt], [1, 0], [0.9, 0.5], [gt], [0])
    assert out["map_ap_divider"] == pytest.approx(1.0) and out["map_map"] == pytest.approx(1.0)


def test_two_predictions_on_one_gt_are_one_tp_one_fp():
    gt = line(0, 0, 10, 0)
    m = MapAP()
    m.update(
        torch.stack([gt, gt + 0.05])[None],
        logits_for([0, 0], [0.6, 0.9])[None],
        gt[None, None],
        torch.zeros(1, 1, dtype=torch.int64),
        torch.ones(1, 1, dtype=torch.bool),
    )
    tp = torch.cat(m.tp)
    assert tp.tolist() == [[0, 0, 0], [1, 1, 1]]  # the higher score (second) takes the GT
    assert m.compute()["map_ap_divider"] == pytest.approx(1.0)


def test_score_threshold_drops_predictions():
    gt = line(0, 0, 10, 0)
    far = gt + torch.tensor([0.0, 5.0])
    out = run_map([far, gt], [0, 0], [0.9, 0.5], [gt], [0], score_threshold=0.0)
    assert out["map_ap_divider"] == pytest.approx(0.5)
    out = run_map([far, gt], [0, 0], [0.3, 0.5], [gt], [0], score_threshold=0.4)
    assert out["map_ap_divider"] == pytest.approx(1.0)


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        MapAP(thresholds=())
    with pytest.raises(ValueError):
        MapAP(classes=(0, 4))
    with pytest.raises(ValueError):
        MapAP(num_sample_points=1)
    with pytest.raises(ValueError, match="pred_logits"):
        MapAP().update(
            torch.zeros(1, 3, P, 2),
            torch.zeros(1, 3, 4),
            torch.zeros(1, 2, P, 2),
            torch.zeros(1, 2, dtype=torch.int64),
            torch.ones(1, 2, dtype=torch.bool),
        )


# ---------------------------------------------------------------- random inputs vs a slow reference


def random_map_case(seed: int, B: int = 4, Q: int = 9, M: int = 6) -> dict[str, torch.Tensor]:
    """GT polylines with noisy copies as predictions (some reversed, some of the wrong class) and
    random extra predictions; some GT padded (mask False, garbage points)."""
    g = torch.Generator().manual_seed(seed)
    start = torch.rand(B, M, 1, 2, generator=g) * torch.tensor([50.0, 24.0]) - torch.tensor([25.0, 12.0])
    step = torch.randn(B, M, 1, 2, generator=g) * 0.6 + torch.randn(B, M, P, 2, generator=g) * 0.05
    gt = start + step.cumsum(dim=2)
    gt_class = torch.randint(0, 4, (B, M), generator=g)
    # the second half: parallel copies (0.3 .. 1.2 m away, same class) of the first half, so that
    # GT lie within a threshold of each other and the matching rule matters
    h = M // 2
    gt[:, h : 2 * h] = gt[:, :h] + (0.3 + 0.9 * torch.rand(B, h, 1, 1, generator=g)) * torch.tensor(
        [0.0, 1.0]
    )
    gt_class[:, h : 2 * h] = gt_class[:, :h]
    gt_mask = torch.rand(B, M, generator=g) > 0.2
    gt[~gt_mask] = 1e3 * torch.randn(int((~gt_mask).sum()), P, 2, generator=g)
    src = torch.randint(0, M, (B, Q), generator=g)
    rows = torch.arange(B)[:, None]
    sigma = torch.rand(B, Q, 1, 1, generator=g) * 1.5
    pred = (
        gt[rows, src]
        + sigma * torch.randn(B, Q, 1, 2, generator=g)
        + 0.1 * torch.randn(B, Q, P, 2, generator=g)
    )
    flip = torch.rand(B, Q, generator=g) > 0.5
    pred[flip] = pred[flip].flip(1)
    extra = torch.rand(B, Q, generator=g) > 0.8
    pred[extra] = pred[extra] + 15 * torch.randn(int(extra.sum()), 1, 2, generator=g)
    logits = torch.randn(B, Q, 5, generator=g)
    right = torch.rand(B, Q, generator=g) > 0.3
    logits[right] += 3 * torch.nn.functional.one_hot(gt_class[rows, src][right], 5)
    return {
        "pred_points": pred,
        "pred_logits": logits,
        "gt_points": gt,
        "gt_class": gt_class,
        "gt_mask": gt_mask,
    }


def chamfer_py(a: np.ndarray, b: np.ndarray) -> float:
    def directed(x, y):
        return sum(min(math.hypot(p[0] - q[0], p[1] - q[1]) for q in y) for p in x) / len(x)

    return (directed(a, b) + directed(b, a)) / 2


def voc_ap_py(tp: list[int], num_gt: int) -> float:
    rec, prec, n_tp = [0.0], [0.0], 0
    for i, t in enumerate(tp):
        n_tp += t
        rec.append(n_tp / num_gt)
        prec.append(n_tp / (i + 1))
    rec.append(1.0)
    prec.append(0.0)
    for i in range(len(prec) - 2, -1, -1):
        prec[i] = max(prec[i], prec[i + 1])
    return sum((rec[i + 1] - rec[i]) * prec[i + 1] for i in range(len(rec) - 1) if rec[i + 1] != rec[i])


def reference_map_ap(
    batches, thresholds, classes, score_threshold, n_sample
) -> dict[tuple[int, float], float]:
    """MapTR's loops: per class, per sample, predictions by score take their nearest GT."""
    out = {}
    for c in classes:
        samples = []  # per sample: (scores, pred polylines, gt polylines)
        for case in batches:
            for b in range(case["pred_points"].shape[0]):
                probs = torch.softmax(case["pred_logits"][b].double(), -1)[:, :4].numpy()
                preds = [
                    (float(probs[q].max()), case["pred_points"][b, q].double().numpy())
                    for q in range(probs.shape[0])
                    if int(probs[q].argmax()) == c and probs[q].max() >= score_threshold
                ]
                gts = [
                    case["gt_points"][b, m].double().numpy()
                    for m in range(case["gt_class"].shape[1])
                    if case["gt_mask"][b, m] and int(case["gt_class"][b, m]) == c
                ]
                rs = (lambda x: resample_count(x, n_sample)) if n_sample else (lambda x: x)
                samples.append(([s for s, _ in preds], [rs(p) for _, p in preds], [rs(x) for x in gts]))
        num_gt = sum(len(s[2]) for s in samples)
        for thr in thresholds:
            dets = []
            for scores, preds, gts in samples:
                covered = [False] * len(gts)
                for i in sorted(range(len(preds)), key=lambda i: -scores[i]):
                    tp = 0
                    if gts:
                        cds = [chamfer_py(preds[i], x) for x in gts]
                        j = min(range(len(gts)), key=lambda j: cds[j])
                        if cds[j] <= thr and not covered[j]:
                            covered[j], tp = True, 1
                    dets.append((scores[i], tp))
            dets.sort(key=lambda d: -d[0])
            out[c, thr] = voc_ap_py([t for _, t in dets], num_gt) if num_gt else float("nan")
    return out


@pytest.mark.parametrize("n_sample", [None, 12])
def test_matches_slow_reference_on_random_inputs(n_sample):
    thresholds, classes = (0.5, 1.0, 1.5), (0, 1, 2, 3)
    batches = [random_map_case(seed) for seed in (3, 4)]
    m = MapAP(thresholds, classes, score_threshold=0.3, num_sample_points=n_sample)
    for case in batches:
        m.update(**case)
    out = m.compute()
    ref = reference_map_ap(batches, thresholds, classes, 0.3, n_sample)
    names = ("divider", "boundary", "crossing", "centerline")
    got = {(c, t): out[f"map_ap_{names[c]}_{t}"] for c in classes for t in thresholds}
    assert got == pytest.approx(ref, nan_ok=True)
    tp = torch.cat(m.tp)
    assert 0 < tp.float().mean() < 1  # the case has both TPs and FPs
    assert out["map_map"] == pytest.approx(np.nanmean(list(ref.values())))


def test_where_batches_and_padding():
    case = random_map_case(5, B=6)
    whole = MapAP()
    whole.update(**case)
    split = MapAP()
    for s in (slice(0, 1), slice(1, 4), slice(4, 6)):
        split.update(**{k: v[s] for k, v in case.items()})
    assert split.compute() == exactly(whole.compute())

    where = torch.tensor([True, False, True, True, False, False])
    selected, subset = MapAP(), MapAP()
    selected.update(**case, where=where)
    subset.update(**{k: v[where] for k, v in case.items()})
    assert selected.compute() == exactly(subset.compute())
    assert selected.compute() != exactly(whole.compute())
    nothing = MapAP()
    nothing.update(**case, where=torch.zeros(6, dtype=torch.bool))
    assert all(math.isnan(v) for v in nothing.compute().values())  # no GT: NaN, not 0

    # padded GT (mask False) is ignored whatever its points and class: appending padded copies of
    # the predictions as GT changes nothing
    padded = dict(case)
    padded["gt_points"] = torch.cat([case["gt_points"], case["pred_points"][:, :3]], dim=1)
    padded["gt_class"] = torch.cat([case["gt_class"], case["pred_logits"][:, :3, :4].argmax(-1)], dim=1)
    padded["gt_mask"] = torch.cat([case["gt_mask"], torch.zeros(6, 3, dtype=torch.bool)], dim=1)
    again = MapAP()
    again.update(**padded)
    assert again.compute() == exactly(whole.compute())
