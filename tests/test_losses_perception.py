"""Perception / prediction losses: focal, matching, map (equivariance), agent, motion, empty GT."""

import math

import numpy as np
import pytest
import torch
from fake_batch import fake_batch
from scipy.optimize import linear_sum_assignment
from torch.nn import functional as F

from ntt.losses.agent_loss import AgentDetectionLoss
from ntt.losses.focal import focal_class_cost, softmax_focal_loss
from ntt.losses.map_loss import MapDetectionLoss
from ntt.losses.matching import AGENT_MATCH_KEY, AgentMatcher, batched_assignment
from ntt.losses.motion_loss import MotionLoss, min_fde_mode
from ntt.losses.point_orders import point_orders

BIG = 20.0  # a logit that makes a class (almost) certain


# ---------------------------------------------------------------- focal and matching


def test_focal_loss_hand_value():
    logits = torch.tensor([[math.log(3.0), 0.0]])  # softmax = (0.75, 0.25)
    got = softmax_focal_loss(logits, torch.tensor([1]), gamma=2.0)
    assert got.item() == pytest.approx(-(0.75**2) * math.log(0.25), rel=1e-5)
    weighted = softmax_focal_loss(logits, torch.tensor([0]), 2.0, torch.tensor([0.5, 1.0]))
    assert weighted.item() == pytest.approx(-0.5 * 0.25**2 * math.log(0.75), rel=1e-5)
    x, y = torch.randn(7, 5), torch.randint(0, 5, (7,))
    torch.testing.assert_close(softmax_focal_loss(x, y, gamma=0.0), F.cross_entropy(x, y, reduction="none"))


def test_focal_class_cost_hand_value():
    logits = torch.tensor([[math.log(3.0), 0.0]])  # p = (0.75, 0.25)
    cost = focal_class_cost(logits, torch.tensor([0, 1]), alpha=0.25, gamma=2.0)
    p = torch.tensor([0.75, 0.25])
    want = 0.25 * (1 - p) ** 2 * -p.log() - 0.75 * p**2 * -(1 - p).log()
    torch.testing.assert_close(cost[0], want, rtol=1e-4, atol=1e-6)


def test_batched_assignment_recovers_known_permutations_and_ignores_padding():
    torch.manual_seed(0)
    gt = torch.randn(2, 6, 2) * 10
    perm = torch.stack([torch.randperm(6), torch.randperm(6)])
    pred = gt.gather(1, perm[..., None].expand(2, 6, 2)) + 0.01 * torch.randn(2, 6, 2)  # q predicts perm[q]
    mask = torch.ones(2, 6, dtype=torch.bool)
    assert torch.equal(batched_assignment(torch.cdist(pred, gt), mask), perm)
    mask[1, 3:] = False  # sample 1 has 3 valid GT (padding 3..5): only queries predicting 0..2 match
    cost = torch.cdist(pred, gt)
    cost[1, :, 3:] = float("nan")  # padding costs are ignored
    assign = batched_assignment(cost, mask)
    assert torch.equal(assign[0], perm[0])
    assert torch.equal(assign[1], torch.where(perm[1] < 3, perm[1], -1))
    mask[1] = False  # no GT at all: nothing matched
    assert (batched_assignment(torch.cdist(pred, gt), mask)[1] == -1).all()
    with pytest.raises(ValueError, match="NaN"):
        batched_assignment(torch.tensor([[[float("nan")]]]), torch.ones(1, 1, dtype=torch.bool))


def test_point_orders():
    assert point_orders("directed", 4).tolist() == [[0, 1, 2, 3]]
    assert point_orders("line", 4).tolist() == [[0, 1, 2, 3], [3, 2, 1, 0]]
    polygon = point_orders("polygon", 4)
    assert polygon.shape == (8, 4) and polygon.unique(dim=0).shape == (8, 4)  # 4 shifts x 2 directions
    assert polygon[0].tolist() == [0, 1, 2, 3] and [1, 2, 3, 0] in polygon.tolist()


# ---------------------------------------------------------------- map loss


def map_case(M=3, Q=5, seed=0):
    """A batch of M GT elements and predictions where query Q-1-m predicts element m exactly."""
    batch = fake_batch(B=1, M=M, A=2, seed=seed)
    batch["map_class"] = torch.tensor([[0, 2, 3]])[:, :M]
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(1, Q, 5, generator=g)
    points = torch.rand(1, Q, 20, 2, generator=g) * torch.tensor([60.0, 30.0]) - torch.tensor([30.0, 15.0])
    for m in range(M):
        logits[0, Q - 1 - m] = -BIG
        logits[0, Q - 1 - m, batch["map_class"][0, m]] = BIG
        points[0, Q - 1 - m] = batch["map_points"][0, m]
    for q in range(Q - M):
        logits[0, q] = -BIG
        logits[0, q, -1] = BIG  # confident no-object
    return {"map_logits": logits, "map_points": points}, batch


def test_map_loss_zero_for_perfect_predictions():
    outputs, batch = map_case()
    terms = MapDetectionLoss()(outputs, batch)
    assert set(terms) == {"map_cls", "map_pts"}
    assert terms["map_pts"].item() == pytest.approx(0.0, abs=1e-6)
    assert terms["map_cls"].item() == pytest.approx(0.0, abs=1e-6)


def test_map_loss_invariant_to_reversed_line_and_shifted_crossing():
    outputs, batch = map_case()
    outputs["map_points"] = outputs["map_points"] + 0.7 * torch.randn_like(outputs["map_points"])
    loss = MapDetectionLoss()
    base = loss(outputs, batch)
    moved = {k: v.clone() for k, v in batch.items()}
    moved["map_points"][0, 0] = batch["map_points"][0, 0].flip(0)  # divider reversed
    moved["map_points"][0, 1] = batch["map_points"][0, 1].roll(7, dims=0)  # crossing shifted
    moved["map_points"][0, 2] = batch["map_points"][0, 2].flip(0)  # centerline ("line" by default)
    for k in base:
        torch.testing.assert_close(loss(outputs, moved)[k], base[k])
    shifted_back = {k: v.clone() for k, v in batch.items()}
    shifted_back["map_points"][0, 1] = batch["map_points"][0, 1].flip(0).roll(3, dims=0)
    torch.testing.assert_close(loss(outputs, shifted_back)["map_pts"], base["map_pts"])
    # A directed class is not invariant to reversal.
    directed = MapDetectionLoss(class_orders=("line", "line", "polygon", "directed"))
    assert directed(outputs, moved)["map_pts"] > directed(outputs, batch)["map_pts"] + 1e-3


def reference_map_loss(loss: MapDetectionLoss, outputs, batch) -> dict[str, float]:
    """Slow MapDetectionLoss: per sample, per (query, GT) pair in Python, every equivalent order
    written out by hand (rolls and flips), scipy matching on that cost, then the same sums."""
    logits, pred = outputs["map_logits"], loss.bev_box.normalize(outputs["map_points"])
    gt = loss.bev_box.normalize(batch["map_points"])
    probs, cls_sum, pts_sum, matched = logits.softmax(-1), 0.0, 0.0, 0
    for b in range(pred.shape[0]):
        valid = batch["map_mask"][b].nonzero().squeeze(1).tolist()

        def pair_l1(q: int, g: int, b=b) -> float:
            c, p = int(batch["map_class"][b, g]), gt[b, g]
            kind = loss.class_orders[c]
            cands = [p] if kind == "directed" else [p, p.flip(0)]
            if kind == "polygon":
                cands = [p.roll(s, 0) for s in range(len(p))] + [p.flip(0).roll(s, 0) for s in range(len(p))]
            return min(float((pred[b, q] - o).abs().mean()) for o in cands)

        cost = np.zeros((pred.shape[1], len(valid)))
        for q in range(pred.shape[1]):
            for j, g in enumerate(valid):
                pr = float(probs[b, q, batch["map_class"][b, g]])
                focal = 0.25 * (1 - pr) ** 2 * -np.log(pr + 1e-8) - 0.75 * pr**2 * -np.log(1 - pr + 1e-8)
                cost[q, j] = loss.cls_weight * focal + loss.pts_weight * pair_l1(q, g)
        rows, cols = linear_sum_assignment(cost) if valid else ([], [])
        target = torch.full((pred.shape[1],), loss.num_classes)
        for q, j in zip(rows, cols, strict=True):
            target[q] = batch["map_class"][b, valid[j]]
            pts_sum += pair_l1(int(q), valid[j])
        matched += len(rows)
        cls_sum += float(softmax_focal_loss(logits[b], target, loss.gamma).sum())
    n = max(matched, 1)
    return {"map_cls": loss.cls_weight * cls_sum / n, "map_pts": loss.pts_weight * pts_sum / n}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_map_loss_equals_a_slow_reference_on_random_batches(seed):
    batch = fake_batch(B=3, M=5, A=2, seed=seed)
    g = torch.Generator().manual_seed(seed)
    batch["map_class"] = torch.tensor([0, 2, 1, 2, 3]).roll(seed).expand(3, 5).clone()  # 2 = polygon
    batch["map_mask"][2] = False  # a sample without map elements
    batch["map_mask"][1, 3:] = False
    points = batch["map_points"][:, torch.arange(8) % 5]  # noisy copies of the GT elements,
    points[:, 1::2] = points[:, 1::2].flip(2)  # every other one reversed,
    points[:, 2:6] = points[:, 2:6].roll(5, dims=2)  # some shifted along the element
    outputs = {
        "map_logits": torch.randn(3, 8, 5, generator=g),
        "map_points": points + 0.3 * torch.randn_like(points),
    }
    loss = MapDetectionLoss()
    got, want = loss(outputs, batch), reference_map_loss(loss, outputs, batch)
    for k in want:
        assert got[k].item() == pytest.approx(want[k], rel=1e-5)


def test_map_loss_point_term_hand_value():
    """One GT, one matching query offset by (+0.6 m, 0): normalized L1 = mean(0.6 / 60, 0) = 0.005."""
    outputs, batch = map_case(M=1, Q=2)
    outputs["map_points"] = outputs["map_points"].clone()
    outputs["map_points"][0, 1, :, 0] += 0.6
    terms = MapDetectionLoss(pts_weight=1.0)(outputs, batch)
    assert terms["map_pts"].item() == pytest.approx(0.005, rel=1e-4)


def test_map_loss_bad_class_raises():
    outputs, batch = map_case()
    batch["map_class"][0, 0] = 4
    with pytest.raises(ValueError, match="map_class"):
        MapDetectionLoss()(outputs, batch)


# ---------------------------------------------------------------- agent and motion losses


def agent_case(A=3, Q=5, K=6):
    """Predictions where query q = 2 + a predicts GT agent a exactly (class, box, velocity)."""
    batch = fake_batch(B=1, M=2, A=A, seed=3)
    logits = torch.full((1, Q, 5), -BIG)
    logits[..., -1] = BIG
    box = torch.zeros(1, Q, 5)
    box[..., 2:4] = 1.0
    vel = torch.zeros(1, Q, 2)
    for a in range(A):
        logits[0, 2 + a] = -BIG
        logits[0, 2 + a, batch["agent_class"][0, a]] = BIG
        box[0, 2 + a], vel[0, 2 + a] = batch["agent_box"][0, a], batch["agent_vel"][0, a]
    modes = box[:, :, None, None, :2] + torch.randn(1, Q, K, 6, 2)
    outputs = {"agent_logits": logits, "agent_box": box, "agent_vel": vel}
    outputs.update(motion_modes=modes, motion_scores=torch.zeros(1, Q, K))
    return outputs, batch


def test_agent_loss_zero_for_perfect_predictions_and_yaw_wraps():
    outputs, batch = agent_case()
    outputs["agent_box"][0, 2, 4] = batch["agent_box"][0, 0, 4] + 2 * math.pi  # same heading
    terms = AgentDetectionLoss()(outputs, batch)
    assert set(terms) == {"agent_cls", "agent_box", "agent_vel"}
    for k, v in terms.items():
        assert v.item() == pytest.approx(0.0, abs=1e-4), k
    assert outputs[AGENT_MATCH_KEY][0].tolist() == [-1, -1, 0, 1, 2]


def test_agent_assignment_is_computed_once_and_shared():
    outputs, batch = agent_case()
    calls = []

    class CountingMatcher(AgentMatcher):
        def __call__(self, outputs, batch):
            calls.append(1)
            return super().__call__(outputs, batch)

    matcher = CountingMatcher()
    AgentDetectionLoss(matcher=matcher)(outputs, batch)
    first = outputs[AGENT_MATCH_KEY]
    MotionLoss(matcher=matcher)(outputs, batch)
    assert len(calls) == 1 and outputs[AGENT_MATCH_KEY] is first


def test_motion_loss_picks_the_min_fde_mode():
    outputs, batch = agent_case(A=1, Q=3, K=3)
    batch["agent_future_mask"][:] = True
    centre = batch["agent_box"][0, 0, :2]
    gt_rel = batch["agent_future"][0, 0, :, :2] - centre  # (6, 2)
    rel = torch.stack([gt_rel + 0.1, gt_rel.clone(), gt_rel + 5.0])  # (3, 6, 2)
    rel[0, -1] += 3.0  # mode 0: best on average but far at the end
    rel[1, :-1] += 1.0  # mode 1: off by 1 m (x and y) on steps 1..5, exact at the end -> minFDE
    outputs["motion_modes"][0, 2] = outputs["agent_box"][0, 2, :2] + rel
    terms = MotionLoss(reg_weight=1.0, cls_weight=1.0, gamma=0.0)(outputs, batch)
    assert terms["motion_reg"].item() == pytest.approx(2.0 * 5 / 6, rel=1e-4)  # |1|+|1| on 5 of 6 steps
    assert terms["motion_cls"].item() == pytest.approx(math.log(3.0), rel=1e-4)  # uniform scores, label 1
    # The regressed mode follows the future mask: the last valid step decides minFDE.
    mask = torch.tensor([[True] * 5 + [False]])
    assert min_fde_mode(rel[None], gt_rel[None], mask).item() == 0


def test_losses_finite_and_differentiable_with_empty_gt():
    batch = fake_batch(B=2, M=0, A=0)
    outputs = {
        "map_logits": torch.randn(2, 4, 5, requires_grad=True),
        "map_points": torch.randn(2, 4, 20, 2, requires_grad=True),
        "agent_logits": torch.randn(2, 3, 5, requires_grad=True),
        "agent_box": torch.randn(2, 3, 5, requires_grad=True),
        "agent_vel": torch.randn(2, 3, 2, requires_grad=True),
        "motion_modes": torch.randn(2, 3, 6, 6, 2, requires_grad=True),
        "motion_scores": torch.randn(2, 3, 6, requires_grad=True),
    }
    leaves = list(outputs.values())
    terms = {}
    for loss in (MapDetectionLoss(), AgentDetectionLoss(), MotionLoss()):
        terms.update(loss(outputs, batch))
    assert all(torch.isfinite(v) for v in terms.values())
    assert terms["map_cls"] > 0 and terms["agent_cls"] > 0  # everything pushed to no-object
    sum(terms.values()).backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in leaves)


def test_losses_on_model_outputs_backpropagate():
    from ntt.model.agent_decoder import AgentDecoder
    from ntt.model.encoder import BEVRasterEncoder
    from ntt.model.map_decoder import MapDecoder
    from ntt.model.ntt_model import NTTModel

    model = NTTModel(
        BEVRasterEncoder(dim=32), MapDecoder(dim=32, num_queries=8), AgentDecoder(dim=32, num_queries=6)
    )
    batch = fake_batch(B=2)
    out = model(batch)
    terms = {}
    for loss in (MapDetectionLoss(), AgentDetectionLoss(), MotionLoss()):
        terms.update(loss(out, batch))
    total = sum(terms.values())
    assert torch.isfinite(total)
    total.backward()
    assert model.encoder.stem[0].weight.grad.abs().sum() > 0


def test_deep_supervision_matches_each_layer_anew():
    """An earlier layer predicting the same elements with its queries permuted costs nothing
    (matched on its own), and a perturbed earlier layer costs what it would cost as the last one."""
    outputs, batch = map_case()
    perm = torch.tensor([4, 0, 3, 1, 2])
    noisy = outputs["map_points"] + 0.5 * torch.randn_like(outputs["map_points"])
    outputs["map_aux_logits"] = torch.stack([outputs["map_logits"][:, perm], outputs["map_logits"]], dim=1)
    outputs["map_aux_points"] = torch.stack([outputs["map_points"][:, perm], noisy], dim=1)
    loss = MapDetectionLoss()
    terms = loss(outputs, batch)
    alone = loss({"map_logits": outputs["map_logits"], "map_points": noisy}, batch)
    assert terms["map_pts"].item() == pytest.approx(0.0, abs=1e-6)
    assert terms["map_pts_aux"].item() == pytest.approx(alone["map_pts"].item(), rel=1e-6)
    assert terms["map_cls_aux"].item() == pytest.approx(alone["map_cls"].item(), abs=1e-6)
    assert alone["map_pts"].item() > 0.01


def test_agent_deep_supervision_matches_each_layer_anew():
    outputs, batch = agent_case()
    perm = torch.tensor([3, 4, 0, 1, 2])
    noisy_box = outputs["agent_box"].clone()
    noisy_box[..., :2] += 0.8
    for key, last in (("logits", outputs["agent_logits"]), ("box", noisy_box), ("vel", outputs["agent_vel"])):
        first = {"logits": outputs["agent_logits"], "box": outputs["agent_box"], "vel": outputs["agent_vel"]}[
            key
        ]
        outputs[f"agent_aux_{key}"] = torch.stack([first[:, perm], last], dim=1)
    terms = AgentDetectionLoss()(outputs, batch)
    alone = AgentDetectionLoss()(
        {"agent_logits": outputs["agent_logits"], "agent_box": noisy_box, "agent_vel": outputs["agent_vel"]},
        batch,
    )
    assert terms["agent_box"].item() == pytest.approx(0.0, abs=1e-4)
    assert terms["agent_box_aux"].item() == pytest.approx(alone["agent_box"].item(), rel=1e-5)
    assert alone["agent_box"].item() > 0.1
