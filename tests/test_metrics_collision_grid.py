"""VAD occupancy-grid collision: hand-worked cells and a slow reference that builds VAD's grid."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ntt.metrics.collision_grid import VADGrid, footprint_cells, footprint_grid_cells, grid_collisions
from ntt.metrics.planning import PlanCollision, ego_agent_collisions, plan_headings

T = 6
L, W = 4.084, 1.85


def _cells(rows, cols):
    return torch.cartesian_prod(torch.tensor(list(rows)), torch.tensor(list(cols)))


def test_footprint_cells_hand_worked():
    # VAD index space (p + 49.75) / 0.5: length [-2.042 + 0.5, 2.042 + 0.5] -> [96.416, 104.584],
    # width [-0.925, 0.925] -> [97.65, 101.35]: integer cells 97..104 x 98..101.
    assert torch.equal(footprint_cells(L, W, VADGrid()), _cells(range(97, 105), range(98, 102)))
    # no shift: [95.416, 103.584] -> 96..103
    assert torch.equal(footprint_cells(L, W, VADGrid(shift=0.0)), _cells(range(96, 104), range(98, 102)))
    # edges on integers are inside (skimage polygon): 4 x 1.5 m -> [96.5, 104.5] x [98, 101]
    assert torch.equal(footprint_cells(4.0, 1.5, VADGrid()), _cells(range(97, 105), range(98, 102)))
    with pytest.raises(ValueError, match="positive"):
        footprint_cells(0.0, W, VADGrid())
    with pytest.raises(ValueError, match="divide"):
        VADGrid(res=0.3)


def test_cell_indexing_truncation_at_negative_coordinates():
    fp = footprint_cells(L, W, VADGrid())
    xy = torch.tensor([[-10.3, -0.3], [-10.3, 0.3], [10.0, 0.0]])
    rows, cols = footprint_grid_cells(xy, fp, VADGrid())
    # rows int(200 - (x / 0.5 + rr)): x = -10.3 -> int(220.6 - rr) = 220 - rr -> 116..123
    # cols int(-y / 0.5 + cc): y = -0.3 -> int(0.6 + cc) = cc -> 98..101;
    #   y = +0.3 -> int(cc - 0.6) = cc - 1 -> 97..100 (the sum is positive: truncation = floor,
    #   not int(-0.6) + cc = cc)
    assert set(rows[0].tolist()) == set(rows[1].tolist()) == set(range(116, 124))
    assert set(cols[0].tolist()) == set(range(98, 102))
    assert set(cols[1].tolist()) == set(range(97, 101))
    assert set(rows[2].tolist()) == set(range(76, 84)) and set(cols[2].tolist()) == set(range(98, 102))


def _agents(boxes):
    """B = 1, T = 1 agent inputs from boxes [(x, y, length, width, yaw), ...]."""
    box = torch.tensor([boxes], dtype=torch.float32)
    fut = torch.cat([box[..., :2], box[..., 4:5]], -1)[:, :, None]
    return box, fut, torch.ones(1, len(boxes), 1, dtype=torch.bool)


def _grid_hit(wp, boxes, **grid):
    box, fut, valid = _agents(boxes)
    return bool(grid_collisions(torch.tensor([[wp]]), box, fut, valid, L, W, VADGrid(**grid))[0, 0])


def _box_hit(wp, heading, boxes):
    box, fut, valid = _agents(boxes)
    return bool(
        ego_agent_collisions(torch.tensor([[wp]]), torch.tensor([[heading]]), box, fut, valid, L, W)[0, 0]
    )


def test_forward_shift_front_hit_rear_miss():
    # Ego at (10, 0): footprint rows 76..83 stand for x = 50 - 0.5 * row in {8.5, ..., 12.0}.
    ahead = (13.9, 0.0, 4.0, 2.0, 0.0)  # rear edge x = 11.9 <= 12.0
    assert _grid_hit((10.0, 0.0), [ahead])
    behind = (6.1, 0.0, 4.0, 2.0, 0.0)  # front edge x = 8.1 < 8.5: the shift moved the footprint off it
    assert not _grid_hit((10.0, 0.0), [behind])
    assert _box_hit((10.0, 0.0), 0.0, [behind])  # the unshifted exact box (rear 7.958) does touch it
    assert _grid_hit((10.0, 0.0), [behind], shift=0.0)  # and so does the unshifted grid footprint
    assert _grid_hit((10.0, 0.0), [(6.6, 0.0, 4.0, 2.0, 0.0)])  # front edge 8.6 >= 8.5
    # half-cell quirk of VAD's indexing: the shifted rectangle reaches 12.542, the cells 12.0 only
    assert not _grid_hit((10.0, 0.0), [(14.3, 0.0, 4.0, 2.0, 0.0)])


def test_unrotated_footprint_against_rotated_plan():
    # Plan driving left (heading 90 deg) at (0, 6): VAD's footprint stays x-long: x in
    # {-1.5, .., 2.0}, y in {5.5, .., 7.0}; the exact box is rotated: x in +-0.925, y in 6 +- 2.042.
    side = (2.5, 6.0, 1.0, 1.0, 0.0)  # x in [2, 3]
    assert _grid_hit((0.0, 6.0), [side]) and not _box_hit((0.0, 6.0), math.pi / 2, [side])
    front = (0.0, 7.8, 1.0, 1.0, 0.0)  # y in [7.3, 8.3]
    assert _box_hit((0.0, 6.0), math.pi / 2, [front]) and not _grid_hit((0.0, 6.0), [front])


def test_truncation_makes_left_and_right_asymmetric():
    # y = +0.3: columns 97..100 -> y in {0.0, .., 1.5}; y = -0.3: columns 98..101 -> y in {-0.5, .., 1.0}
    assert _grid_hit((-10.3, 0.3), [(-10.3, 1.8, 1.0, 1.0, 0.0)])  # y in [1.3, 2.3] holds the 1.5 cell
    assert not _grid_hit((-10.3, -0.3), [(-10.3, -1.8, 1.0, 1.0, 0.0)])  # mirror image: no cell at -1.5


def test_rotated_agent_box_occupancy():
    # A thin agent at 45 deg whose bounding box (x in [11.515, 14.485], y in +-1.485) covers the
    # footprint's front cells (x = 12.0, y in {-0.5, .., 1.0}) while the rotated box itself does
    # not: its long axis y = x - 13 passes 1 m right of (12.0, 0.0).
    thin = (13.0, 0.0, 4.0, 0.2, math.pi / 4)
    assert not _grid_hit((10.0, 0.0), [thin])
    assert _grid_hit((10.0, 0.0), [(12.5, 0.5, 4.0, 0.2, math.pi / 4)])  # through (12.0, 0.0)


def test_waypoints_beyond_the_grid_pile_onto_its_border():
    # x = 60: rows int(80 - rr) < 0 -> clipped to row 0, which stands for x = 50
    assert _grid_hit((60.0, 0.0), [(50.0, 0.0, 1.0, 1.0, 0.0)])
    assert not _grid_hit((60.0, 0.0), [(60.0, 5.0, 1.0, 1.0, 0.0)])


def _straight(B, y=0.0):
    gt = torch.zeros(B, T, 3)
    gt[..., 0] = 2.0 * torch.arange(1, T + 1)
    gt[..., 1] = y
    return gt, torch.ones(B, T, dtype=torch.bool)


def test_plan_collision_vad_mode_gt_exclusion_and_masks():
    gt, mask = _straight(1)  # GT at x = 2, 4, .., 12 on y = 0
    plan = gt[..., :2].clone()
    plan[..., 1] = 6.0
    fut = torch.full((1, 2, T, 3), 100.0)
    fut[..., 2] = 0.0
    fut[0, 0, 2, :2] = torch.tensor([6.0, 6.0])  # on the plan at step 3 only
    fut[0, 1, 4, :2] = torch.tensor([10.0, 0.0])  # on the GT (not the plan) at step 5: step 5 not counted
    box = torch.tensor([[[6.0, 6.0, 2.0, 2.0, 0.0], [10.0, 0.0, 2.0, 2.0, 0.0]]])
    fmask, amask = torch.ones(1, 2, T, dtype=torch.bool), torch.ones(1, 2, dtype=torch.bool)
    m = PlanCollision(mode="vad")
    m.update(plan, gt, mask, box, fut, fmask, amask)
    out = m.compute()
    assert out["col_1s"] == 0.0 and out["col_2s"] == pytest.approx(25.0)
    assert out["col_3s"] == pytest.approx(20.0)  # 1 hit of the 5 counted steps
    m.reset()
    fmask[0, 0, 2] = False  # the agent is absent at step 3
    m.update(plan, gt, mask, box, fut, fmask, amask)
    m.update(plan, gt, mask, box, fut, torch.ones_like(fmask), torch.tensor([[False, True]]))  # padded
    assert m.compute()["col_3s"] == 0.0
    with pytest.raises(ValueError, match="mode"):
        PlanCollision(mode="grid")


# ---------------------------------------------------------------- slow reference (VAD, literally)


def _vad_occupancy(box, fut, valid, t, n=200, res=0.5):
    """(n, n) occupancy at step t of one sample: a cell when its point is inside a valid box."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    px, py = n / 2 * res - res * i, n / 2 * res - res * j  # rows along x (front first), columns -y
    occ = np.zeros((n, n), dtype=bool)
    for a in range(box.shape[0]):
        if not valid[a, t]:
            continue
        x, y, yaw = fut[a, t]
        c, s = math.cos(yaw), math.sin(yaw)
        lx, ly = c * (px - x) + s * (py - y), -s * (px - x) + c * (py - y)
        occ |= (np.abs(lx) <= box[a, 2] / 2) & (np.abs(ly) <= box[a, 3] / 2)
    return occ


def _vad_single_coll(traj, occ_per_step, n=200, res=0.5):
    """VAD's evaluate_single_coll on our axes: traj (T, 2) x forward, y left."""
    bx = -n / 2 * res + res / 2
    pts = np.array(
        [[-L / 2 + 0.5, W / 2], [L / 2 + 0.5, W / 2], [L / 2 + 0.5, -W / 2], [-L / 2 + 0.5, -W / 2]]
    )
    pts = (pts - bx) / res
    r, c = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")  # skimage polygon: integer points inside
    inside = (r >= pts[:, 0].min() - 1e-9) & (r <= pts[:, 0].max() + 1e-9)
    inside &= (c >= pts[:, 1].min() - 1e-9) & (c <= pts[:, 1].max() + 1e-9)
    rr, cc = r[inside], c[inside]
    lidar = np.stack([-traj[:, 1], traj[:, 0]], -1)  # VAD's LiDAR frame: X right, Y forward
    trajs_ = lidar[:, None, ::-1] / res + np.stack([rr, cc], -1)  # VAD swaps (X, Y) -> (Y, X)
    rows = np.clip((n - trajs_[..., 0]).astype(np.int32), 0, n - 1)
    cols = np.clip(trajs_[..., 1].astype(np.int32), 0, n - 1)
    return np.array([occ_per_step[t][rows[t], cols[t]].any() for t in range(len(traj))])


def _vad_reference(plan, gt, gt_mask, box, fut, fmask, amask):
    rate, count = np.zeros(3), np.zeros(3)
    for b in range(plan.shape[0]):
        if not gt_mask[b].all():
            continue
        valid = fmask[b] & amask[b][:, None]
        occ = [_vad_occupancy(box[b], fut[b], valid, t) for t in range(T)]
        plan_hit, gt_hit = _vad_single_coll(plan[b], occ), _vad_single_coll(gt[b, :, :2], occ)
        for i, k in enumerate((2, 4, 6)):
            counted = ~gt_hit[:k]
            if counted.any():
                rate[i] += plan_hit[:k][counted].mean()
                count[i] += 1
    return 100 * rate / np.maximum(count, 1)


@pytest.mark.parametrize("seed", [0, 1])
def test_vad_mode_matches_slow_grid_reference(seed):
    g = torch.Generator().manual_seed(seed)
    B, A = 10, 8
    gt = torch.zeros(B, T, 3)
    gt[..., :2] = torch.cumsum(torch.randn(B, T, 2, generator=g) + torch.tensor([3.0, 0.0]), dim=1)
    plan = gt[..., :2] + torch.randn(B, T, 2, generator=g) * 1.5
    plan[0] += torch.tensor([45.0, 0.0])  # past the +50 m edge: clipped onto the border
    gt_mask = torch.rand(B, T, generator=g) > 0.05
    fut = torch.zeros(B, A, T, 3)
    fut[..., :2] = (torch.rand(B, A, 1, 2, generator=g) - 0.5) * torch.tensor([24.0, 8.0]) + torch.tensor(
        [8.0, 0.0]
    )
    fut[..., :2] = fut[..., :2] + torch.cumsum(torch.randn(B, A, T, 2, generator=g) * 0.7, dim=2)
    fut[0, 0, :, :2] = torch.tensor([49.8, 0.0])  # on the border row
    fut[..., 2] = torch.rand(B, A, T, generator=g) * 2 * math.pi - math.pi
    box = torch.cat([fut[:, :, 0, :2], 1 + 4 * torch.rand(B, A, 2, generator=g), fut[:, :, 0, 2:3]], -1)
    fmask = torch.rand(B, A, T, generator=g) > 0.2
    amask = torch.rand(B, A, generator=g) > 0.1

    m = PlanCollision(mode="vad")
    for sl in (slice(0, 4), slice(4, B)):
        m.update(plan[sl], gt[sl], gt_mask[sl], box[sl], fut[sl], fmask[sl], amask[sl])
    args = (plan, gt, gt_mask, box, fut, fmask, amask)
    ref = _vad_reference(*(a.numpy() for a in args))
    out = m.compute()
    assert [out[f"col_{h}s"].item() for h in (1, 2, 3)] == pytest.approx(ref.tolist(), abs=1e-4)
    assert ref.max() > 0


def test_vad_and_box_modes_differ_on_a_sideways_plan():
    """The grid footprint is not rotated: a sideways plan past an agent beside it collides only in
    VAD mode (one shared scene for both metrics, GT far away)."""
    gt, mask = _straight(1, y=-20.0)
    plan = torch.zeros(1, T, 2)
    plan[0, :, 1] = 2.0 * torch.arange(1, T + 1)  # driving left
    fut = torch.full((1, 1, T, 3), 100.0)
    fut[..., 2] = 0.0
    fut[0, 0, 2, :2] = torch.tensor([2.5, 6.0])
    box = torch.tensor([[[2.5, 6.0, 1.0, 1.0, 0.0]]])
    fmask, amask = torch.ones(1, 1, T, dtype=torch.bool), torch.ones(1, 1, dtype=torch.bool)
    assert torch.allclose(plan_headings(plan), torch.full((1, T), math.pi / 2))
    rates = {}
    for mode in PlanCollision.MODES:
        m = PlanCollision(mode=mode)
        m.update(plan, gt, mask, box, fut, fmask, amask)
        rates[mode] = m.compute()["col_2s"].item()
    assert rates == {"box": 0.0, "vad": pytest.approx(25.0)}
