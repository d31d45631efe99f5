"""MotionMetrics: hand-worked minADE / minFDE / MR / match rate, the matching rules, and a slow
python reference on random inputs."""

from __future__ import annotations

import math

import pytest
import torch
from ap_helpers import exactly, logits_for

from ntt.metrics.motion import MotionMetrics, greedy_nearest_assignment

T, K = 6, 2


def scene(gt_xy, gt_cls, pred_xy, pred_prob, modes, gt_future=None, future_mask=None):
    """One-sample inputs: GT agents at gt_xy with a straight future x + 1 .. 6 (unless given),
    predictions at pred_xy (class vehicle, probability pred_prob) with modes (Q, K, T, 2)."""
    a, q = len(gt_xy), len(pred_xy)
    gt_box = torch.zeros(1, a, 5)
    gt_box[0, :, :2] = torch.tensor(gt_xy, dtype=torch.float32)
    pred_box = torch.zeros(1, q, 5)
    pred_box[0, :, :2] = torch.tensor(pred_xy, dtype=torch.float32)
    if gt_future is None:
        gt_future = torch.zeros(1, a, T, 3)
        gt_future[..., :2] = gt_box[:, :, None, :2]
        gt_future[..., 0] += torch.arange(1.0, T + 1)
    mask = torch.ones(1, a, T, dtype=torch.bool) if future_mask is None else future_mask
    return {
        "pred_box": pred_box,
        "pred_logits": logits_for([0] * q, pred_prob)[None],
        "motion_modes": modes[None],
        "motion_scores": torch.zeros(1, q, modes.shape[1]),
        "gt_box": gt_box,
        "gt_class": torch.tensor([gt_cls]),
        "gt_future": gt_future,
        "gt_future_mask": mask,
        "gt_mask": torch.ones(1, a, dtype=torch.bool),
    }


def straight(x0: float, y0: float) -> torch.Tensor:
    """The GT-like future (T, 2) of an agent at (x0, y0): x0 + 1 .. 6, y0."""
    out = torch.zeros(T, 2)
    out[:, 0] = x0 + torch.arange(1.0, T + 1)
    out[:, 1] = y0
    return out


def run(inputs, **kw) -> dict[str, float]:
    m = MotionMetrics(**kw)
    m.update(**inputs)
    return m.compute()


def test_two_modes_one_exact():
    modes = torch.stack([straight(0, 0) + torch.tensor([0.0, 3.0]), straight(0, 0)])[None]  # (1, K, T, 2)
    out = run(scene([(0.0, 0.0)], [0], [(0.5, 0.0)], [0.9], modes))
    assert out == pytest.approx(
        {"motion_minade": 0.0, "motion_minfde": 0.0, "motion_mr": 0.0, "motion_match_rate": 100.0}
    )


def test_min_over_modes_picks_different_modes_and_miss_threshold():
    late = straight(0, 0)
    late[-1, 1] += 3.0  # errors 0, 0, 0, 0, 0, 3: ADE 0.5, FDE 3
    steady = straight(0, 0) + torch.tensor([0.0, 1.0])  # errors 1 everywhere: ADE 1, FDE 1
    inputs = scene([(0.0, 0.0)], [0], [(0.0, 0.0)], [0.9], torch.stack([late, steady])[None])
    out = run(inputs)
    assert out["motion_minade"] == pytest.approx(0.5) and out["motion_minfde"] == pytest.approx(1.0)
    assert out["motion_mr"] == 0.0
    assert run(inputs, miss_threshold=0.9)["motion_mr"] == pytest.approx(100.0)


def test_partial_future_uses_valid_steps_and_last_valid_step():
    mode = straight(0, 0)
    mode[:, 1] += torch.arange(1.0, T + 1)  # errors 1, 2, .., 6
    mask = torch.zeros(1, 1, T, dtype=torch.bool)
    mask[0, 0, :3] = True
    future = torch.zeros(1, 1, T, 3)
    future[0, 0, :, :2] = straight(0, 0)
    future[0, 0, 3:] = float("nan")  # invalid steps may hold anything
    out = run(scene([(0.0, 0.0)], [0], [(0.0, 0.0)], [0.9], mode[None, None], future, mask))
    assert out["motion_minade"] == pytest.approx(2.0) and out["motion_minfde"] == pytest.approx(3.0)
    mask[:] = False  # matched but no valid future: in the match rate, not in minADE
    out = run(scene([(0.0, 0.0)], [0], [(0.0, 0.0)], [0.9], mode[None, None], future, mask))
    assert math.isnan(out["motion_minade"]) and out["motion_match_rate"] == 100.0


def test_matching_score_radius_class_and_one_to_one():
    modes = straight(0, 0)[None, None].expand(1, K, T, 2)
    # below the score threshold, then beyond the radius: unmatched
    assert run(scene([(0.0, 0.0)], [0], [(0.0, 0.0)], [0.4], modes))["motion_match_rate"] == 0.0
    assert run(scene([(0.0, 0.0)], [0], [(2.1, 0.0)], [0.9], modes))["motion_match_rate"] == 0.0
    assert (
        run(scene([(0.0, 0.0)], [0], [(2.0, 0.0)], [0.9], modes))["motion_match_rate"] == 100.0
    )  # inclusive
    # an obstacle GT is not evaluated (and cannot take the prediction)
    out = run(scene([(0.0, 0.0), (0.5, 0.0)], [3, 1], [(0.0, 0.0)], [0.9], modes))
    assert out["motion_match_rate"] == 100.0
    # two GT near one prediction: only the nearer is matched
    out = run(scene([(1.0, 0.0), (0.5, 0.0)], [0, 1], [(0.0, 0.0)], [0.9], modes))
    assert out["motion_match_rate"] == 50.0
    assert out["motion_minade"] == pytest.approx(0.5)  # the GT at 0.5 m, its future 0.5 m off


def test_greedy_assignment_closest_pair_first():
    dist = torch.tensor([[[0.5, 0.1], [0.2, 3.0]]])  # (1, Q=2, A=2)
    assert greedy_nearest_assignment(dist, 2.0).tolist() == [[1, 0]]  # (q0, a1) first, then (q1, a0)
    assert greedy_nearest_assignment(dist, 0.15).tolist() == [[-1, 0]]
    assert greedy_nearest_assignment(torch.zeros(2, 0, 3), 2.0).tolist() == [[-1] * 3] * 2


def random_motion_case(seed: int, B: int = 5, Q: int = 10, A: int = 7) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    gt_box = torch.zeros(B, A, 5)
    gt_box[..., :2] = torch.rand(B, A, 2, generator=g) * 20 - 10
    gt_class = torch.randint(0, 4, (B, A), generator=g)
    vel = torch.randn(B, A, 1, 2, generator=g) * 3
    gt_future = torch.zeros(B, A, T, 3)
    gt_future[..., :2] = gt_box[:, :, None, :2] + vel * torch.arange(1.0, T + 1)[:, None] * 0.5
    future_mask = torch.rand(B, A, 1, generator=g) * T > torch.arange(T)  # valid prefixes, some empty
    gt_mask = torch.rand(B, A, generator=g) > 0.15
    src = torch.randint(0, A, (B, Q), generator=g)
    rows = torch.arange(B)[:, None]
    pred_box = gt_box[rows, src].clone()
    pred_box[..., :2] += torch.randn(B, Q, 2, generator=g) * 1.5
    modes = gt_future[rows, src][:, :, None, :, :2] + torch.randn(B, Q, 6, T, 2, generator=g).cumsum(dim=3)
    return {
        "pred_box": pred_box,
        "pred_logits": torch.randn(B, Q, 5, generator=g) * 2,
        "motion_modes": modes,
        "motion_scores": torch.randn(B, Q, 6, generator=g),
        "gt_box": gt_box,
        "gt_class": gt_class,
        "gt_future": gt_future,
        "gt_future_mask": future_mask,
        "gt_mask": gt_mask,
    }


def reference_motion(batches, radius=2.0, miss=2.0, score_thr=0.5, classes=(0, 1, 2)) -> dict[str, float]:
    ade, fde, misses, n_gt, n_matched = [], [], 0, 0, 0
    for case in batches:
        for b in range(case["pred_box"].shape[0]):
            probs = torch.softmax(case["pred_logits"][b].double(), -1)[:, :4].max(-1).values.tolist()
            gts = [
                a
                for a in range(case["gt_box"].shape[1])
                if case["gt_mask"][b, a] and int(case["gt_class"][b, a]) in classes
            ]
            n_gt += len(gts)
            pairs = []
            for q in range(len(probs)):
                for a in gts:
                    d = math.dist(case["pred_box"][b, q, :2].tolist(), case["gt_box"][b, a, :2].tolist())
                    if probs[q] >= score_thr and d <= radius:
                        pairs.append((d, q, a))
            used_q, used_a = set(), set()
            for _, q, a in sorted(pairs):
                if q in used_q or a in used_a:
                    continue
                used_q.add(q)
                used_a.add(a)
                n_matched += 1
                steps = [t for t in range(T) if case["gt_future_mask"][b, a, t]]
                if not steps:
                    continue
                gt = case["gt_future"][b, a]
                modes = case["motion_modes"][b, q]
                err = [
                    [math.dist(modes[k, t].tolist(), gt[t, :2].tolist()) for t in range(T)]
                    for k in range(modes.shape[0])
                ]
                ade.append(min(sum(e[t] for t in steps) / len(steps) for e in err))
                fde.append(min(e[steps[-1]] for e in err))
                misses += fde[-1] > miss
    return {
        "motion_minade": sum(ade) / len(ade),
        "motion_minfde": sum(fde) / len(fde),
        "motion_mr": 100.0 * misses / len(fde),
        "motion_match_rate": 100.0 * n_matched / n_gt,
    }


def test_matches_slow_reference_on_random_inputs():
    batches = [random_motion_case(seed) for seed in (1, 2)]
    m = MotionMetrics()
    for case in batches:
        m.update(**case)
    out = m.compute()
    ref = reference_motion(batches)
    assert out == pytest.approx(ref, rel=1e-5)
    assert 0 < out["motion_mr"] < 100 and 0 < out["motion_match_rate"] < 100


def test_where_and_batches():
    case = random_motion_case(3, B=6)
    whole = MotionMetrics()
    whole.update(**case)
    split = MotionMetrics()
    for s in (slice(0, 3), slice(3, 4), slice(4, 6)):
        split.update(**{k: v[s] for k, v in case.items()})
    assert split.compute() == pytest.approx(whole.compute(), rel=1e-12)
    where = torch.tensor([True, True, False, False, True, False])
    selected, subset = MotionMetrics(), MotionMetrics()
    selected.update(**case, where=where)
    subset.update(**{k: v[where] for k, v in case.items()})
    assert selected.compute() == exactly(subset.compute())
    assert selected.compute() != exactly(whole.compute())


def test_empty_and_bad_arguments():
    case = random_motion_case(0)
    m = MotionMetrics()
    m.update(**case, where=torch.zeros(5, dtype=torch.bool))  # nothing selected: NaN, not 0
    assert all(math.isnan(v) for v in m.compute().values())
    with pytest.raises(ValueError):
        MotionMetrics(match_radius=0.0)
    with pytest.raises(ValueError, match="motion_modes"):
        case["motion_modes"] = case["motion_modes"][:, :, :, :5]
        MotionMetrics().update(**case)
