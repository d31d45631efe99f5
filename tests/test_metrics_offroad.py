"""OffRoad: drivable-raster and boundary-crossing rates, hand-made maps and a slow reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ntt.metrics.offroad import OffRoad, raster_values

T, H, W = 6, 120, 60


def _straight(B: int, y: float = 0.0):
    gt = torch.zeros(B, T, 3)
    gt[..., 0] = 2.0 * torch.arange(1, T + 1)  # x = 2, 4, .., 12
    gt[..., 1] = y
    return gt, torch.ones(B, T, dtype=torch.bool)


def _no_map(B: int):
    return torch.zeros(B, 1, 20, 2), torch.zeros(B, 1, dtype=torch.int64), torch.zeros(B, 1, dtype=torch.bool)


def test_raster_values_cell_convention():
    raster = torch.zeros(1, H, W)
    raster[0, 0, 0] = 1.0  # front-left cell: x in (29.5, 30], y in (14.5, 15]
    raster[0, 60, 30] = 2.0  # cell just behind-right of the ego: x in (-0.5, 0], y in (-0.5, 0]
    xy = torch.tensor([[[29.9, 14.9], [-0.1, -0.1], [0.1, 0.1], [30.1, 0.0], [0.0, -15.1]]])
    value, inside = raster_values(xy, raster, 30.0, 15.0, 0.5)
    assert value[0].tolist() == [1.0, 2.0, 0.0, 0.0, 0.0]
    assert inside[0].tolist() == [True, True, True, False, False]


def test_offroad_hand_worked_and_exclusions():
    # Non-drivable blocks over y in (-3, 2.5] (columns 25..35): x in (10, 15] (rows 30..39) and
    # x in (3.5, 5] (rows 50..52). The plan on y = 0 is off-road at x = 4 (step 2) and x = 12
    # (step 6); the GT on y = 5 (column 20) stays on drivable area.
    drivable = torch.ones(1, H, W)
    drivable[0, 30:40, 25:36] = 0.0
    drivable[0, 50:53, 25:36] = 0.0
    gt, mask = _straight(1, y=5.0)
    plan = gt[..., :2].clone()
    plan[..., 1] = 0.0
    m = OffRoad()
    m.update(plan, gt, mask, drivable, *_no_map(1))
    out = m.compute()
    assert out["offroad_1s"] == pytest.approx(50.0)
    assert out["offroad_2s"] == pytest.approx(25.0)
    assert out["offroad_3s"] == pytest.approx(100 / 3)
    assert out["offroad_avg"] == pytest.approx((50 + 25 + 100 / 3) / 3)
    # uint8 raster (0 / 255) gives the same
    m2 = OffRoad()
    m2.update(plan, gt, mask, (drivable * 255).to(torch.uint8), *_no_map(1))
    assert m2.compute()["offroad_3s"] == pytest.approx(100 / 3)

    # a GT step off the drivable area, a plan step outside the raster: neither counted
    gt2 = gt.clone()
    gt2[0, 5, 1] = 0.0  # GT at (12, 0): in the block
    plan2 = plan.clone()
    plan2[0, 1] = torch.tensor([4.0, 20.0])  # outside the raster (y > 15)
    m3 = OffRoad()
    m3.update(plan2, gt2, mask, drivable, *_no_map(1))
    assert m3.compute()["offroad_3s"] == pytest.approx(0.0)  # 4 counted steps, none off-road
    assert m3.compute()["boundary_cross_3s"] == 0.0  # no boundary: counted, never crossed


def _boundary_map(B: int, start, end, cls: int = 1, valid: bool = True):
    pts = torch.stack([torch.linspace(start[0], end[0], 20), torch.linspace(start[1], end[1], 20)], -1)
    return pts[None, None].expand(B, 1, 20, 2).clone(), torch.full((B, 1), cls), torch.full((B, 1), valid)


def test_boundary_cross_hand_worked_and_gt_exclusion():
    drivable = torch.ones(2, H, W)
    gt, mask = _straight(2)  # along y = 0
    plan = gt[..., :2].clone()
    plan[0, 3:, 1] = 3.0  # sample 0 jumps to y = 3 between step 3 (x 6) and step 4 (x 8)
    gt[1, 3:, 1] = 3.0  # sample 1's GT crosses (its plan does not): excluded from 2 s on
    bnd = _boundary_map(2, (5.0, 1.0), (9.0, 1.0))  # y = 1, x in [5, 9]
    m = OffRoad()
    m.update(plan, gt, mask, drivable, *bnd)
    out = m.compute()
    assert out["boundary_cross_1s"] == pytest.approx(0.0)  # 2 samples, no crossing yet
    assert out["boundary_cross_2s"] == pytest.approx(100.0)  # sample 0 only counted (not 50 %)
    assert out["boundary_cross_3s"] == pytest.approx(100.0)
    assert out["offroad_3s"] == pytest.approx(0.0)
    for other in (
        _boundary_map(2, (5.0, 1.0), (9.0, 1.0), cls=0),
        _boundary_map(2, (5.0, 1.0), (9.0, 1.0), valid=False),
    ):
        m.reset()
        m.update(plan, gt, mask, drivable, *other)  # a divider, or a padded boundary: no crossing
        assert m.compute()["boundary_cross_3s"] == 0.0
    m.reset()
    m.update(plan, gt, mask, drivable, *_boundary_map(2, (5.0, 3.0), (9.0, 3.0)))  # touching only
    assert m.compute()["boundary_cross_3s"] == 0.0


def test_incomplete_future_excluded_and_nan_when_nothing_counted():
    gt, mask = _straight(1)
    mask[0, 5] = False
    m = OffRoad()
    m.update(gt[..., :2], gt, mask, torch.ones(1, H, W), *_no_map(1))
    out = m.compute()
    assert all(math.isnan(v) for v in out.values())
    with pytest.raises(ValueError, match="raster"):
        m.update(gt[..., :2], gt, mask, torch.ones(1, 100, 60), *_no_map(1))


# ---------------------------------------------------------------- slow reference


def _orient(a, b, c):
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _proper(p, q, r, s):
    return _orient(p, q, r) * _orient(p, q, s) < 0 and _orient(r, s, p) * _orient(r, s, q) < 0


def _crossings(path, segs):
    out, prev = [], (0.0, 0.0)
    for t in range(T):
        out.append(any(_proper(prev, tuple(path[t]), a, b) for a, b in segs))
        prev = tuple(path[t])
    return out


def _cell(drivable, x, y):
    i, j = math.floor((30.0 - x) / 0.5), math.floor((15.0 - y) / 0.5)
    return drivable[i, j] if 0 <= i < H and 0 <= j < W else None


def _reference(plan, gt, gt_mask, drivable, pts, cls, mmask):
    off, n_off, cross, n_cross = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    for b in range(plan.shape[0]):
        if not gt_mask[b].all():
            continue
        segs = [
            (tuple(pts[b, e, k]), tuple(pts[b, e, k + 1]))
            for e in range(pts.shape[1])
            if cls[b, e] == 1 and mmask[b, e]
            for k in range(pts.shape[2] - 1)
        ]
        pc, gc = _crossings(plan[b], segs), _crossings(gt[b, :, :2], segs)
        for i, k in enumerate((2, 4, 6)):
            steps = []
            for t in range(k):
                vp, vg = _cell(drivable[b], *plan[b, t]), _cell(drivable[b], *gt[b, t, :2])
                if vp is not None and vg is not None and vg >= 0.5:
                    steps.append(vp < 0.5)
            if steps:
                off[i] += np.mean(steps)
                n_off[i] += 1
            if not any(gc[:k]):
                cross[i] += any(pc[:k])
                n_cross[i] += 1
    return 100 * off / np.maximum(n_off, 1), 100 * cross / np.maximum(n_cross, 1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_slow_reference_on_random_scenes(seed):
    g = torch.Generator().manual_seed(seed)
    B, M = 12, 6
    gt = torch.zeros(B, T, 3)
    gt[..., :2] = torch.cumsum(torch.randn(B, T, 2, generator=g) * 1.5 + torch.tensor([3.0, 0.0]), dim=1)
    plan = gt[..., :2] + torch.randn(B, T, 2, generator=g) * 2.5
    plan[0, 4:] += torch.tensor([0.0, 20.0])  # leaves the raster
    gt_mask = torch.rand(B, T, generator=g) > 0.05
    coarse = (torch.rand(B, 12, 6, generator=g) > 0.35).float()  # 5 m blocks of drivable area
    drivable = coarse.repeat_interleave(10, 1).repeat_interleave(10, 2)
    start = (torch.rand(B, M, 1, 2, generator=g) - 0.5) * torch.tensor([30.0, 20.0]) + torch.tensor(
        [8.0, 0.0]
    )
    turn = torch.cumsum(torch.randn(B, M, 20, 2, generator=g) * 0.6, dim=2)
    pts = start + turn
    cls = torch.randint(0, 3, (B, M), generator=g)
    mmask = torch.rand(B, M, generator=g) > 0.15

    m = OffRoad()
    for sl in (slice(0, 5), slice(5, B)):
        m.update(plan[sl], gt[sl], gt_mask[sl], drivable[sl], pts[sl], cls[sl], mmask[sl])
    args = (plan, gt, gt_mask, drivable, pts, cls, mmask)
    ref_off, ref_cross = _reference(
        *(a.numpy().astype(np.float64) if a.is_floating_point() else a.numpy() for a in args)
    )
    out = m.compute()
    assert [out[f"offroad_{h}s"].item() for h in (1, 2, 3)] == pytest.approx(ref_off.tolist(), abs=1e-4)
    assert [out[f"boundary_cross_{h}s"].item() for h in (1, 2, 3)] == pytest.approx(
        ref_cross.tolist(), abs=1e-4
    )
    assert ref_off.max() > 0 and ref_cross.max() > 0
