"""The frozen inference fast path (TargetPlanner.frozen): the eager planner's outputs in eval mode
for any N_t, both token-mask variants, several batch sizes; the scripted sampler equals the
eager one; refusals (training, a planner with a data-dependent decision)."""

from __future__ import annotations

import pytest
import torch
from fake_batch import fake_batch
from planner_scene import DENSE, class_logits, fake_scene, random_map

from ntt.model.planner import NTTPlanner, TargetCandidateSampler, TargetCmdPlanner, TargetEmbPlanner
from ntt.model.planner.frozen import _scripted_sampler

D = 32


def _scenes(B: int):
    """(scene, batch) pairs with different N_t: the fake scene with a padded token (mask
    variant), the same with every token valid (no-mask variant), no decoded centerline at all
    (the forward grid only) and random curvy lines."""
    scene, batch = fake_scene(B=B, D=D, seed=B), fake_batch(B=B, seed=B)
    scene["scene_mask"][0, 0] = False
    full = dict(scene, scene_mask=torch.ones_like(scene["scene_mask"]))
    no_lines = dict(scene, map_logits=class_logits([-1] * scene["map_logits"].shape[1]).expand(B, -1, -1))
    logits, points = random_map(B=B, Q=scene["map_logits"].shape[1], seed=B)
    curvy = dict(scene, map_logits=logits.float(), map_points=points.float())
    return [(s, batch) for s in (scene, full, no_lines, curvy)]


def _assert_same(fast: dict, slow: dict) -> None:
    assert fast.keys() == slow.keys()
    for key in ("target_candidates", "target_mask"):
        assert torch.equal(fast[key], slow[key]), key
    for key in ("target_logits", "target_point", "plan", "target_offsets"):
        if key in slow:
            torch.testing.assert_close(fast[key], slow[key], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("use_ego_status", [False, True])
@pytest.mark.parametrize(
    "cls, kwargs",
    [
        (NTTPlanner, {}),
        (NTTPlanner, {"path_features": True}),
        (NTTPlanner, {"target_offsets": True}),
        (NTTPlanner, {"signed_distance": True, "progress_prior": True}),  # reads the ego status
        (TargetEmbPlanner, {}),
    ],
)
def test_frozen_planner_matches_eager(cls, kwargs, use_ego_status):
    torch.manual_seed(0)
    ego_status = use_ego_status or kwargs.get("progress_prior", False)
    planner = cls(dim=D, num_heads=4, use_ego_status=ego_status, **kwargs)
    fast = planner.frozen()
    assert not planner.training  # frozen() switches the planner to eval
    n_ts = set()
    for B in (1, 3):
        for scene, batch in _scenes(B):
            with torch.no_grad():
                slow = planner(scene, batch)
            _assert_same(fast(scene, batch), slow)
            n_ts.add(slow["target_candidates"].shape[1])
    assert len(n_ts) >= 4  # several N_t through the same graphs
    assert len(fast._graphs) == 4  # per batch size and token-mask variant


def test_frozen_planner_with_a_single_candidate_slot():
    """N_t = 1 (no centerline, the forward region outside the range): the graph, traced at
    N_t = 2, still gives the eager outputs."""
    torch.manual_seed(1)
    planner = NTTPlanner(dim=D, candidates={"forward_x": (60.0, 70.0)})
    scene, batch = _scenes(2)[2]
    slow = planner.eval()(scene, batch)
    assert slow["target_candidates"].shape[1] == 1 and not slow["target_mask"].any()
    _assert_same(planner.frozen()(scene, batch), slow)


@pytest.mark.parametrize("seed", [0, 1])
def test_scripted_sampler_matches_eager(seed):
    logits, points = random_map(B=3, Q=7, seed=seed)
    for sampler in (TargetCandidateSampler(), TargetCandidateSampler(DENSE)):
        constants = sampler.constants(points.device, points.dtype, 3)
        cand, mask = _scripted_sampler()(logits, points, constants, sampler.scalars)
        eager_cand, eager_mask = sampler(logits, points)
        assert torch.equal(cand, eager_cand) and torch.equal(mask, eager_mask)


def test_frozen_planner_refusals():
    with pytest.raises(ValueError, match="data-dependent"):
        TargetCmdPlanner(dim=D).frozen()
    fast = NTTPlanner(dim=D).frozen()
    with pytest.raises(ValueError, match="inference only"):
        fast.train()
    fast.eval()  # fine
