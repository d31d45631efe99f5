"""Target loss and the VAD planning losses on hand-worked cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from planner_scene import class_logits

from ntt.losses.planning_loss import (
    PlanBoundaryLoss,
    PlanCollisionLoss,
    PlanDirectionLoss,
    PlanRegressionLoss,
    compact_polylines,
)
from ntt.losses.target_loss import TargetLoss

T = torch.arange(1, 7, dtype=torch.float32)


def _batch(B: int = 1, gt: torch.Tensor | None = None, mask: torch.Tensor | None = None) -> dict:
    gt = torch.zeros(B, 6, 2) if gt is None else gt
    return {
        "ego_future": torch.cat([gt, torch.zeros(B, 6, 1)], -1),
        "ego_future_mask": torch.ones(B, 6, dtype=torch.bool) if mask is None else mask,
    }


def _straight_plan(y: float = 0.0, step: float = 2.0) -> torch.Tensor:
    return torch.stack([T * step, torch.full((6,), y)], -1)[None]


def _agents(positions: torch.Tensor, classes: list[int], confident: bool = True) -> dict:
    """positions (A, 6, 2) -> outputs with those futures as each agent's top motion mode."""
    A = positions.shape[0]
    modes = torch.full((1, A, 6, 6, 2), 500.0)
    modes[0, :, 2] = positions
    scores = torch.zeros(1, A, 6)
    scores[0, :, 2] = 5.0
    return {
        "agent_logits": class_logits(classes, confident)[None],
        "motion_modes": modes,
        "motion_scores": scores,
    }


def _map(lines: list[torch.Tensor], classes: list[int]) -> dict:
    points = torch.stack(lines)[None] if lines else torch.zeros(1, 0, 20, 2)
    return {
        "map_points": points,
        "map_logits": class_logits(classes)[None] if lines else torch.zeros(1, 0, 5),
    }


def _hline(y: float, x0: float = -10.0, x1: float = 40.0) -> torch.Tensor:
    return torch.stack([torch.linspace(x0, x1, 20), torch.full((20,), y)], -1)


# ---------------------------------------------------------------- target loss


def _target_outputs():
    cand = torch.tensor([[[0.0, 0.0], [10.0, 0.0], [10.0, 3.0], [50.0, 0.0]]]).repeat(2, 1, 1)
    mask = torch.tensor([[True, True, True, False], [True, True, True, True]])
    logits = torch.tensor([[0.5, 1.0, -0.5, 9.0], [0.0, 2.0, 1.0, -1.0]])
    return {"target_candidates": cand, "target_logits": logits, "target_mask": mask}


def _reference_target_loss(outputs, end_points, valid, mode):
    """Slow reference: loop over samples, brute-force nearest, numpy softmax."""
    losses = []
    for b in range(len(end_points)):
        if not valid[b]:
            continue
        m = outputs["target_mask"][b].numpy()
        cand = outputs["target_candidates"][b].numpy()[m]
        z = outputs["target_logits"][b].numpy()[m].astype(np.float64)
        prob = np.exp(z - z.max()) / np.exp(z - z.max()).sum()
        label = min(range(len(cand)), key=lambda i: float(np.hypot(*(cand[i] - end_points[b]))))
        loss = -math.log(prob[label])
        if mode == "soft":  # Gaussian label, sigma = 1 m, over the valid candidates
            w = np.array([math.exp(-float(np.sum((c - end_points[b]) ** 2)) / 2.0) for c in cand])
            loss = -float((w / w.sum() * np.log(prob)).sum())
        if mode == "bce":
            loss -= sum(math.log(1 - prob[j]) for j in range(len(cand)) if j != label)
        losses.append(loss)
    return sum(losses) / max(len(losses), 1)


@pytest.mark.parametrize("mode", ["bce", "nll", "soft"])
def test_target_loss_labels_nearest_candidate(mode):
    outputs = _target_outputs()
    gt = torch.zeros(2, 6, 2)
    gt[0, -1] = torch.tensor([9.0, 2.5])  # nearest: (10, 3), not the masked (50, 0)
    gt[1, -1] = torch.tensor([48.0, 0.0])  # nearest: (50, 0), valid in sample 1
    loss = TargetLoss(mode=mode)(outputs, _batch(2, gt))["target"]
    expected = _reference_target_loss(outputs, gt[:, -1].numpy(), [True, True], mode)
    assert loss.item() == pytest.approx(expected, rel=1e-5)


def test_soft_target_label_hand_value_and_its_narrow_limit():
    # candidates 0, 1 and 3 m from the end point, equal logits: p = 1/3 each
    outputs = {
        "target_candidates": torch.tensor([[[10.0, 0.0], [11.0, 0.0], [13.0, 0.0]]]),
        "target_logits": torch.zeros(1, 3),
        "target_mask": torch.ones(1, 3, dtype=torch.bool),
    }
    gt = torch.zeros(1, 6, 2)
    gt[0, -1] = torch.tensor([10.0, 0.0])
    # q = softmax(0, -0.5, -4.5); with p uniform, -sum q log p = log 3 whatever q is
    soft = TargetLoss(mode="soft")(outputs, _batch(1, gt))["target"]
    assert soft.item() == pytest.approx(math.log(3), rel=1e-6)
    outputs["target_logits"] = torch.tensor([[2.0, 1.0, 0.0]])
    log_p = torch.tensor([2.0, 1.0, 0.0]).log_softmax(0)
    q = torch.tensor([0.0, -0.5, -4.5]).softmax(0)
    soft = TargetLoss(mode="soft")(outputs, _batch(1, gt))["target"]
    assert soft.item() == pytest.approx(-(q * log_p).sum().item(), rel=1e-6)
    narrow = TargetLoss(mode="soft", sigma=0.05)(outputs, _batch(1, gt))["target"]
    nll = TargetLoss(mode="nll")(outputs, _batch(1, gt))["target"]
    assert narrow.item() == pytest.approx(nll.item(), rel=1e-6)
    with pytest.raises(ValueError, match="sigma"):
        TargetLoss(mode="soft", sigma=0.0)


def test_target_loss_skips_samples_without_3s_future_and_weights():
    outputs = _target_outputs()
    gt = torch.zeros(2, 6, 2)
    mask = torch.ones(2, 6, dtype=torch.bool)
    mask[1, -1] = False
    loss = TargetLoss(weight=0.2, mode="bce")(outputs, _batch(2, gt, mask))["target"]
    expected = _reference_target_loss(outputs, gt[:, -1].numpy(), [True, False], "bce")
    assert loss.item() == pytest.approx(0.2 * expected, rel=1e-5)
    mask[0, -1] = False
    assert TargetLoss()(outputs, _batch(2, gt, mask))["target"].item() == 0.0


def test_target_offset_sub_term_hand_value():
    # end point (9, 2.5): nearest candidate (10, 3) (not the masked (50, 0)), so the offset to learn
    # is (-1, -0.5); predicted (-1.5, 1.0) there: smooth L1 (beta 1) 0.5^2 / 2 + (1.5 - 0.5) = 1.125.
    # Sample 1 has no 3 s future (skipped); the others' offsets are never read.
    outputs = _target_outputs()
    offsets = torch.full((*outputs["target_candidates"].shape[:2], 2), 7.0)
    label = (outputs["target_candidates"][0] == torch.tensor([10.0, 3.0])).all(-1).nonzero()[0, 0]
    offsets[0, label] = torch.tensor([-1.5, 1.0])
    gt = torch.zeros(2, 6, 2)
    gt[0, -1] = torch.tensor([9.0, 2.5])
    mask = torch.ones(2, 6, dtype=torch.bool)
    mask[1, -1] = False
    terms = TargetLoss(offset_weight=2.0)({**outputs, "target_offsets": offsets}, _batch(2, gt, mask))
    assert terms["target_offset"].item() == pytest.approx(2.0 * 1.125, rel=1e-6)
    assert "target_offset" not in TargetLoss()(outputs, _batch(2, gt, mask))  # a head without offsets


def test_target_loss_needs_target_outputs():
    with pytest.raises(ValueError, match="target_candidates"):
        TargetLoss()({"plan": torch.zeros(1, 6, 2)}, _batch())


# ---------------------------------------------------------------- regression


def test_regression_zero_for_perfect_plan_and_l1_otherwise():
    gt = _straight_plan(0.5)
    reg = PlanRegressionLoss()
    assert reg({"plan": gt.clone()}, _batch(1, gt))["plan_reg"].item() == 0.0
    plan = gt.clone()
    plan[0, 2] += torch.tensor([1.0, -2.0])
    plan[0, 5] += torch.tensor([4.0, 0.0])  # an invalid step: ignored
    mask = torch.ones(1, 6, dtype=torch.bool)
    mask[0, 5] = False
    assert reg({"plan": plan}, _batch(1, gt, mask))["plan_reg"].item() == pytest.approx(3.0)


# ---------------------------------------------------------------- collision


def test_collision_positive_near_agent_zero_far():
    plan = _straight_plan()  # (2, 0), (4, 0), ... (12, 0)
    agent = torch.stack([T * 2.0, torch.full((6,), 1.0)], -1)  # 1 m to the left at every step
    col = PlanCollisionLoss()
    # d = 1 at each of the 6 steps -> 6 * (3 - 1)
    assert col({"plan": plan, **_agents(agent[None], [0])}, _batch())["plan_col"].item() == pytest.approx(
        12.0, abs=1e-4
    )
    far = agent + torch.tensor([0.0, 10.0])
    assert col({"plan": plan, **_agents(far[None], [0])}, _batch())["plan_col"].item() == 0.0
    # only the top-scoring motion mode counts: the near agent in another mode is ignored
    outputs = {"plan": plan, **_agents(far[None], [0])}
    outputs["motion_modes"][0, 0, 4] = agent
    assert col(outputs, _batch())["plan_col"].item() == 0.0


def test_collision_ignores_unsure_and_non_vehicle_agents():
    plan = _straight_plan()
    agent = torch.stack([T * 2.0, torch.full((6,), 1.0)], -1)[None]
    col = PlanCollisionLoss()
    assert col({"plan": plan, **_agents(agent, [0], confident=False)}, _batch())["plan_col"].item() == 0.0
    assert col({"plan": plan, **_agents(agent, [1])}, _batch())["plan_col"].item() == 0.0  # pedestrian
    assert PlanCollisionLoss(agent_classes=(0, 1))({"plan": plan, **_agents(agent, [1])}, _batch())[
        "plan_col"
    ].item() == pytest.approx(12.0, abs=1e-4)


def test_collision_lateral_longitudinal_variant():
    plan = _straight_plan()
    agent = plan[0] + torch.tensor([2.0, 0.5])  # dx = 2 (longitudinal), dy = 0.5 (lateral), d = 2.06 < 3
    col = PlanCollisionLoss(mode="lateral_longitudinal")
    # per step: (1.5 - 0.5) + (3.0 - 2.0) = 2
    assert col({"plan": plan, **_agents(agent[None], [0])}, _batch())["plan_col"].item() == pytest.approx(
        12.0, abs=1e-4
    )
    beyond = plan[0] + torch.tensor([3.5, 0.0])  # farther than alpha = 3 m: filtered out
    assert col({"plan": plan, **_agents(beyond[None], [0])}, _batch())["plan_col"].item() == 0.0


# ---------------------------------------------------------------- boundary


def test_boundary_penalty_hand_worked():
    bd = PlanBoundaryLoss()
    near, far = _straight_plan(1.2), _straight_plan(0.0)  # boundary at y = 1.5
    scene = _map([_hline(1.5), _hline(0.9)], [1, 0])  # the y = 0.9 line is a divider: ignored
    assert bd({"plan": far, **scene}, _batch())["plan_bd"].item() == 0.0
    assert bd({"plan": near, **scene}, _batch())["plan_bd"].item() == pytest.approx(6 * 0.7, abs=1e-4)


def test_boundary_zeroed_after_crossing():
    plan = torch.tensor([[[2.0, 0.0], [4.0, 0.9], [6.0, 1.9], [8.0, 2.5], [10.0, 3.0], [12.0, 3.0]]])
    scene = _map([_hline(1.5)], [1])
    out = PlanBoundaryLoss()({"plan": plan, **scene}, _batch())["plan_bd"].item()
    assert out == pytest.approx(0.4, abs=1e-4)  # only step 2 (d = 0.6); step 3 crosses, then 0
    keep = PlanBoundaryLoss(stop_after_crossing=False)({"plan": plan, **scene}, _batch())["plan_bd"].item()
    assert keep == pytest.approx(0.4 + 0.6 + 0.0, abs=1e-4)  # steps 3 (d = 0.4) too; others beyond 1 m


# ---------------------------------------------------------------- direction


def test_direction_hand_worked():
    heading = 0.3
    plan = (T[:, None] * 1.0 * torch.tensor([math.cos(heading), math.sin(heading)]))[None]
    # divider y = 0.5: distances |y - 0.5| = 0.2, 0.09, 0.39, 0.68, 0.98, 1.27 (all within 2 m)
    forward = _map([_hline(0.5)], [0])
    backward = _map([_hline(0.5).flip(0)], [0])  # a divider has no direction: same loss
    d = PlanDirectionLoss(weight=1.0)
    assert d({"plan": plan, **forward}, _batch())["plan_dir"].item() == pytest.approx(6 * heading, abs=1e-4)
    assert d({"plan": plan, **backward}, _batch())["plan_dir"].item() == pytest.approx(6 * heading, abs=1e-4)
    # a divider 5 m away is ignored; an ego moving < 1 m is ignored
    assert d({"plan": plan, **_map([_hline(8.0)], [0])}, _batch())["plan_dir"].item() == 0.0
    assert d({"plan": plan * 0.1, **forward}, _batch())["plan_dir"].item() == 0.0
    # aligned plan: zero
    assert d({"plan": _straight_plan(0.0), **forward}, _batch())["plan_dir"].item() == pytest.approx(
        0.0, abs=1e-5
    )


def test_direction_default_weight_is_half():
    plan = (T[:, None] * torch.tensor([math.cos(0.3), math.sin(0.3)]))[None]
    assert PlanDirectionLoss()({"plan": plan, **_map([_hline(0.5)], [0])}, _batch())["plan_dir"].item() == (
        pytest.approx(0.5 * 6 * 0.3, abs=1e-4)
    )


# ---------------------------------------------------------------- empty scenes


@pytest.mark.parametrize("num", [0, 3])
def test_every_term_finite_without_predictions(num):
    plan = _straight_plan().requires_grad_(True)
    outputs = {
        "plan": plan,
        "agent_logits": class_logits([0] * num, confident=False)[None] if num else torch.zeros(1, 0, 5),
        "motion_modes": torch.zeros(1, num, 6, 6, 2),
        "motion_scores": torch.zeros(1, num, 6),
        "map_points": torch.zeros(1, num, 20, 2),
        "map_logits": class_logits([0] * num, confident=False)[None] if num else torch.zeros(1, 0, 5),
    }
    batch = _batch(1, _straight_plan(0.3))
    total = 0.0
    for term in (PlanCollisionLoss(), PlanBoundaryLoss(), PlanDirectionLoss(), PlanRegressionLoss()):
        value = term(outputs, batch)[term.name]
        assert torch.isfinite(value)
        if term.name != "plan_reg":
            assert value.item() == 0.0
        total = total + value
    total.backward()
    assert torch.isfinite(plan.grad).all()


# ---------------------------------------------------------------- compaction of the kept map elements


def _random_map_scene(seed: int, B: int = 4, L: int = 12) -> dict:
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(B, L, 5, generator=g) * 3.0  # some elements confident, of mixed classes
    start = torch.randn(B, L, 1, 2, generator=g) * 4
    points = torch.cumsum(torch.randn(B, L, 20, 2, generator=g), dim=2) + start
    plan = torch.cumsum(torch.randn(B, 6, 2, generator=g) + torch.tensor([1.5, 0.0]), dim=1)
    return {"plan": plan, "map_logits": logits, "map_points": points}


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("detach", [True, False])
def test_boundary_and_direction_equal_the_uncompacted_reference(seed, detach, monkeypatch):
    """The losses on the compacted kept elements equal the slow path over all L slots (values and
    gradients w.r.t. plan and map points), checked by switching the compaction off."""
    from ntt.losses import planning_loss

    def run(compact: bool) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        if not compact:
            monkeypatch.setattr(planning_loss, "compact_polylines", lambda points, keep: (points, keep))
        else:
            monkeypatch.undo()
        outputs = {k: v.clone().requires_grad_(k != "map_logits") for k, v in _random_map_scene(seed).items()}
        terms = (PlanBoundaryLoss(detach_perception=detach), PlanDirectionLoss(detach_perception=detach))
        values = [term(outputs, _batch(4))[term.name] for term in terms]
        torch.stack(values).sum().backward()
        grads = [outputs["plan"].grad] + ([] if detach else [outputs["map_points"].grad])
        return values, grads

    fast_values, fast_grads = run(True)
    slow_values, slow_grads = run(False)
    assert any(v.item() > 0 for v in slow_values)  # the scene exercises the terms
    for fast, slow in zip(fast_values + fast_grads, slow_values + slow_grads, strict=True):
        torch.testing.assert_close(fast, slow)


def test_compact_polylines_keeps_order_and_pads_to_largest_count():
    points = torch.arange(3 * 4 * 2 * 2, dtype=torch.float32).view(3, 4, 2, 2)
    keep = torch.tensor([[False, True, False, True], [True, False, False, False], [False] * 4])
    out, mask = compact_polylines(points, keep)
    assert out.shape == (3, 2, 2, 2)
    assert mask.tolist() == [[True, True], [True, False], [False, False]]
    torch.testing.assert_close(out[0], points[0, [1, 3]])
    torch.testing.assert_close(out[1, 0], points[1, 0])
