"""Evaluation pictures (ntt.viz.layers / figures) and per-sample selection (ntt.viz.selection):
what is drawn where (artist data, not only "a file exists"), the worst-sample order, and the
per-sample scores against PlanL2 / PlanCollision."""

from __future__ import annotations

import math

import matplotlib.image as mpimg
import numpy as np
import pytest
import torch
from fake_batch import fake_batch
from planner_scene import class_logits, fake_scene
from torch.utils.data import DataLoader

from ntt.lit.logging import draw_bev, figure_to_array
from ntt.metrics.per_sample import sample_scores
from ntt.metrics.planning import PlanCollision, PlanL2
from ntt.viz.draw import new_figure, to_picture
from ntt.viz.figures import draw_plan_figure, plan_figure, side_by_side, worst_grid
from ntt.viz.layers import top_candidates
from ntt.viz.selection import score_loader, worst_indices

B, Q_M, Q_A, N_T = 2, 6, 5, 8


def fake_outputs(batch: dict, targets: bool = True, seed: int = 0) -> dict[str, torch.Tensor]:
    """Model outputs for ``batch``: a fake scene, a plan near the GT and (optionally) targets."""
    g = torch.Generator().manual_seed(seed)
    out = fake_scene(B=B, Q_m=Q_M, Q_a=Q_A, seed=seed)
    out["plan"] = batch["ego_future"][..., :2] + 0.3 * torch.randn(B, 6, 2, generator=g)
    if targets:
        out["target_candidates"] = torch.stack(
            [torch.linspace(2, 30, N_T).expand(B, N_T), torch.linspace(-6, 6, N_T).expand(B, N_T)], -1
        )
        out["target_logits"] = (
            torch.tensor([[5.0, 1.0, 4.0, 3.0, 2.0, 0.0, -1.0, 6.0]]).expand(B, N_T).clone()
        )
        out["target_mask"] = torch.tensor([[False, True, True, True, True, True, True, False]]).expand(B, N_T)
        out["target_point"] = out["target_candidates"][:, 2]
        out["bev_xy"] = torch.zeros(7, 2)  # unbatched output key: must not be sliced by the drawing
    return out


def _png(fig, path) -> np.ndarray:
    fig.savefig(path)
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
    assert img[..., :3].std() > 0.05  # not a blank picture
    return img


@pytest.mark.parametrize("targets", [True, False])
def test_plan_figure_renders_with_and_without_targets(tmp_path, targets):
    batch = fake_batch(B=B, seed=0)
    outputs = fake_outputs(batch, targets=targets)
    _png(plan_figure(batch, outputs, 1, title="t"), tmp_path / "plan.png")
    ax = new_figure((4, 7)).subplots()
    art = draw_plan_figure(ax, batch, outputs, 1)
    assert ("candidates" in art) == targets and ("target_point" in art) == targets
    assert ax.get_xlim() == (-15.0, 15.0) and ax.get_ylim() == (-30.0, 30.0)  # metric BEV range, x up
    assert "forward" in ax.get_ylabel() and "left" in ax.get_xlabel()


def test_top_k_candidates_are_the_likeliest_valid_ones_shaded_by_probability():
    batch = fake_batch(B=B, seed=1)
    outputs = fake_outputs(batch)
    ax = new_figure((4, 7)).subplots()
    art = draw_plan_figure(ax, batch, outputs, 0, top_k=3)
    # logits 5 (invalid), 1, 4, 3, 2, 0, -1, 6 (invalid): the 3 likeliest valid are 2, 3, 4
    cand = outputs["target_candidates"][0].numpy()
    np.testing.assert_allclose(art["candidates"].get_offsets(), to_picture(cand[[2, 3, 4]]))
    valid = np.array([1.0, 4.0, 3.0, 2.0, 0.0, -1.0])
    prob = np.exp(valid) / np.exp(valid).sum()
    np.testing.assert_allclose(art["candidates"].get_array(), prob[[1, 2, 3]], rtol=1e-6)
    assert len(art["all_candidates"].get_offsets()) == 6  # every valid candidate, faint
    np.testing.assert_allclose(art["target_point"].get_offsets(), to_picture(cand[[2]]))
    idx, p = top_candidates(np.array([0.0, 2.0, 1.0]), np.array([True, False, True]), k=5)
    assert idx.tolist() == [2, 0] and p[1] == 0 and p.sum() == pytest.approx(1.0)  # k > valid: all valid


def test_plan_is_drawn_x_up_y_left_and_coloured_by_time():
    batch = fake_batch(B=B, seed=2)
    outputs = fake_outputs(batch)
    outputs["plan"][0] = torch.tensor(
        [[1.0, 2.0], [2.0, 2.5], [3.0, 3.0], [4.0, 3.0], [5.0, 3.0], [6.0, 3.0]]
    )
    ax = new_figure((4, 7)).subplots()
    art = draw_plan_figure(ax, batch, outputs, 0)
    offsets = art["plan"].get_offsets()
    np.testing.assert_allclose(offsets[0], [-2.0, 1.0])  # 1 m forward, 2 m left -> up and left
    np.testing.assert_allclose(art["plan"].get_array(), 0.5 * np.arange(1, 7))  # 0.5 .. 3 s
    gt = art["gt_future"].get_xydata()
    np.testing.assert_allclose(gt[1:], to_picture(batch["ego_future"][0, :, :2].numpy()))
    np.testing.assert_allclose(art["nav_path"].get_xydata(), to_picture(batch["nav_path"][0].numpy()))


def test_decoded_agents_above_score_with_their_likeliest_modes():
    batch = fake_batch(B=B, seed=3)
    outputs = fake_outputs(batch)
    outputs["agent_logits"][0] = class_logits([1, 0, -1, 2, 0], confident=True)
    outputs["agent_logits"][0, 4] = class_logits([0], confident=False)[0]  # below 0.5
    outputs["motion_scores"][0, 0] = torch.tensor([0.0, 3.0, 1.0, 2.0, -1.0, -2.0])
    ax = new_figure((4, 7)).subplots()
    art = draw_plan_figure(ax, batch, outputs, 0, score=0.5, num_modes=2)
    assert len(art["agents"]) == 3  # queries 0, 1, 3: a class above 0.5 (2 is no-object, 4 unsure)
    assert len(art["modes"]) == 3 * 2
    first, second = art["modes"][:2]  # agent 0: modes 1 then 3, more likely = more opaque
    np.testing.assert_allclose(first.get_xydata()[1:], to_picture(outputs["motion_modes"][0, 0, 1].numpy()))
    np.testing.assert_allclose(second.get_xydata()[1:], to_picture(outputs["motion_modes"][0, 0, 3].numpy()))
    assert first.get_alpha() > second.get_alpha()
    assert len(art["gt_agents"]) == int(batch["agent_mask"][0].sum())
    keep = outputs["map_logits"][0].softmax(-1)[:, :-1].amax(-1) >= 0.5
    assert len(art["map"]) == int(keep.sum()) and len(art["gt_map"]) == int(batch["map_mask"][0].sum())
    gt_only = draw_plan_figure(new_figure((4, 7)).subplots(), batch, outputs, 0, map_source="gt")
    assert "map" not in gt_only and "gt_map" in gt_only
    with pytest.raises(ValueError, match="map_source"):
        draw_plan_figure(ax, batch, outputs, 0, map_source="raster")


def test_side_by_side_and_grids(tmp_path):
    batch = fake_batch(B=B, seed=4)
    a, b = fake_outputs(batch, seed=0), fake_outputs(batch, targets=False, seed=1)
    fig = side_by_side(batch, a, b, 1, ("ntt", "vad"))
    _png(fig, tmp_path / "sbs.png")
    left, right = fig.axes[:2]
    assert left.get_xlim() == right.get_xlim() and left.get_ylim() == right.get_ylim()
    assert left.get_title().startswith("ntt") and right.get_title().startswith("vad")
    assert "[LEAK] straight" in left.get_title()
    fig = worst_grid(batch, a, [17, 4], "worst")
    _png(fig, tmp_path / "grid.png")
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles[0].startswith("#17") and titles[1].startswith("#4") and "L2≤3s" in titles[0]
    _png(worst_grid({}, {}, [], "nothing collides"), tmp_path / "empty.png")
    img = figure_to_array(draw_bev(batch, a, 0))  # the training callback's picture is the same drawing
    assert img.dtype == np.uint8 and img.shape[2] == 3 and img.std() > 5


def test_worst_indices_hand_case():
    score = np.array([0.5, np.nan, 2.0, 1.0, 2.0])
    assert worst_indices(score, 3).tolist() == [2, 4, 3]  # ties by position, NaN never
    assert worst_indices(score, 3, tiebreak=np.array([0, 0, 1, 0, 5])).tolist() == [4, 2, 3]
    assert worst_indices(score, 10).tolist() == [2, 4, 3, 0]
    assert worst_indices(score, 0).tolist() == []
    with pytest.raises(ValueError, match="k must be"):
        worst_indices(score, -1)


def _scene_with_collisions() -> tuple[dict, torch.Tensor]:
    """4 samples: 0 plan runs into agent 1; 1 plan = GT; 2 like 0 but the GT also hits agent 1
    at step 3 (that step is not counted); 3 has an incomplete future (not scored)."""
    batch = fake_batch(B=4, M=5, A=4, seed=5)
    plan = batch["ego_future"][..., :2].clone()
    for b in (0, 2):
        batch["agent_future"][b, 1, :, :2] = plan[b] + torch.tensor([0.0, 8.0])  # beside the GT ...
        batch["agent_future"][b, 1, :, 2] = 0.0
        batch["agent_future_mask"][b, 1] = True
        plan[b, 3:] = batch["agent_future"][b, 1, 3:, :2]  # ... and the plan moves onto it for steps 4-6
    batch["agent_future"][2, 1, 2, :2] = batch["ego_future"][2, 2, :2]  # the GT collides at step 3
    batch["agent_mask"][:, 1] = True
    batch["ego_future_mask"][3, 5] = False
    return batch, plan


def test_per_sample_scores_equal_the_metrics_on_one_sample_batches():
    batch, plan = _scene_with_collisions()
    s = sample_scores(plan, batch)
    for b in range(4):
        one = {k: v[b : b + 1] for k, v in batch.items()}
        l2, col = PlanL2(), PlanCollision()
        l2.update(plan[b : b + 1], one["ego_future"], one["ego_future_mask"])
        args = (one["agent_box"], one["agent_future"], one["agent_future_mask"], one["agent_mask"])
        col.update(plan[b : b + 1], one["ego_future"], one["ego_future_mask"], *args)
        ref_l2, ref_col = l2.compute()["l2_3s"].item(), col.compute()["col_3s"].item() / 100
        assert s["l2"][b].item() == pytest.approx(ref_l2, abs=1e-6, nan_ok=True)
        assert s["col_rate"][b].item() == pytest.approx(ref_col, abs=1e-6, nan_ok=True)
    assert s["collided"].tolist() == [True, False, True, False]
    assert s["col_rate"][0].item() == pytest.approx(3 / 6)  # steps 4, 5, 6 of 6
    assert s["col_rate"][2].item() == pytest.approx(3 / 5)  # step 3 excluded (the GT collides)
    assert s["l2"][1].item() == 0.0 and math.isnan(s["l2"][3].item()) and not s["full"][3]


class _Planner(torch.nn.Module):
    """Plans the GT future shifted 1 m left: per-sample L2 = 1."""

    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(()))

    def forward(self, batch):
        return {"plan": batch["ego_future"][..., :2] + torch.tensor([0.0, 1.0])}


def test_score_loader_indexes_in_loader_order_and_refuses_a_shuffle():
    samples = [{k: v[0] for k, v in fake_batch(B=1, seed=s).items()} for s in range(5)]
    collate = torch.utils.data.default_collate
    scores = score_loader(_Planner(), DataLoader(samples, batch_size=2, collate_fn=collate))
    assert scores.index.tolist() == [0, 1, 2, 3, 4] and np.allclose(scores.l2, 1.0)
    assert not scores.turning.any() and (scores.command == 2).all()  # LEAK labels carried along
    with pytest.raises(ValueError, match="unshuffled"):
        score_loader(_Planner(), DataLoader(samples, batch_size=2, shuffle=True, collate_fn=collate))


def test_colliding_plan_waypoints_are_crossed():
    batch, plan = _scene_with_collisions()
    outputs = {"plan": plan}
    for b, steps in ((0, [3, 4, 5]), (1, []), (2, [3, 4, 5])):  # sample 2: the plan also hits at step 3,
        art = draw_plan_figure(new_figure((4, 7)).subplots(), batch, outputs, b)  # but so does the GT
        np.testing.assert_allclose(
            art["collisions"].get_offsets(), to_picture(plan[b, steps].numpy()).reshape(-1, 2)
        )
        assert len(art["gt_agent_futures"]) == int(batch["agent_mask"][b].sum())
        if steps:  # the GT box hit at the first colliding step (4th): agent 1 there, under the plan
            (hit,) = art["agents_at_collision"]
            np.testing.assert_allclose(hit.get_xy()[:4].mean(0), to_picture(plan[b, 3].numpy()), atol=1e-4)
        else:
            assert "agents_at_collision" not in art
    assert sample_scores(plan, batch)["hit_steps"][2].tolist() == [False] * 3 + [True] * 3
    assert "COLLISION@2,2.5,3 s" in plan_figure(batch, outputs, 0).axes[0].get_title()
    assert "no collision" in plan_figure(batch, outputs, 1).axes[0].get_title()
