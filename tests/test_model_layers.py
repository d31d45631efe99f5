"""Shared layers: MLP, sine embedding, attention (vs a hand-written reference), masks."""

import math

import pytest
import torch
from torch import nn

from ntt.model.layers import MLP, BEVBox, CrossAttention, SelfAttention, sine_embedding


def test_mlp_structure_and_shape():
    m = MLP(4, 8, 3, num_layers=3)
    linears = [x for x in m if isinstance(x, nn.Linear)]
    assert [(lin.in_features, lin.out_features) for lin in linears] == [(4, 8), (8, 8), (8, 3)]
    assert isinstance(m[-1], nn.Linear)  # last layer plain
    assert sum(isinstance(x, nn.LayerNorm) for x in m) == 2
    assert not any(isinstance(x, nn.LayerNorm) for x in MLP(4, 8, 3, 3, norm=False))
    assert m(torch.randn(2, 5, 4)).shape == (2, 5, 3)
    with pytest.raises(ValueError):
        MLP(4, 8, 3, num_layers=0)


def test_sine_embedding_hand_value():
    xy = torch.tensor([[1.0, -2.0]])
    e = sine_embedding(xy, dim=8, scale=2.0, temperature=100.0)
    f = torch.tensor([1.0, 0.1]) / 2.0  # 100 ** (-k / 2) / scale, k = 0, 1
    want = torch.cat([(1.0 * f).sin(), (1.0 * f).cos(), (-2.0 * f).sin(), (-2.0 * f).cos()])
    torch.testing.assert_close(e[0], want)
    with pytest.raises(ValueError):
        sine_embedding(xy, dim=6, scale=1.0)


def reference_attention(m: CrossAttention, q, kv, mask, qpos, kpos):
    """Slow per-head softmax attention written from the definition."""
    h = m.num_heads
    d = q.shape[-1] // h
    Q = m.q_proj(q + qpos).unflatten(-1, (h, d))
    K = m.k_proj(kv + kpos).unflatten(-1, (h, d))
    V = m.v_proj(kv).unflatten(-1, (h, d))
    logits = torch.einsum("bqhd,bnhd->bhqn", Q, K) / math.sqrt(d)
    logits = logits.masked_fill(~mask[:, None, None, :], -math.inf)
    out = torch.einsum("bhqn,bnhd->bqhd", logits.softmax(-1), V).flatten(2)
    return m.norm(q + m.out_proj(out))


def test_cross_attention_matches_reference_and_ignores_masked_keys():
    torch.manual_seed(0)
    m = CrossAttention(16, 4).eval()
    q, qpos = torch.randn(2, 3, 16), torch.randn(2, 3, 16)
    kv, kpos = torch.randn(2, 5, 16), torch.randn(2, 5, 16)
    mask = torch.tensor([[1, 1, 0, 1, 0], [1, 1, 1, 1, 1]], dtype=torch.bool)
    out = m(q, kv, mask, qpos, kpos)
    torch.testing.assert_close(out, reference_attention(m, q, kv, mask, qpos, kpos))
    kv2 = kv.clone()
    kv2[0, 2] += 100.0  # a masked key / value changes nothing
    torch.testing.assert_close(m(q, kv2, mask, qpos, kpos), out)


def test_cross_attention_all_keys_masked_passes_query_through():
    m = CrossAttention(8, 2).eval()
    q, kv = torch.randn(2, 3, 8, requires_grad=True), torch.randn(2, 4, 8)
    mask = torch.zeros(2, 4, dtype=torch.bool)
    mask[1, 0] = True
    out = m(q, kv, mask)
    assert torch.isfinite(out).all()
    torch.testing.assert_close(out[0], m.norm(q[0]))
    out.sum().backward()
    assert torch.isfinite(q.grad).all()


def test_self_attention_is_permutation_equivariant():
    torch.manual_seed(1)
    m = SelfAttention(8, 2).eval()
    x = torch.randn(1, 6, 8)
    perm = torch.randperm(6)
    torch.testing.assert_close(m(x)[:, perm], m(x[:, perm]))


def test_bev_box_round_trip():
    box = BEVBox()
    xy = torch.tensor([[-30.0, -15.0], [30.0, 15.0], [0.0, 0.0]])
    torch.testing.assert_close(box.normalize(xy), torch.tensor([[0.0, 0.0], [1.0, 1.0], [0.5, 0.5]]))
    torch.testing.assert_close(box.to_meters(box.normalize(xy)), xy)
    with pytest.raises(ValueError):
        BEVBox((1.0, 0.0), (0.0, 1.0))
