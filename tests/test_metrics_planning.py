"""PlanL2 / PlanCollision against hand-worked cases and a slow per-sample reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ntt.metrics.planning import PlanCollision, PlanL2, box_corners, boxes_intersect, plan_headings

T = 6


def _straight_gt(B: int, speed: float = 4.0) -> tuple[torch.Tensor, torch.Tensor]:
    gt = torch.zeros(B, T, 3)
    gt[..., 0] = speed * 0.5 * torch.arange(1, T + 1)
    return gt, torch.ones(B, T, dtype=torch.bool)


# ---------------------------------------------------------------- L2


def test_l2_hand_worked_average_up_to_and_at():
    gt, mask = _straight_gt(1)
    plan = gt[..., :2].clone()
    plan[0, :, 1] += torch.arange(1.0, 7.0)  # lateral error 1, 2, ..., 6 m
    m = PlanL2()
    m.update(plan, gt, mask)
    out = m.compute()
    assert out["l2_1s"] == pytest.approx(1.5)  # mean(1, 2)
    assert out["l2_2s"] == pytest.approx(2.5)  # mean(1..4)
    assert out["l2_3s"] == pytest.approx(3.5)  # mean(1..6)
    assert out["l2_avg"] == pytest.approx(2.5)
    assert [out[f"l2_at_{h}s"].item() for h in (1, 2, 3)] == pytest.approx([2.0, 4.0, 6.0])


def test_l2_excludes_incomplete_future_and_where_and_accumulates():
    gt, mask = _straight_gt(3)
    plan = gt[..., :2].clone()
    plan[0, :, 0] += 3.0  # 3 m everywhere
    plan[1, :, 0] += 100.0  # excluded: incomplete future
    mask[1, 5] = False
    plan[2, :, 0] += 1.0  # 1 m everywhere, excluded by `where` in the first update
    m = PlanL2()
    m.update(plan, gt, mask, where=torch.tensor([True, True, False]))
    assert m.compute()["l2_3s"] == pytest.approx(3.0)
    m.update(plan[2:], gt[2:], mask[2:])  # second batch: the 1 m sample
    assert m.compute()["l2_3s"] == pytest.approx(2.0)  # (3 + 1) / 2


# ---------------------------------------------------------------- boxes


def test_box_corners_and_intersection_hand_worked():
    c = box_corners(torch.tensor([1.0, 2.0]), torch.tensor(math.pi / 2), torch.tensor(4.0), torch.tensor(2.0))
    # rotated by 90 deg: length along +y
    expect = torch.tensor([[0.0, 4.0], [0.0, 0.0], [2.0, 0.0], [2.0, 4.0]])
    assert torch.allclose(c, expect, atol=1e-6)

    def box(x, y, yaw, length=2.0, width=2.0):
        return box_corners(torch.tensor([x, y]), torch.tensor(yaw), torch.tensor(length), torch.tensor(width))

    assert boxes_intersect(box(0, 0, 0), box(1.9, 0, 0))
    assert not boxes_intersect(box(0, 0, 0), box(2.1, 0, 0))
    # A diamond whose bounding box overlaps the square's corner region but the shapes do not:
    # square [-1, 1]^2, diamond centred at (2.3, 2.3) with half-diagonal sqrt(2) -> nearest point
    # (2.3 - 1, 2.3 - 1) = (1.3, 1.3) > 1.
    assert not boxes_intersect(box(0, 0, 0), box(2.3, 2.3, math.pi / 4))
    assert boxes_intersect(box(0, 0, 0), box(1.6, 1.6, math.pi / 4))  # (0.6+..) tip (0.19, 0.19) inside


def test_plan_headings_direction_of_travel_and_standstill():
    plan = torch.tensor([[[1.0, 0.0], [1.0, 1.0], [1.0, 1.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]]])
    h = plan_headings(plan)
    assert torch.allclose(h[0], torch.tensor([0.0, math.pi / 2, math.pi / 2, math.pi, math.pi, math.pi]))
    assert torch.all(plan_headings(torch.zeros(1, 6, 2)) == 0)


def _stopped_jittering_plan(B, seed):
    """(B, 6, 2) plans of a stopped ego: 1-3 cm random jitter around the origin."""
    g = torch.Generator().manual_seed(seed)
    r = 0.01 + 0.02 * torch.rand(B, T, generator=g)
    a = torch.rand(B, T, generator=g) * 2 * math.pi
    return torch.stack([r * a.cos(), r * a.sin()], -1)


def test_stopped_jittering_plan_keeps_the_current_heading():
    plan = _stopped_jittering_plan(64, 0)
    assert torch.all(plan_headings(plan) == 0)  # below HEADING_MIN_STEP: the current heading, 0
    # a moving plan (1-3 m per step) still takes its headings from motion, also after a stop
    steps = torch.tensor([[0.02, 0.01], [0, 1.0], [0, 1.5], [0.01, 0], [-2.0, 0], [0, -3.0]])
    h = plan_headings(torch.cumsum(steps, 0)[None])[0]
    half = math.pi / 2
    assert torch.allclose(h, torch.tensor([0.0, half, half, half, math.pi, -half]))


def test_stopped_jittering_plan_does_not_hit_a_car_passing_beside():
    """A car passing 0.5-1 m beside the stopped ego box (its side at y = 0.925 m) is no collision:
    with headings from centimetre jitter the 4.084 m box turned by up to 180 degrees hit it."""
    B = 64
    plan = _stopped_jittering_plan(B, 1)
    gt, mask = torch.zeros(B, T, 3), torch.ones(B, T, dtype=torch.bool)
    g = torch.Generator().manual_seed(2)
    gap = 0.5 + 0.5 * torch.rand(B, 1, generator=g)  # m between the ego side and the car side
    fut = torch.zeros(B, 1, T, 3)
    fut[..., 0] = (-9.0 + 3.0 * torch.arange(T))[None, None]  # driving past at 6 m/s
    fut[..., 1] = (0.925 + gap + 0.9)[:, :, None]  # car 1.8 m wide
    box = torch.cat([fut[:, :, 0, :2], torch.tensor([4.5, 1.8, 0.0]).expand(B, 1, 3)], -1)
    fmask, amask = torch.ones(B, 1, T, dtype=torch.bool), torch.ones(B, 1, dtype=torch.bool)
    m = PlanCollision()
    m.update(plan, gt, mask, box, fut, fmask, amask)
    assert m.compute()["col_3s"] == 0.0
    old = PlanCollision(min_step=1e-2)  # the former 1 cm threshold: a heading from jitter
    old.update(plan, gt, mask, box, fut, fmask, amask)
    assert old.compute()["col_3s"] > 0


# ---------------------------------------------------------------- collision


def _one_agent(xy_per_step: torch.Tensor, yaw: float = 0.0, size=(4.0, 2.0)):
    """Agent inputs for B = 1, A = 1 following ``xy_per_step`` (6, 2)."""
    fut = torch.cat([xy_per_step, torch.full((T, 1), yaw)], -1)[None, None]
    box = torch.tensor([[[*xy_per_step[0].tolist(), *size, yaw]]])
    return box, fut, torch.ones(1, 1, T, dtype=torch.bool), torch.ones(1, 1, dtype=torch.bool)


def test_collision_hand_worked_single_step():
    gt, mask = _straight_gt(1)  # ego at x = 2, 4, ..., 12
    plan = gt[..., :2].clone()
    plan[..., 1] = 5.0  # plan drifts 5 m left of the GT, parallel
    far = torch.tensor([[100.0, 100.0]] * T)
    agent = far.clone()
    agent[2] = torch.tensor([6.0, 5.0])  # on the plan at step 3 (1.5 s) only; GT free (5 m away)
    box, fut, fmask, amask = _one_agent(agent)
    m = PlanCollision()
    m.update(plan, gt, mask, box, fut, fmask, amask)
    out = m.compute()
    assert out["col_1s"] == pytest.approx(0.0)
    assert out["col_2s"] == pytest.approx(25.0)  # 1 of 4 steps
    assert out["col_3s"] == pytest.approx(100 / 6)
    assert out["col_avg"] == pytest.approx((0 + 25 + 100 / 6) / 3)


def test_collision_gt_colliding_step_not_counted_and_masks():
    gt, mask = _straight_gt(1)
    plan = gt[..., :2].clone()  # plan == GT: any plan collision is also a GT collision
    agent = torch.tensor([[100.0, 100.0]] * T)
    agent[1] = gt[0, 1, :2]  # on the GT (and plan) at step 2
    box, fut, fmask, amask = _one_agent(agent)
    m = PlanCollision()
    m.update(plan, gt, mask, box, fut, fmask, amask)
    assert m.compute()["col_3s"] == 0.0  # the colliding step is excluded
    # an invalid agent step or a padded agent never collides
    plan2 = plan.clone()
    plan2[0, 3] = torch.tensor([100.0, 100.0])
    m2 = PlanCollision()
    fmask2 = fmask.clone()
    fmask2[0, 0, :] = False
    m2.update(plan2, gt, mask, box, fut, fmask2, amask)
    m2.update(plan2, gt, mask, box, fut, fmask, torch.zeros(1, 1, dtype=torch.bool))
    assert m2.compute()["col_3s"] == 0.0


def test_collision_sample_without_full_future_excluded():
    gt, mask = _straight_gt(2)
    plan = gt[..., :2].clone()
    plan[1] += torch.tensor([0.0, 20.0])  # sample 1 drives into an agent at every step
    agent = plan[1].clone()
    fut = torch.cat([torch.full((1, T, 2), 100.0), agent[None]], 0)  # agent 0 far, agent 1 on plan 1
    fut = torch.cat([fut, torch.zeros(2, T, 1)], -1)[None].expand(2, 2, T, 3).clone()
    box = torch.tensor([[100.0, 100.0, 4.0, 2.0, 0.0], [0.0, 20.0, 4.0, 2.0, 0.0]])[None].expand(2, 2, 5)
    fmask, amask = torch.ones(2, 2, T, dtype=torch.bool), torch.ones(2, 2, dtype=torch.bool)
    m = PlanCollision()
    m.update(plan, gt, mask, box, fut, fmask, amask)
    assert m.compute()["col_3s"] == pytest.approx(50.0)  # (0 + 100) / 2
    mask[1, 5] = False
    m.reset()
    m.update(plan, gt, mask, box, fut, fmask, amask)
    assert m.compute()["col_3s"] == 0.0


# ---------------------------------------------------------------- slow reference


def _corners_np(x, y, yaw, length, width):
    c, s = math.cos(yaw), math.sin(yaw)
    local = [
        (length / 2, width / 2),
        (-length / 2, width / 2),
        (-length / 2, -width / 2),
        (length / 2, -width / 2),
    ]
    return [(x + c * a - s * b, y + s * a + c * b) for a, b in local]


def _inside(p, poly):
    """Point in convex polygon (counter-clockwise corners), boundary included."""
    for i in range(4):
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % 4]
        if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) < -1e-9:
            return False
    return True


def _segments_cross(p, q, r, s):
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return orient(p, q, r) != orient(p, q, s) and orient(r, s, p) != orient(r, s, q)


def _polys_overlap(a, b):
    """Independent of the separating-axis code: a corner inside the other, or two edges crossing."""
    if any(_inside(p, b) for p in a) or any(_inside(p, a) for p in b):
        return True
    return any(
        _segments_cross(a[i], a[(i + 1) % 4], b[j], b[(j + 1) % 4]) for i in range(4) for j in range(4)
    )


def _reference(plan, gt, gt_mask, box, fut, fmask, amask, L=4.084, W=1.85):
    """Per-sample loops: (l2_upto[3], col_rate[3]) summed, and counts."""
    l2, col, n_l2, n_col = np.zeros(3), np.zeros(3), 0, np.zeros(3)
    for b in range(plan.shape[0]):
        if not gt_mask[b].all():
            continue
        n_l2 += 1
        err = [math.dist(plan[b, t], gt[b, t, :2]) for t in range(T)]
        heading, px, py = 0.0, 0.0, 0.0
        plan_hit, gt_hit = [], []
        for t in range(T):
            dx, dy = plan[b, t, 0] - px, plan[b, t, 1] - py
            if math.hypot(dx, dy) >= 1e-2:
                heading = math.atan2(dy, dx)
            px, py = plan[b, t]
            ego_p = _corners_np(px, py, heading, L, W)
            ego_g = _corners_np(gt[b, t, 0], gt[b, t, 1], gt[b, t, 2], L, W)
            hits_p = hits_g = False
            for a in range(box.shape[1]):
                if not (amask[b, a] and fmask[b, a, t]):
                    continue
                ag = _corners_np(
                    fut[b, a, t, 0], fut[b, a, t, 1], fut[b, a, t, 2], box[b, a, 2], box[b, a, 3]
                )
                hits_p |= _polys_overlap(ego_p, ag)
                hits_g |= _polys_overlap(ego_g, ag)
            plan_hit.append(hits_p)
            gt_hit.append(hits_g)
        for i, k in enumerate((2, 4, 6)):
            l2[i] += np.mean(err[:k])
            steps = [t for t in range(k) if not gt_hit[t]]
            if steps:
                col[i] += np.mean([plan_hit[t] for t in steps])
                n_col[i] += 1
    return l2 / max(n_l2, 1), 100 * col / np.maximum(n_col, 1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_metrics_match_slow_reference_on_random_scenes(seed):
    g = torch.Generator().manual_seed(seed)
    B, A = 16, 8
    gt = torch.zeros(B, T, 3)
    gt[..., :2] = torch.cumsum(torch.randn(B, T, 2, generator=g) * 2 + torch.tensor([3.0, 0.0]), dim=1)
    gt[..., 2] = torch.randn(B, T, generator=g) * 0.3
    plan = gt[..., :2] + torch.randn(B, T, 2, generator=g) * 1.5
    plan[0, 2] = plan[0, 1]  # a standstill step keeps the previous heading
    gt_mask = torch.rand(B, T, generator=g) > 0.05
    fut = torch.zeros(B, A, T, 3)
    fut[..., :2] = (torch.rand(B, A, 1, 2, generator=g) - 0.5) * torch.tensor([30.0, 10.0]) + torch.tensor(
        [8.0, 0.0]
    )
    fut[..., :2] = fut[..., :2] + torch.cumsum(torch.randn(B, A, T, 2, generator=g), dim=2)
    fut[..., 2] = torch.rand(B, A, T, generator=g) * 2 * math.pi - math.pi
    box = torch.cat([fut[:, :, 0, :2], 1 + 4 * torch.rand(B, A, 2, generator=g), fut[:, :, 0, 2:3]], -1)
    fmask = torch.rand(B, A, T, generator=g) > 0.2
    amask = torch.rand(B, A, generator=g) > 0.1

    l2m, colm = PlanL2(), PlanCollision()
    for sl in (slice(0, 7), slice(7, B)):  # two batches
        l2m.update(plan[sl], gt[sl], gt_mask[sl])
        colm.update(plan[sl], gt[sl], gt_mask[sl], box[sl], fut[sl], fmask[sl], amask[sl])
    ref_l2, ref_col = _reference(
        plan.numpy(), gt.numpy(), gt_mask.numpy(), box.numpy(), fut.numpy(), fmask.numpy(), amask.numpy()
    )
    out_l2, out_col = l2m.compute(), colm.compute()
    assert [out_l2[f"l2_{h}s"].item() for h in (1, 2, 3)] == pytest.approx(ref_l2.tolist(), rel=1e-5)
    assert [out_col[f"col_{h}s"].item() for h in (1, 2, 3)] == pytest.approx(ref_col.tolist(), abs=1e-4)
    assert ref_col.max() > 0  # the random scenes do contain collisions


def test_metric_states_reduce_by_sum():
    for m in (PlanL2(), PlanCollision()):
        assert m._reductions and all(
            fx is torch.sum or getattr(fx, "__name__", "") in ("sum", "dim_zero_sum")
            for fx in m._reductions.values()
        )


def test_bad_ego_size_rejected():
    with pytest.raises(ValueError, match="positive"):
        PlanCollision(ego_length=0.0)


def test_no_counted_sample_gives_nan_not_zero():
    gt, mask = _straight_gt(2)
    m = PlanL2()
    m.update(gt[..., :2], gt, mask, where=torch.zeros(2, dtype=torch.bool))
    assert torch.isnan(m.compute()["l2_3s"])
    c = PlanCollision()
    box, fut, fmask, amask = _one_agent(torch.full((T, 2), 100.0))
    c.update(gt[:1, :, :2], gt[:1], mask[:1], box, fut, fmask, amask, where=torch.zeros(1, dtype=torch.bool))
    assert torch.isnan(c.compute()["col_3s"])
