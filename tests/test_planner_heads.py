"""Target head and completion head: the equations of NTT_METHOD.md sections 4-5, masking,
permutation equivariance over candidates."""

from __future__ import annotations

import pytest
import torch

from ntt.model.planner.base import perceptron, perceptron_of_concat, scene_kv
from ntt.model.planner.completion import CompletionHead
from ntt.model.planner.target_head import TargetHead

D, H = 16, 4


def _inputs(B: int = 2, N: int = 7, Q: int = 5, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    cand = torch.randn(B, N, 2, generator=g) * 10
    mask = torch.ones(B, N, dtype=torch.bool)
    mask[1, -2:] = False
    p = torch.randn(B, D, generator=g)
    scene = torch.randn(B, Q, D, generator=g)
    scene_mask = torch.ones(B, Q, dtype=torch.bool)
    scene_mask[0, -1] = False
    return cand, mask, p, scene, scene_mask


def test_target_head_follows_the_equations():
    torch.manual_seed(0)
    head = TargetHead(D, H, num_blocks=1, position_scale=30.0).eval()
    cand, mask, p, scene, scene_mask = _inputs()
    f = head.g_1(cand / 30.0)  # F = g_1(F_t)
    block = head.blocks[0]
    f_1 = block.g_2(torch.cat([f, p[:, None].expand_as(f)], -1))  # F_1 = g_2(concat(F, P))
    f_2 = block.attn(f_1, scene, kv_mask=scene_mask)  # F_2 = CrossAttention(F_1, E_s)
    logits = head.g_3(torch.cat([p[:, None].expand_as(f_1), f_1, f_2], -1)).squeeze(-1)
    out, offsets = head(cand, mask, p, scene, scene_mask)
    assert offsets is None  # the paper's head: the target is a candidate
    torch.testing.assert_close(out[mask], logits[mask])
    assert (out[~mask] == torch.finfo(out.dtype).min).all()
    prob = out.softmax(-1)
    torch.testing.assert_close(prob.sum(-1), torch.ones(2))
    assert (prob[~mask] == 0).all()


def test_target_offsets_are_a_linear_map_of_the_logits_hidden_layer():
    torch.manual_seed(0)
    head = TargetHead(D, H, offsets=True).eval()
    cand, mask, p, scene, scene_mask = _inputs()
    logits, offsets = head(cand, mask, p, scene, scene_mask)
    f = head.g_1(cand / head.position_scale)
    f_1, f_2 = head.blocks[0](f, p, scene, scene_mask)
    hidden = head.g_3[0](torch.cat([p[:, None].expand_as(f_1), f_1, f_2], -1))
    torch.testing.assert_close(offsets, head.g_off(hidden))
    torch.testing.assert_close(logits[mask], head.g_3[1](hidden).squeeze(-1)[mask])
    assert offsets.shape == (*cand.shape[:2], 2)


@pytest.mark.parametrize("num_blocks", [1, 2])
def test_target_head_is_permutation_equivariant(num_blocks):
    torch.manual_seed(1)
    head = TargetHead(D, H, num_blocks=num_blocks).eval()
    cand, mask, p, scene, scene_mask = _inputs()
    perm = torch.randperm(cand.shape[1])
    out = head(cand, mask, p, scene, scene_mask).logits
    out_perm = head(cand[:, perm], mask[:, perm], p, scene, scene_mask).logits
    torch.testing.assert_close(out_perm, out[:, perm])


def test_masked_scene_tokens_are_ignored():
    torch.manual_seed(2)
    head = TargetHead(D, H).eval()
    cand, mask, p, scene, scene_mask = _inputs()
    changed = scene.clone()
    changed[0, -1] = 100.0  # masked token of sample 0
    torch.testing.assert_close(
        head(cand, mask, p, changed, scene_mask).logits, head(cand, mask, p, scene, scene_mask).logits
    )


def test_completion_follows_the_equations():
    torch.manual_seed(3)
    head = CompletionHead(D, H, num_steps=6, position_scale=30.0).eval()
    _, _, p, scene, scene_mask = _inputs()
    target = torch.tensor([[20.0, 1.0], [10.0, -3.0]])
    q = p + head.g_4(target / 30.0)  # Q_ego = P + g_4(p_t)
    q_attn = head.attn(q[:, None], scene, kv_mask=scene_mask)[:, 0]  # Q'_ego
    offsets = head.g_5(torch.cat([q, q_attn], -1)).view(2, 6, 2)  # T_hat (per-step displacements)
    plan = head(p, scene, scene_mask, target)
    assert plan.shape == (2, 6, 2)
    torch.testing.assert_close(plan, offsets.cumsum(dim=1))
    torch.testing.assert_close(plan.diff(dim=1), offsets[:, 1:])


def test_completion_target_argument_checked():
    with_target, without = CompletionHead(D, H), CompletionHead(D, H, use_target=False)
    _, _, p, scene, scene_mask = _inputs()
    assert without.g_4 is None
    with pytest.raises(ValueError, match="target_point"):
        with_target(p, scene, scene_mask)
    with pytest.raises(ValueError, match="target_point"):
        without(p, scene, scene_mask, torch.zeros(2, 2))


def test_perceptron_of_concat_equals_the_concatenation_values_and_gradients():
    torch.manual_seed(4)
    g = perceptron(2 * D + 3, D)
    shared = torch.randn(2, 1, D, requires_grad=True)  # broadcast to every token
    tokens_a = torch.randn(2, 7, D, requires_grad=True)
    tokens_b = torch.randn(2, 7, 3, requires_grad=True)
    parts = [shared, tokens_a, tokens_b]
    fast = perceptron_of_concat(g, parts)
    grads_fast = torch.autograd.grad(fast.square().sum(), [*parts, *g.parameters()])
    slow = g(torch.cat([shared.expand(-1, 7, -1), tokens_a, tokens_b], dim=-1))
    grads_slow = torch.autograd.grad(slow.square().sum(), [*parts, *g.parameters()])
    torch.testing.assert_close(fast, slow)
    for a, b in zip(grads_fast, grads_slow, strict=True):
        torch.testing.assert_close(a, b)
    with pytest.raises(ValueError, match="features"):
        perceptron_of_concat(g, [tokens_a])


def test_scene_kv_drops_an_all_valid_mask_only():
    tokens = torch.randn(2, 5, D)
    full = torch.ones(2, 5, dtype=torch.bool)
    partial = full.clone()
    partial[1, -1] = False
    assert scene_kv({"scene_tokens": tokens, "scene_mask": full})[1] is None
    assert scene_kv({"scene_tokens": tokens})[1] is None
    assert scene_kv({"scene_tokens": tokens, "scene_mask": partial})[1] is partial
    head = TargetHead(D, H).eval()
    cand, mask, p, scene, _ = _inputs()
    torch.testing.assert_close(
        head(cand, mask, p, scene, None).logits, head(cand, mask, p, scene, full).logits
    )


def test_ntt_path_features_are_arc_length_and_distance_of_each_candidate():
    from ntt.model.planner import NTTPlanner

    planner = NTTPlanner(dim=D, num_heads=H, path_features=True, position_scale=10.0)
    path = torch.stack([torch.linspace(0, 50, 11), torch.zeros(11)], dim=-1)[None]  # along x
    cand = torch.tensor([[[20.0, 3.0], [-5.0, 0.0], [60.0, -4.0]]])
    feats = planner.candidate_features({"nav_path": path}, cand)
    # (along, distance) / 10 m: beside the path at 20 m; behind its start; past its end (to the end point)
    torch.testing.assert_close(
        feats, torch.tensor([[[2.0, 0.3], [0.0, 0.5], [5.0, (10**2 + 4**2) ** 0.5 / 10]]])
    )
    assert (
        NTTPlanner(dim=D, num_heads=H, path_features=False).candidate_features({"nav_path": path}, cand)
        is None
    )
    assert planner.target_head.g_1[0].in_features == 4
    signed = NTTPlanner(dim=D, num_heads=H, signed_distance=True, position_scale=10.0)
    # the side: left of the path +, right -; on the path's line (behind its start) +
    torch.testing.assert_close(
        signed.candidate_features({"nav_path": path}, cand),
        torch.tensor([[[2.0, 0.3], [0.0, 0.5], [5.0, -((10**2 + 4**2) ** 0.5) / 10]]]),
    )
    # LEAK (ego status): at 5 m/s the constant-speed progress over 3 s is 15 m
    prior = NTTPlanner(dim=D, num_heads=H, progress_prior=True, use_ego_status=True, position_scale=10.0)
    batch = {"nav_path": path, "ego_status": torch.tensor([[5.0, 0.0, 0.0]])}
    along_minus_progress = prior.candidate_features(batch, cand)[..., 2]
    torch.testing.assert_close(along_minus_progress, torch.tensor([[0.5, -1.5, 3.5]]))
    assert prior.target_head.g_1[0].in_features == 5
    with pytest.raises(ValueError, match="use_ego_status"):
        NTTPlanner(dim=D, progress_prior=True)
