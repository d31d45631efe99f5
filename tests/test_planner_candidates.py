"""Target candidates: on decoded centerlines, around them, in the forward region; padded + masked."""

from __future__ import annotations

import pytest
import torch
from planner_scene import class_logits

from ntt.model.planner.candidates import (
    CandidateConfig,
    TargetCandidateSampler,
    densify_polylines,
    forward_grid,
    nearest_candidate,
)


def _line(x0: float, x1: float, y: float) -> torch.Tensor:
    return torch.stack([torch.linspace(x0, x1, 20), torch.full((20,), y)], dim=-1)


def _map():
    """Sample 0: a confident centerline y = 2 (x 0..38, 2 m between points), a confident divider
    at y = -14 and an unsure centerline at y = 12. Sample 1: no centerline at all."""
    points = torch.stack([_line(0.0, 38.0, 2.0), _line(0.0, 38.0, -14.0), _line(0.0, 38.0, 12.0)])
    logits0 = torch.cat([class_logits([3, 0]), class_logits([3], confident=False)])
    logits1 = class_logits([0, 1, -1])
    return torch.stack([logits0, logits1]), torch.stack([points, points])


def _has(cands: torch.Tensor, point: tuple[float, float], tol: float = 1e-5) -> bool:
    return bool(((cands - torch.tensor(point)).norm(dim=-1) < tol).any())


def test_densify_hand_worked():
    dense, dirs = densify_polylines(torch.tensor([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]), 2)
    torch.testing.assert_close(
        dense, torch.tensor([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 0.5], [2.0, 1.0]])
    )
    torch.testing.assert_close(
        dirs, torch.tensor([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])
    )


def test_candidates_on_decoded_centerline_offsets_and_forward_region():
    cfg = CandidateConfig()
    cand, mask = TargetCandidateSampler(cfg)(*_map())
    c0 = cand[0][mask[0]]
    # every metre along the decoded centerline (interpolated from 2 m spacing), and +-1, +-2 m beside it
    for x in range(0, 39):
        for dy in (0.0, -2.0, -1.0, 1.0, 2.0):
            assert _has(c0, (float(x), 2.0 + dy)), (x, dy)
    # the forward region grid (2 m grid from (2, -8) to (44, 8); where it meets a lane point the
    # two coincide exactly here)
    grid = forward_grid(cfg, torch.device("cpu"), torch.float32)
    assert len(grid) == 22 * 9
    assert all(_has(c0, tuple(p.tolist())) for p in grid)
    # nothing from the divider (y = -14) or the unsure centerline (y = 12)
    assert (c0[:, 1] > -9.0).all() and (c0[:, 1] < 9.0).all()


def test_padding_is_masked_and_counts_match():
    cfg = CandidateConfig()
    cand, mask = TargetCandidateSampler(cfg)(*_map())
    n_grid = len(forward_grid(cfg, torch.device("cpu"), torch.float32))
    assert int(mask[1].sum()) == n_grid  # no centerline: the forward region only
    assert int(mask[0].sum()) == cand.shape[1] > n_grid  # the largest sample sets N_t
    assert (cand[1][~mask[1]] == 0).all()
    c1 = cand[1][mask[1]]
    assert len(torch.unique(c1, dim=0)) == len(c1)


def test_spacing_along_centerline_at_most_one_metre():
    logits = class_logits([3])[None]
    x = torch.cumsum(torch.tensor([0.0] + [2.5] * 19), 0) - 10.0  # 2.5 m segments, x -10..37.5
    points = torch.stack([x, torch.full((20,), -3.0)], dim=-1)[None, None]
    cfg = CandidateConfig(lateral_offsets=(), forward_y=(5.0, 8.0))
    cand, mask = TargetCandidateSampler(cfg)(logits, points)
    on_line = cand[0][mask[0] & ((cand[0, :, 1] + 3.0).abs() < 1e-5)]
    xs = on_line[:, 0].sort().values
    assert xs[0] == pytest.approx(-10.0) and xs[-1] == pytest.approx(37.5)
    assert (xs.diff() <= 1.0 + 1e-5).all()


def test_no_gradient_through_candidates():
    logits, points = _map()
    points = points.clone().requires_grad_(True)
    cand, _ = TargetCandidateSampler()(logits.requires_grad_(True), points)
    assert not cand.requires_grad


def test_nearest_candidate_ignores_padding():
    cand = torch.tensor([[[0.0, 0.0], [5.0, 0.0], [9.0, 0.0]]])
    mask = torch.tensor([[True, True, False]])
    assert nearest_candidate(cand, mask, torch.tensor([[9.0, 0.0]])).item() == 1
    assert nearest_candidate(cand, mask, torch.tensor([[1.0, 1.0]])).item() == 0


def test_config_validation():
    with pytest.raises(ValueError, match="spacing"):
        CandidateConfig(spacing=0.0)
    with pytest.raises(ValueError, match="unknown"):
        CandidateConfig.from_any({"spacingg": 1.0})
    assert CandidateConfig.from_any({"lateral_offsets": [1, 2]}).lateral_offsets == (1.0, 2.0)
