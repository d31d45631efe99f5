"""VAD occupancy-grid collision: hand-worked cells, OpenCV 4.7's fillPoly rule and VAD's own code.

The VAD checks compare against what a line-by-line port of VAD (tests/vad_reference.py) gives
with the real ``cv2.fillPoly`` of OpenCV 4.7.0.72, recorded in tests/data/vad_cv47_reference.npz
by scripts/make_vad_reference.py (OpenCV 4.7 needs numpy < 2, so it is not in the project venv),
and against the same port run here (real cv2 when 4.7 is importable, else its numpy port).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
import vad_reference as ref

from ntt.metrics.collision_grid import (
    VADGrid,
    agent_corner_pixels,
    fill_poly_covers,
    footprint_cells,
    footprint_grid_cells,
    grid_collisions,
)
from ntt.metrics.planning import PlanCollision, ego_agent_collisions, full_future, plan_headings
from ntt.vocabulary import CYCLIST, OBSTACLE, PEDESTRIAN, VEHICLE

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


def _grid_hit(wp, boxes, cls=VEHICLE, **grid):
    box, fut, valid = _agents(boxes)
    classes = torch.full(box.shape[:2], cls)
    return bool(grid_collisions(torch.tensor([[wp]]), box, fut, valid, classes, L, W, VADGrid(**grid))[0, 0])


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


def test_agent_corners_round_half_to_even():
    # x = 10 m, y = 0: column (0 + 50) / 0.5 = 100, row (50 - 10) / 0.5 = 80; a 1.5 x 0.5 m box
    # reaches rows 80 -+ 1.5 -> 78.5 / 81.5 and columns 100 -+ 0.5: np.round gives 78, 82, 100, 100
    box = torch.tensor([[[10.0, 0.0, 1.5, 0.5, 0.0]]])
    fut = torch.tensor([[[[10.0, 0.0, 0.0]]]])
    corners = agent_corner_pixels(box, fut, VADGrid())[0, 0, 0]
    assert corners.tolist() == [[100, 78], [100, 82], [100, 82], [100, 78]]  # (column, row)


def test_fill_poly_47_edge_rule_hand_worked():
    # quad (3, 4) (5, 3) (6, 5) (4, 5): scanline rows 3..4 (half-open: row 5 ends both edges):
    # row 3 -> [5, 5]; row 4 -> [3, floor(5 + 0.5)] = [3, 5]; the outline adds row 5 (4..6) and the
    # line (5, 3) -> (6, 5) passes (5, 4), not (6, 4). OpenCV 4.8 also sets (6, 4).
    quad = torch.tensor([[3, 4], [5, 3], [6, 5], [4, 5]])
    yy, xx = torch.meshgrid(torch.arange(9), torch.arange(9), indexing="ij")
    got = fill_poly_covers(quad, torch.stack([xx, yy], -1)[..., None, :].squeeze(-2), 9, 9)
    expected = torch.zeros(9, 9, dtype=torch.bool)
    expected[3, 5] = True
    expected[4, 3:6] = True
    expected[5, 4:7] = True
    assert torch.equal(got, expected)
    img = np.zeros((9, 9))
    ref.fill_poly_47(img, [quad.numpy()], 1.0)
    assert np.array_equal(img.astype(bool), expected.numpy())


_FIXTURE = np.load(Path(__file__).parent / "data" / "vad_cv47_reference.npz")


def test_fill_poly_matches_opencv_47_on_random_quads():
    """Every recorded quad (any yaw, thin, folded by the rounding, across the image edges) fills
    the very pixels OpenCV 4.7.0.72 set; so does the numpy port of the reference."""
    assert str(_FIXTURE["opencv_version"]).startswith("4.7.")
    rows, cols = (int(v) for v in _FIXTURE["quad_image"])
    quads = torch.from_numpy(_FIXTURE["quads"].astype(np.int64))
    yy, xx = torch.meshgrid(torch.arange(rows), torch.arange(cols), indexing="ij")
    got = fill_poly_covers(quads[:, None, None], torch.stack([xx, yy], -1)[None], cols, rows)
    digest = np.stack([ref.mask_digest(m) for m in got.numpy()])
    assert (digest != _FIXTURE["quad_mask_digest"]).any(axis=1).sum() == 0
    for q, want in list(zip(_FIXTURE["quads"], _FIXTURE["quad_mask_digest"], strict=True))[:300]:
        img = np.zeros((rows, cols))
        ref.fill_poly_47(img, [q], 1.0)
        assert np.array_equal(ref.mask_digest(img), want)


def _tensors(scene):
    return {k: torch.from_numpy(v) for k, v in scene.items()}


def _ours_per_sample(S):
    """(S, 3) per-sample VAD values of our implementation and (S, 6) its per-step scores."""
    valid = S["agent_future_mask"] & S["agent_mask"][..., None]
    args = (S["agent_box"], S["agent_future"], valid, S["agent_class"], L, W)
    scored = grid_collisions(S["plan"], *args) & ~grid_collisions(S["gt"][..., :2], *args)
    keep = full_future(S["gt_mask"], None)
    per = torch.stack([scored[:, :k].double().mean(1) for k in (2, 4, 6)], 1) * keep[:, None]
    return per.numpy(), scored & keep[:, None]


def test_vad_mode_matches_vad_with_opencv_47():
    """400 random scenes (half on a 0.25 m lattice, on cell and rounding boundaries): the same
    per-sample values at every horizon as VAD's code with OpenCV 4.7.0.72, and the same means."""
    scene = ref.make_scenes(int(_FIXTURE["scene_seed"]), int(_FIXTURE["scene_count"]))
    assert ref.scene_digest(scene) == str(_FIXTURE["scene_sha256"])  # the recorded scenes
    S = _tensors(scene)
    per, _ = _ours_per_sample(S)
    assert (per != _FIXTURE["per_sample"]).sum(axis=0).tolist() == [0, 0, 0]
    m = PlanCollision(mode="vad")
    for sl in (slice(0, 150), slice(150, None)):
        m.update(*(S[k][sl] for k in _ARGS), agent_class=S["agent_class"][sl])
    out = m.compute()
    want = 100 * _FIXTURE["mean"]
    assert [out[f"col_{h}s"].item() for h in (1, 2, 3)] == pytest.approx(want.tolist(), rel=1e-6)
    assert want.min() > 2  # the scenes do collide (and 281 of the 400 GTs collide at some step)


_ARGS = ("plan", "gt", "gt_mask", "agent_box", "agent_future", "agent_future_mask", "agent_mask")


def test_vad_mode_matches_the_slow_vad_port_step_by_step():
    """The line-by-line VAD port (real cv2 4.7 when importable) on other scenes, per step."""
    fill_poly, _name = ref.reference_fill_poly()
    scene = ref.make_scenes(7, 40)
    want, _ = ref.vad_plan_obj_box_col(scene, fill_poly)
    per, scored = _ours_per_sample(_tensors(scene))
    assert (per != want).sum(axis=0).tolist() == [0, 0, 0]
    assert scored.any()


def _straight(B, y=0.0):
    gt = torch.zeros(B, T, 3)
    gt[..., 0] = 2.0 * torch.arange(1, T + 1)
    gt[..., 1] = y
    return gt, torch.ones(B, T, dtype=torch.bool)


def test_plan_collision_vad_denominator_and_classes_hand_worked():
    gt, mask = _straight(1)  # GT at x = 2, 4, .., 12 on y = 0
    plan = gt[..., :2].clone()
    plan[..., 1] = 6.0
    fut = torch.full((1, 2, T, 3), 100.0)
    fut[..., 2] = 0.0
    fut[0, 0, 2, :2] = torch.tensor([6.0, 6.0])  # on the plan at step 3 only
    fut[0, 1, 4, :2] = torch.tensor([10.0, 0.0])  # on the GT (not the plan) at step 5
    box = torch.tensor([[[6.0, 6.0, 2.0, 2.0, 0.0], [10.0, 0.0, 2.0, 2.0, 0.0]]])
    fmask, amask = torch.ones(1, 2, T, dtype=torch.bool), torch.ones(1, 2, dtype=torch.bool)
    cls = torch.tensor([[VEHICLE, PEDESTRIAN]])
    m = PlanCollision(mode="vad")
    m.update(plan, gt, mask, box, fut, fmask, amask, agent_class=cls)
    out = m.compute()
    # VAD: per-step scores 0 0 1 0 0 0 (step 5's GT collision scores 0 and stays in the
    # denominator): 0/2, 1/4, 1/6 (the old counted-steps rate gave 1/5 at 3 s)
    assert out["col_1s"] == 0.0 and out["col_2s"] == pytest.approx(25.0)
    assert out["col_3s"] == pytest.approx(100 / 6)
    # a second sample whose GT collides at every step counts as 0: the means halve
    gt2 = gt.clone()
    fut2 = fut.clone()
    fut2[0, 1, :, :2] = gt2[0, :, :2]  # the pedestrian on the GT at every step
    m.update(plan, gt2, mask, box, fut2, fmask, amask, agent_class=cls)
    out = m.compute()
    assert out["col_2s"] == pytest.approx(12.5) and out["col_3s"] == pytest.approx(100 / 12)
    # obstacles (barriers, cones) are not drawn; cyclists are
    for c, rate in ((OBSTACLE, 0.0), (CYCLIST, 25.0)):
        m = PlanCollision(mode="vad")
        m.update(plan, gt, mask, box, fut, fmask, amask, agent_class=torch.tensor([[c, OBSTACLE]]))
        assert m.compute()["col_2s"] == pytest.approx(rate)
    m.reset()
    fmask[0, 0, 2] = False  # the agent is absent at step 3
    m.update(plan, gt, mask, box, fut, fmask, amask, agent_class=cls)
    m.update(plan, gt, mask, box, fut, torch.ones_like(fmask), torch.tensor([[False, True]]), agent_class=cls)
    assert m.compute()["col_3s"] == 0.0
    with pytest.raises(ValueError, match="agent_class"):
        m.update(plan, gt, mask, box, fut, fmask, amask)
    with pytest.raises(ValueError, match="mode"):
        PlanCollision(mode="grid")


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
        m.update(plan, gt, mask, box, fut, fmask, amask, agent_class=torch.tensor([[VEHICLE]]))
        rates[mode] = m.compute()["col_2s"].item()
    assert rates == {"box": 0.0, "vad": pytest.approx(25.0)}
