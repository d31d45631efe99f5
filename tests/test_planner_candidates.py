"""Target candidates: on decoded centerlines, around them, in the forward region; padded + masked.
The hand-worked checks use the paper-like dense preset; a slow per-sample reference checks the
vectorised sampler on both presets."""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from planner_scene import DENSE, PRESETS, class_logits, random_map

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
    # segments of 2 m (cut in 2 at 1 m spacing) and 1 m (kept whole): K = 2, one slot invalid
    dense, dirs, valid = densify_polylines(torch.tensor([[[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]]), 1.0, 16)
    torch.testing.assert_close(dense[valid], torch.tensor([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0]]))
    directions = dirs.expand_as(dense)[valid]  # one direction per point (L, P, 1, 2)
    torch.testing.assert_close(directions, torch.tensor([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]))
    # (L, P, K) slots: 2 on segment 0, 1 of 2 on segment 1, the last point alone
    assert valid.tolist() == [[[True, True], [True, False], [True, False]]]
    # the cap: a 10 m segment at 1 m spacing with max_subdivisions=4 -> 2.5 m steps
    dense, _, valid = densify_polylines(torch.tensor([[[0.0, 0.0], [10.0, 0.0]]]), 1.0, 4)
    torch.testing.assert_close(dense[valid][:, 0], torch.tensor([0.0, 2.5, 5.0, 7.5, 10.0]))


def test_candidates_on_decoded_centerline_offsets_and_forward_region():
    cfg = DENSE
    cand, mask = TargetCandidateSampler(cfg)(*_map())
    c0 = cand[0][mask[0]]
    # every metre along the decoded centerline (interpolated from 2 m spacing), and +-1, +-2 m beside it
    for x in range(0, 39):
        for dy in (0.0, -2.0, -1.0, 1.0, 2.0):
            assert _has(c0, (float(x), 2.0 + dy)), (x, dy)
    # the forward region grid (2 m grid from (2, -8) to (50, 8); where it meets a lane point the
    # two coincide exactly here)
    grid = forward_grid(cfg, torch.device("cpu"), torch.float32)
    assert len(grid) == 25 * 9
    assert all(_has(c0, tuple(p.tolist())) for p in grid)
    # nothing from the divider (y = -14) or the unsure centerline (y = 12)
    assert (c0[:, 1] > -9.0).all() and (c0[:, 1] < 9.0).all()


def test_padding_is_masked_and_counts_match():
    cfg = DENSE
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
    cfg = CandidateConfig(spacing=1.0, lateral_offsets=(), forward_y=(5.0, 8.0), dedup_resolution=0.5)
    cand, mask = TargetCandidateSampler(cfg)(logits, points)
    on_line = cand[0][mask[0] & ((cand[0, :, 1] + 3.0).abs() < 1e-5)]
    xs = on_line[:, 0].sort().values
    assert xs[0] == pytest.approx(-10.0) and xs[-1] == pytest.approx(37.5)
    assert (xs.diff() <= 1.0 + 1e-5).all()


def test_no_gradient_through_candidates():
    logits, points = _map()
    points = points.clone().requires_grad_(True)
    cand, _ = TargetCandidateSampler(DENSE)(logits.requires_grad_(True), points)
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


def _reference(cfg: CandidateConfig, map_logits: torch.Tensor, map_points: torch.Tensor) -> list[set]:
    """Slow reference: per sample, per centerline, per point, in Python; the first candidate in
    priority order (on-line points, then each offset, then the grid) keeps its cell."""
    out = []
    prob = map_logits.softmax(-1)[..., cfg.centerline_class]
    for b in range(map_points.shape[0]):
        lines = [
            map_points[b, q].tolist() for q in range(map_points.shape[1]) if prob[b, q] >= cfg.score_threshold
        ]
        ordered = []
        for offset in (0.0, *cfg.lateral_offsets):
            for line in lines:
                for j, (p0, p1) in enumerate(zip(line[:-1], line[1:], strict=True)):
                    length = math.dist(p0, p1)
                    k = min(max(math.ceil(length / cfg.spacing - 1e-6), 1), cfg.max_subdivisions)
                    ux, uy = ((p1[0] - p0[0]) / length, (p1[1] - p0[1]) / length) if length > 1e-9 else (0, 0)
                    last = [1.0] if j == len(line) - 2 else []
                    for t in [i / k for i in range(k)] + last:
                        x, y = p0[0] + t * (p1[0] - p0[0]), p0[1] + t * (p1[1] - p0[1])
                        ordered.append((x - offset * uy, y + offset * ux))
        ordered += [tuple(p) for p in forward_grid(cfg, torch.device("cpu"), torch.float64).tolist()]
        kept: dict[tuple[int, int], tuple[float, float]] = {}
        for x, y in ordered:
            if cfg.x_range[0] <= x <= cfg.x_range[1] and cfg.y_range[0] <= y <= cfg.y_range[1]:
                cell = (
                    math.floor((x - cfg.x_range[0]) / cfg.dedup_resolution),
                    math.floor((y - cfg.y_range[0]) / cfg.dedup_resolution),
                )
                kept.setdefault(cell, (round(x, 3), round(y, 3)))
        out.append(set(kept.values()))
    return out


@pytest.mark.parametrize("preset", ["cpu", "dense"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_vectorised_sampler_matches_the_slow_reference(preset, seed):
    cfg = CandidateConfig.from_any(OmegaConf.load(PRESETS / f"{preset}.yaml"))
    cfg.score_threshold = 0.3
    logits, points = random_map(B=3, Q=7, seed=seed)
    cand, mask = TargetCandidateSampler(cfg)(logits, points)
    for b, expected in enumerate(_reference(cfg, logits, points)):
        got = {(round(x, 3), round(y, 3)) for x, y in cand[b][mask[b]].tolist()}
        assert got == expected
        assert int(mask[b].sum()) == len(expected)  # no duplicates
        assert mask[b, : len(expected)].all()  # valid first, padding after


def test_each_sample_is_independent_of_the_batch():
    logits, points = random_map(B=4, Q=6, seed=3)
    sampler = TargetCandidateSampler()
    cand, mask = sampler(logits, points)
    for b in range(4):
        alone, alone_mask = sampler(logits[b : b + 1], points[b : b + 1])
        torch.testing.assert_close(cand[b][mask[b]], alone[0][alone_mask[0]])
    again, again_mask = sampler(logits, points)  # the per-batch-size grid cache is reused as is
    torch.testing.assert_close(again, cand)
    assert torch.equal(again_mask, mask)


def test_cpu_default_is_coarser_than_dense():
    logits, points = random_map(B=2, Q=8, seed=4)
    n_cpu = int(TargetCandidateSampler()(logits, points)[1].sum())
    n_dense = int(TargetCandidateSampler(DENSE)(logits, points)[1].sum())
    assert 0 < n_cpu < 0.7 * n_dense  # the same 2 m forward grid; fewer points along and beside the lines


def test_presets_match_the_config_defaults_and_compose():
    """The class default is the cpu preset; the target planners' configs default to the dense one
    (the target search's choice), the same preset for the three of them."""
    assert CandidateConfig.from_any(OmegaConf.load(PRESETS / "cpu.yaml")) == CandidateConfig()
    assert DENSE.spacing == 1.0 and DENSE.lateral_offsets == (-2.0, -1.0, 1.0, 2.0)  # DenseTNT's
    with initialize_config_dir(config_dir=str(PRESETS.parent), version_base="1.3"):
        for planner in ("ntt", "target_emb", "target_cmd"):
            default = compose(config_name=planner).candidates
            cpu = compose(config_name=planner, overrides=["candidates=cpu"]).candidates
            assert CandidateConfig.from_any(default) == DENSE
            assert CandidateConfig.from_any(cpu) == CandidateConfig()
