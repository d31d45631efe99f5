"""The two-stage map and agent decoders: dense proposals (ntt.model.proposals) and their loss
(ntt.losses.proposal_loss), against hand-worked anchors, cells, heatmaps and selections."""

from __future__ import annotations

import math

import pytest
import torch

from ntt.losses.agent_loss import AgentDetectionLoss
from ntt.losses.map_loss import MapDetectionLoss
from ntt.losses.proposal_loss import (
    agent_proposal_loss,
    anchor_cells,
    element_anchors,
    heatmap_targets,
    map_proposal_loss,
    penalty_reduced_focal,
)
from ntt.model.agent_decoder import AgentDecoder
from ntt.model.layers import BEVBox
from ntt.model.map_decoder import MapDecoder
from ntt.model.proposals import CentreProposalHead, select_proposals

BOX = BEVBox()  # x [-30, 30], y [-15, 15]
ORDERS = ("line", "line", "polygon", "line")


def test_a_line_is_anchored_at_half_its_arc_length_in_either_direction():
    # uneven spacing: 0, 1, 2 then a long leg to 10 (length 10) and an L (length 4 + 4)
    line = torch.tensor([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [10.0, 0.0]])
    ell = torch.tensor([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [4.0, 4.0]])
    pts = torch.stack([line, ell, line.flip(0)])
    got = element_anchors(pts, torch.zeros(3, dtype=torch.bool))
    torch.testing.assert_close(got, torch.tensor([[5.0, 0.0], [4.0, 0.0], [5.0, 0.0]]))


def test_a_polygon_is_anchored_at_its_centroid_whatever_its_start():
    ring = torch.tensor([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    pts = torch.stack([ring, torch.roll(ring, 1, dims=0)])
    got = element_anchors(pts, torch.ones(2, dtype=torch.bool))
    torch.testing.assert_close(got, torch.tensor([[1.0, 1.0], [1.0, 1.0]]))


def test_anchor_cells_follow_the_raster_order_of_the_token_centres():
    h, w = 15, 8
    centres = BOX.cell_centres(h, w)  # (h * w, 2), raster order
    assert anchor_cells(centres, h, w, BOX).tolist() == list(range(h * w))
    corners = torch.tensor([[29.9, 14.9], [-29.9, -14.9], [40.0, 1.0]])  # front-left, rear-right, beyond
    assert anchor_cells(corners, h, w, BOX).tolist() == [0, h * w - 1, 3]  # y = 1 m: column 3 of 8


def test_heatmap_targets_peak_at_the_anchor_cell_and_fall_off_as_a_gaussian():
    h, w, sigma = 15, 8, 2.0
    centres = BOX.cell_centres(h, w)
    cell = 5 * w + 2
    anchor = (centres[cell] + torch.tensor([0.5, -0.5]))[None]  # inside that cell, off its centre
    t = heatmap_targets(anchor, torch.tensor([1]), torch.tensor([1]), (2, 4, h, w), sigma, BOX)
    assert t.shape == (2, 4, h, w) and t[0].abs().sum() == 0 and t[1, [0, 2, 3]].abs().sum() == 0
    flat = t[1, 1].flatten()
    assert flat[cell] == 1.0 and int((flat == 1.0).sum()) == 1
    d2 = ((centres[cell + 1] - anchor[0]) ** 2).sum()  # the right-hand neighbour (4 m cells)
    assert flat[cell + 1].item() == pytest.approx(math.exp(-d2.item() / (2 * sigma**2)))
    # a second anchor of the class: the target is the larger of the two Gaussians
    two = torch.cat([anchor, centres[cell + 2][None]])
    t2 = heatmap_targets(two, torch.tensor([1, 1]), torch.tensor([1, 1]), (2, 4, h, w), sigma, BOX)[
        1, 1
    ].flatten()
    assert t2[cell] == 1.0 and t2[cell + 2] == 1.0 and t2[cell + 1] >= flat[cell + 1]


def test_penalty_reduced_focal_by_hand():
    logits = torch.tensor([0.0, math.log(3.0)]).view(1, 1, 1, 2)  # p = 0.5, 0.75
    target = torch.tensor([1.0, 0.5]).view(1, 1, 1, 2)
    pos = -((1 - 0.5) ** 2) * math.log(0.5)
    neg = -((1 - 0.5) ** 4) * 0.75**2 * math.log(0.25)
    assert penalty_reduced_focal(logits, target).item() == pytest.approx(pos + neg)  # one positive


def test_selection_keeps_local_maxima_best_first_with_their_class_and_points():
    heat = torch.full((1, 2, 4, 4), -10.0)
    heat[0, 0, 1, 1], heat[0, 0, 1, 2] = 3.0, 2.0  # a peak and its weaker neighbour (suppressed)
    heat[0, 1, 3, 0] = 1.0  # a peak of the other class
    points = torch.arange(2 * 4 * 4, dtype=torch.float32).view(1, 2, 4, 4, 1, 1).expand(-1, -1, -1, -1, 3, 2)
    chosen, cls, score = select_proposals(heat, points, 3)
    assert cls[0, :2].tolist() == [0, 1]
    assert chosen[0, 0, 0, 0].item() == 0 * 16 + 1 * 4 + 1 and chosen[0, 1, 0, 0].item() == 16 + 3 * 4
    assert score[0, 0].item() == pytest.approx(torch.sigmoid(torch.tensor(3.0)).item())
    assert score[0, 2].item() < 1e-4  # the third is a suppressed / background cell
    with pytest.raises(ValueError, match="proposal cells"):
        select_proposals(heat, points, 33)


def test_a_wider_window_suppresses_two_cells_away_and_keeps_three():
    heat = torch.full((1, 1, 1, 8), -10.0)
    heat[0, 0, 0, 0], heat[0, 0, 0, 2], heat[0, 0, 0, 5] = 3.0, 2.0, 1.0
    points = torch.arange(8, dtype=torch.float32).view(1, 1, 1, 8, 1, 1)
    chosen, _, score = select_proposals(heat, points, 3, window=3)  # all three are 3 x 3 maxima
    assert chosen[0, :, 0, 0].tolist() == [0.0, 2.0, 5.0]
    chosen, _, score = select_proposals(heat, points, 3, window=5)  # cell 2 lies within 2 of cell 0
    assert chosen[0, :2, 0, 0].tolist() == [0.0, 5.0] and score[0, 2].item() < 1e-4
    with pytest.raises(ValueError, match="odd"):
        select_proposals(heat, points, 3, window=4)


def test_an_upsampled_head_keeps_the_suppression_window_of_3_x_3_feature_cells():
    assert [CentreProposalHead(4, 1, 1, upsample=r).window for r in (1, 2, 3)] == [3, 5, 7]


def _gt_batch() -> dict[str, torch.Tensor]:
    line = torch.stack([torch.linspace(-20, 20, 20), torch.full((20,), 5.0)], dim=-1)
    ring = torch.stack([torch.linspace(0, 4, 20), torch.linspace(-8, -4, 20)], dim=-1)
    return {
        "map_points": torch.stack([line, ring, torch.zeros(20, 2)])[None],  # (1, 3, 20, 2) m
        "map_class": torch.tensor([[0, 2, 0]]),
        "map_mask": torch.tensor([[True, True, False]]),
    }


def test_proposal_points_equal_to_the_gt_in_its_anchor_cells_cost_nothing():
    batch, h, w = _gt_batch(), 15, 8
    points = torch.zeros(1, 4, h, w, 20, 2)
    cls = batch["map_class"][0, :2]
    anchors = element_anchors(batch["map_points"][0, :2], torch.tensor([False, True]))
    cells = anchor_cells(anchors, h, w, BOX)
    flat = points.view(1, 4, h * w, 20, 2)
    flat[0, cls, cells] = batch["map_points"][0, :2].flip(1)  # reversed: an equivalent order
    target = heatmap_targets(anchors, cls, torch.zeros(2, dtype=torch.long), (1, 4, h, w), 2.0, BOX)
    logits = torch.where(target == 1.0, 20.0, -20.0)
    heat, pts = map_proposal_loss(
        {"map_heatmap": logits, "map_proposal_points": points}, batch, ORDERS, 2.0, BOX
    )
    assert pts.item() == pytest.approx(0.0, abs=1e-6) and heat.item() < 1e-3
    off = points.clone()
    off.view(1, 4, h * w, 20, 2)[0, cls[0], cells[0], :, 0] += (
        6.0  # the line 6 m forward: 0.1 normalized in x
    )
    _, pts_off = map_proposal_loss(
        {"map_heatmap": logits, "map_proposal_points": off}, batch, ORDERS, 2.0, BOX
    )
    assert pts_off.item() == pytest.approx(0.1 / 2 / 2)  # mean over 2 coordinates, 2 elements


def test_the_two_stage_decoder_starts_from_the_selected_proposals():
    torch.manual_seed(0)
    dec = MapDecoder(dim=32, num_queries=4, num_layers=2, proposals=True).eval()
    head = dec.proposal_head
    assert isinstance(head, CentreProposalHead)
    bev_map = torch.randn(1, 32, 15, 8)
    scene = {"bev_tokens": bev_map.flatten(2).transpose(1, 2), "bev_map": bev_map}
    with torch.no_grad():
        out = dec(scene)
        chosen, _, _ = select_proposals(out["map_heatmap"], out["map_proposal_points"], 4)
        first = dec._initial(scene, torch.zeros(1, 4, 5, 32))[1]  # (1, Q, G, ppq, 2) normalized
    assert out["map_heatmap"].shape == (1, 4, 15, 8) and out["map_proposal_points"].shape == (
        1,
        4,
        15,
        8,
        20,
        2,
    )
    torch.testing.assert_close(BOX.to_meters(first.flatten(2, 3)), chosen)
    # untrained: offsets start at zero, so every proposal is its cell centre
    assert torch.allclose(chosen, chosen[:, :, :1].expand_as(chosen))
    loss = MapDetectionLoss()
    terms = loss(dec.train()(scene), _gt_batch())
    assert {"map_prop_heat", "map_prop_pts", "map_cls", "map_pts"} <= set(terms)
    assert "map_prop_heat" not in loss(MapDecoder(dim=32, num_queries=4)(scene), _gt_batch())


def _agent_batch() -> dict[str, torch.Tensor]:
    return {
        "agent_box": torch.tensor([[[10.3, -4.1, 4.5, 1.9, 0.0], [-7.0, 6.2, 0.6, 0.6, 1.0], [0.0] * 5]]),
        "agent_class": torch.tensor([[0, 1, 0]]),
        "agent_mask": torch.tensor([[True, True, False]]),
    }


def test_agent_centre_proposals_at_the_gt_centres_cost_nothing_and_an_offset_costs_its_l1():
    batch, h, w = _agent_batch(), 30, 15
    centres = batch["agent_box"][0, :2, :2]
    cls, cells = batch["agent_class"][0, :2], anchor_cells(centres, h, w, BOX)
    pred = torch.zeros(1, 4, h * w, 1, 2)
    pred[0, cls, cells, 0] = centres
    target = heatmap_targets(centres, cls, torch.zeros(2, dtype=torch.long), (1, 4, h, w), 1.0, BOX)
    logits = torch.where(target == 1.0, 20.0, -20.0)
    loss = lambda p: agent_proposal_loss(  # noqa: E731
        {"agent_heatmap": logits, "agent_proposal_centre": p.view(1, 4, h, w, 1, 2)}, batch, 1.0, BOX
    )
    heat, ctr = loss(pred)
    assert heat.item() < 1e-3 and ctr.item() == pytest.approx(0.0, abs=1e-7)
    pred[0, cls[1], cells[1], 0, 1] += 3.0  # the pedestrian 3 m to the left: 0.1 in v
    _, ctr = loss(pred)
    assert ctr.item() == pytest.approx(0.1 / 2 / 2)


def test_the_two_stage_agent_decoder_refines_from_the_selected_centres():
    torch.manual_seed(0)
    dec = AgentDecoder(dim=32, num_queries=6, num_layers=1, proposals=True, aux_outputs=False).eval()
    assert dec.ref_embed is None  # no learnt references to leave without a gradient
    bev_map = torch.randn(1, 32, 30, 15)
    scene = {"bev_tokens": torch.randn(1, 120, 32), "bev_map": bev_map}
    with torch.no_grad():
        _, ref, dense = dec._initial(scene, 1)
        chosen, _, _ = select_proposals(dense["agent_heatmap"], dense["agent_proposal_centre"], 6)
    torch.testing.assert_close(BOX.to_meters(ref.sigmoid()), chosen[:, :, 0], atol=1e-4, rtol=0)
    scene.update(map_points=torch.zeros(1, 2, 20, 2), map_tokens=torch.zeros(1, 2, 32))
    terms = AgentDetectionLoss()(dec.train()(scene), {**_agent_batch(), "agent_vel": torch.zeros(1, 3, 2)})
    assert {"agent_prop_heat", "agent_prop_ctr", "agent_cls"} <= set(terms)


def test_an_upsampled_head_predicts_each_sub_cell_from_its_own_channels_at_the_fine_cell_centres():
    # 1 x 1 convolutions with zero weights: each output channel is its bias. Channel (c, i, j) of
    # the heatmap conv must become sub-cell (i, j) of class c of every feature cell.
    r, h, w, c, p = 2, 3, 2, 2, 1
    head = CentreProposalHead(dim=4, num_classes=c, num_points=p, upsample=r)
    with torch.no_grad():
        for conv in (head.heatmap, head.offsets):
            conv.weight.zero_()
        head.heatmap.bias.copy_(torch.arange(c * r * r, dtype=torch.float32))  # value = c * 4 + i * 2 + j
    heatmap, points = head(torch.randn(1, 4, h, w))
    assert heatmap.shape == (1, c, r * h, r * w) and points.shape == (1, c, r * h, r * w, p, 2)
    rows, cols = torch.meshgrid(torch.arange(r * h), torch.arange(r * w), indexing="ij")
    expected = torch.stack([k * r * r + (rows % r) * r + cols % r for k in range(c)]).float()
    assert torch.equal(heatmap[0], expected)
    # zero offsets: every point sits at its fine cell's centre (raster order, 1 m cells on a 6 x 4 grid
    # of a 6 m x 4 m box): row 0 is the front edge, column 0 the left edge
    box = ((-3.0, 3.0), (-2.0, 2.0))
    head = CentreProposalHead(dim=4, num_classes=1, num_points=1, x_range=box[0], y_range=box[1], upsample=r)
    _, points = head(torch.randn(1, 4, h, w))
    assert torch.allclose(points[0, 0, 0, 0, 0], torch.tensor([2.5, 1.5]), atol=1e-6)
    assert torch.allclose(points[0, 0, 5, 3, 0], torch.tensor([-2.5, -1.5]), atol=1e-6)
    centres = BEVBox(*box).cell_centres(r * h, r * w)
    assert torch.allclose(points[0, 0, :, :, 0].reshape(-1, 2), centres, atol=1e-6)


def test_upsample_below_one_is_refused():
    with pytest.raises(ValueError, match="upsample"):
        CentreProposalHead(dim=4, num_classes=1, num_points=1, upsample=0)
