"""Test-time navigation perturbations: hand-worked geometry of each kind, per-sample
determinism (independent of batch size and order) and the identity of the zero perturbation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ntt.planning.nav_perturb import (
    NavPerturbation,
    drop_points,
    dropped_mask,
    perturb_batch,
    perturb_nav_path,
    random_side,
)
from ntt.planning.polyline import arc_lengths, project_points

# straight ahead from x = -1 at 5 m spacing (the nav_path layout), 11 points
STRAIGHT = torch.stack([torch.arange(11.0) * 5 - 1, torch.zeros(11)], -1)
# 15 m straight, then a left turn of 90 deg, 35 m up
LEFT_L = torch.tensor(
    [[0, 0], [5, 0], [10, 0], [15, 0], [15, 5], [15, 10], [15, 15], [15, 20], [15, 25], [15, 30], [15, 35]],
    dtype=torch.float32,
)
RADIUS = 30.0
STEP = 2 * math.asin(2.5 / RADIUS)  # turn at every vertex of an arc sampled by 5 m chords


def arc(radius: float = RADIUS, n: int = 11, left: bool = True) -> torch.Tensor:
    """A circular bend from the origin heading +x, points 5 m apart along chords."""
    a = torch.arange(n, dtype=torch.float64) * STEP
    sign = 1.0 if left else -1.0
    return torch.stack([radius * a.sin(), sign * radius * (1 - a.cos())], -1).float()


def meta(n: int, offset: int = 0) -> torch.Tensor:
    return torch.stack([torch.arange(n) + offset, 3 * torch.arange(n) % 7], -1)


def batch_of(path: torch.Tensor, n: int) -> torch.Tensor:
    return path.expand(n, -1, -1).clone()


def final_heading(path: torch.Tensor) -> torch.Tensor:
    d = path[:, -1] - path[:, -2]
    return torch.atan2(d[:, 1], d[:, 0])


def test_lateral_bias_straight_every_point_at_b_on_a_drawn_side():
    b, n = 2.0, 16
    out = perturb_nav_path(batch_of(STRAIGHT, n), meta(n), NavPerturbation(lateral_m=b, seed=3))
    moved = out - STRAIGHT
    side = moved[:, 0, 1].sign()
    torch.testing.assert_close(moved, side[:, None, None] * torch.tensor([0.0, b]).expand(n, 11, 2))
    assert {1.0, -1.0} == set(side.tolist())  # both sides are drawn across samples
    torch.testing.assert_close(side.double(), random_side(meta(n).numpy().astype(np.uint64), 3, 1))


@pytest.mark.parametrize("left", [True, False])
def test_lateral_bias_curved_distance_b_outside_b_cos_inside(left):
    """On a bend turning by STEP at each interior vertex: a vertex moved to the outer side is |b|
    from the path (its nearest point is the vertex), to the inner side |b| cos(STEP / 2); the end
    points (one-sided normals) are |b| away either way."""
    b, n = 1.5, 16
    path = batch_of(arc(left=left), n)
    out = perturb_nav_path(path, meta(n), NavPerturbation(lateral_m=b))
    dist = project_points(path, out)[0]
    went_left = ((out - path)[:, 0] * torch.tensor([0.0, 1.0])).sum(-1) > 0  # the first segment is along +x
    inner = went_left == left
    expected = torch.full((n, 11), b)
    expected[inner, 1:-1] = b * math.cos(STEP / 2)
    torch.testing.assert_close(dist, expected, atol=1e-4, rtol=0)
    assert inner.any() and (~inner).any()


def test_longitudinal_shift_hand_worked_on_the_l_path():
    out = perturb_nav_path(LEFT_L[None], meta(1), NavPerturbation(longitudinal_m=3.0))[0]
    expected = [[3, 0], [8, 0], [13, 0], [15, 3], [15, 8], [15, 13], [15, 18], [15, 23], [15, 28]]
    expected += [[15, 33], [15, 38]]  # the last point: 3 m past the end, along the last segment
    torch.testing.assert_close(out, torch.tensor(expected, dtype=torch.float32))
    back = perturb_nav_path(LEFT_L[None], meta(1), NavPerturbation(longitudinal_m=-4.0))[0]
    torch.testing.assert_close(back[0], torch.tensor([-4.0, 0.0]))  # before the start, along segment 0
    torch.testing.assert_close(back[4], torch.tensor([15.0, 1.0]))


@pytest.mark.parametrize("shift", [2.5, -3.0, 7.0])
def test_longitudinal_shift_keeps_the_spacing_and_moves_the_start(shift):
    path = torch.stack([STRAIGHT, arc()])
    out = perturb_nav_path(path, meta(2), NavPerturbation(longitudinal_m=shift))
    # straight: the same points moved by `shift` along +x, spacing 5 m
    torch.testing.assert_close(out[0], STRAIGHT + torch.tensor([shift, 0.0]))
    torch.testing.assert_close((out[0, 1:] - out[0, :-1]).norm(dim=-1), torch.full((10,), 5.0))
    # curved: points inside the path lie on it, at their arc length + shift
    dist, along = project_points(path[1:], out[1:])
    cum = arc_lengths(path[1:])[0]
    inside = (cum + shift >= 0) & (cum + shift <= cum[-1])
    torch.testing.assert_close(dist[0, inside], torch.zeros(int(inside.sum())), atol=1e-4, rtol=0)
    torch.testing.assert_close(along[0, inside], (cum + shift)[inside], atol=1e-4, rtol=0)


def test_dropped_points_change_nothing_on_a_straight_path():
    n = 8
    out = perturb_nav_path(batch_of(STRAIGHT, n), meta(n), NavPerturbation(drop_points=4))
    torch.testing.assert_close(out, batch_of(STRAIGHT, n))


def test_dropped_points_cut_the_corner():
    corner = torch.zeros(1, 11, dtype=torch.bool)
    corner[0, 3] = True  # the corner (15, 0): midpoint of its neighbours (10, 0) and (15, 5)
    out = drop_points(LEFT_L[None], corner)[0]
    torch.testing.assert_close(out[3], torch.tensor([12.5, 2.5]))
    torch.testing.assert_close(out[torch.arange(11) != 3], LEFT_L[torch.arange(11) != 3])
    run = torch.zeros(1, 11, dtype=torch.bool)
    run[0, 3:5] = True  # two in a row: thirds between (10, 0) and (15, 10)
    out = drop_points(LEFT_L[None], run)[0]
    torch.testing.assert_close(out[3:5], torch.tensor([[35 / 3, 10 / 3], [40 / 3, 20 / 3]]))
    # every interior point dropped: the chord from the first to the last point, evenly
    out = perturb_nav_path(LEFT_L[None], meta(1), NavPerturbation(drop_points=9))[0]
    torch.testing.assert_close(out, torch.stack([torch.linspace(0, 15, 11), torch.linspace(0, 35, 11)], -1))


def test_dropped_mask_draws_k_interior_points_per_sample():
    keys = meta(12).numpy().astype(np.uint64)
    mask = dropped_mask(keys, seed=0, num_points=11, k=3)
    assert mask.shape == (12, 11) and (mask.sum(1) == 3).all()
    assert not mask[:, 0].any() and not mask[:, -1].any()
    assert len({tuple(row.tolist()) for row in mask}) > 1  # not the same points for every sample


def test_wrong_turn_mirrors_a_left_into_a_right_and_keeps_the_start():
    path = torch.stack([LEFT_L, arc(left=True), arc(left=False)])
    out = perturb_nav_path(path, meta(3), NavPerturbation(wrong_turn=True))
    assert final_heading(path)[0] > 1.5 and final_heading(out)[0] < -1.5  # +90 deg -> -90 deg
    torch.testing.assert_close(out[0, :4], LEFT_L[:4])  # up to the corner (15, 0)
    torch.testing.assert_close(out[0, 4:], LEFT_L[4:] * torch.tensor([1.0, -1.0]))
    assert (final_heading(out[1:]).sign() == -final_heading(path[1:]).sign()).all()
    # the arcs turn STEP per vertex: the first segment turned by > 30 deg is segment 4 (starts at point 4)
    first = math.floor(math.radians(30) / STEP) + 1
    torch.testing.assert_close(out[1:, : first + 1], path[1:, : first + 1])
    assert not torch.allclose(out[1:, first + 1 :], path[1:, first + 1 :])
    # mirrored about the incoming line: through point 4 along segment 3 (heading 3.5 STEP)
    h = 3.5 * STEP
    u = torch.tensor([math.cos(h), math.sin(h)])
    rel = path[1, first + 1 :] - path[1, first]
    reflected = path[1, first] + 2 * (rel @ u)[:, None] * u - rel
    torch.testing.assert_close(out[1, first + 1 :], reflected, atol=1e-4, rtol=0)
    # mirroring keeps the shape: the same segment lengths
    torch.testing.assert_close(
        (out[:, 1:] - out[:, :-1]).norm(dim=-1), (path[:, 1:] - path[:, :-1]).norm(dim=-1)
    )


def test_wrong_turn_gives_a_straight_path_a_turn_after_15_m():
    n = 12
    out = perturb_nav_path(batch_of(STRAIGHT, n), meta(n), NavPerturbation(wrong_turn=True))
    pivot = 3  # the first point at >= 15 m of arc length: (14, 0)
    torch.testing.assert_close(out[:, : pivot + 1], batch_of(STRAIGHT, n)[:, : pivot + 1])
    side = out[:, -1, 1].sign()  # the drawn side of the added turn
    beyond = torch.arange(1, 8, dtype=torch.float32) * 5  # the 7 points after it, 5 .. 35 m on
    left = torch.stack([torch.full((7,), 14.0), beyond], -1)  # rotated +90 deg about (14, 0)
    for sign in (1.0, -1.0):
        turned = out[side == sign, pivot + 1 :]
        torch.testing.assert_close(turned, (left * torch.tensor([1.0, sign])).expand_as(turned))
    assert (side > 0).any() and (side < 0).any()


ALL = NavPerturbation(lateral_m=1.0, longitudinal_m=-2.0, drop_points=3, wrong_turn=True, seed=7)


def test_deterministic_and_independent_of_batch_size_and_order():
    g = torch.Generator().manual_seed(0)
    path = torch.stack([STRAIGHT, LEFT_L, arc(), arc(left=False), STRAIGHT + 1, LEFT_L * 0.8])
    path = path + 0.3 * torch.randn(path.shape, generator=g)
    keys = meta(6, offset=40)
    out = perturb_nav_path(path, keys, ALL)
    assert torch.equal(out, perturb_nav_path(path, keys, ALL))
    perm = torch.tensor([4, 1, 5, 0, 3, 2])
    assert torch.equal(perturb_nav_path(path[perm], keys[perm], ALL), out[perm])
    for i in range(6):
        assert torch.equal(perturb_nav_path(path[i : i + 1], keys[i : i + 1], ALL), out[i : i + 1])
    other = perturb_nav_path(path, keys, NavPerturbation(**{**ALL.__dict__, "seed": 8}))
    assert not torch.equal(other, out)


def test_zero_perturbation_is_the_identity():
    path = torch.stack([STRAIGHT, LEFT_L])
    for p in (NavPerturbation(), NavPerturbation(seed=5, turn_angle_deg=10.0, turn_after_m=3.0)):
        assert perturb_nav_path(path, meta(2), p) is path
        assert p.is_identity and p.name == "clean"
    assert not NavPerturbation(drop_points=1).is_identity


def test_names():
    assert NavPerturbation(lateral_m=2.0).name == "lateral_2m"
    assert NavPerturbation(longitudinal_m=-5.0).name == "longitudinal_-5m"
    assert NavPerturbation(drop_points=3, wrong_turn=True).name == "drop_3+wrong_turn"
    assert NavPerturbation(lateral_m=1.5, seed=1).name == "lateral_1.5m_seed1"
    assert NavPerturbation(exit_swap=True, lateral_m=1.0).name == "exit_swap+lateral_1m"


def test_bad_arguments():
    with pytest.raises(ValueError, match="drop_points must be >= 0"):
        NavPerturbation(drop_points=-1)
    with pytest.raises(ValueError, match="turn_angle_deg"):
        NavPerturbation(turn_angle_deg=0.0)
    with pytest.raises(ValueError, match="9 interior points"):
        perturb_nav_path(STRAIGHT[None], meta(1), NavPerturbation(drop_points=10))
    with pytest.raises(ValueError, match="meta must be"):
        perturb_nav_path(STRAIGHT[None], meta(2), NavPerturbation(lateral_m=1.0))
    with pytest.raises(ValueError, match="nav_path must be"):
        perturb_nav_path(STRAIGHT, meta(1), NavPerturbation(lateral_m=1.0))


def exit_batch(exits: list[int]) -> dict[str, torch.Tensor]:
    """Samples with the given exit counts (0: not a decision sample); exit j's path is STRAIGHT
    moved j * 10 m to the left, so a path tells its exit."""
    n, x = len(exits), max(max(exits), 1)
    exit_nav = STRAIGHT + torch.stack([torch.zeros(x), torch.arange(x) * 10.0], -1)[:, None]
    return {
        "nav_path": batch_of(STRAIGHT, n),
        "meta": meta(n),
        "decision": torch.tensor(exits) > 0,
        "exit_nav": exit_nav.expand(n, -1, -1, -1).clone(),
        "exit_mask": torch.arange(x)[None] < torch.tensor(exits)[:, None],
    }


def test_exit_swap_gives_decision_samples_another_exits_path():
    exits = [2, 0, 3, 3, 3, 3, 3, 3, 3, 3]
    batch = exit_batch(exits)
    out = perturb_batch(batch, NavPerturbation(exit_swap=True))
    j = out["nav_exit"]
    assert j.dtype == torch.int64 and j[0] == 1 and j[1] == 0  # 2 exits: the other one; none: kept
    assert set(j[2:].tolist()) == {1, 2}  # 3 exits: one of the two others, drawn per sample
    torch.testing.assert_close(out["nav_path"][:, :, 1], (10.0 * j)[:, None].float().expand(-1, 11))
    assert batch["nav_path"][:, :, 1].abs().max() == 0  # the input batch is not changed
    # per-sample draws: the same exit in another batch order; another seed draws others
    perm = torch.arange(len(exits) - 1, -1, -1)
    again = perturb_batch({k: v[perm] for k, v in batch.items()}, NavPerturbation(exit_swap=True))
    assert torch.equal(again["nav_exit"], j[perm])
    draws = [perturb_batch(batch, NavPerturbation(exit_swap=True, seed=s))["nav_exit"] for s in range(1, 6)]
    assert any(not torch.equal(d, j) for d in draws)
    # a path error on top moves the swapped path; the clean batch needs no exit keys
    shifted = perturb_batch(batch, NavPerturbation(exit_swap=True, lateral_m=1.0))
    assert torch.equal(shifted["nav_exit"], j) and (shifted["nav_path"] - out["nav_path"]).abs().max() == 1.0
    plain = {"nav_path": batch["nav_path"], "meta": batch["meta"]}
    assert perturb_batch(plain, NavPerturbation()) is plain
    with pytest.raises(ValueError, match="exit_swap needs"):
        perturb_batch(plain, NavPerturbation(exit_swap=True))
