"""Deformable attention over the BEV map: the sampling convention against the token centres, the
start pattern, and the two decoders running with it (plus deep supervision outputs)."""

import pytest
import torch
from fake_batch import fake_batch
from torch import nn

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE
from ntt.model.agent_decoder import AgentDecoder
from ntt.model.bev_attention import DeformableAttention, bev_cross_attention, bev_grid
from ntt.model.encoder import BEVRasterEncoder
from ntt.model.layers import BEVBox, token_centres
from ntt.model.map_decoder import MapDecoder


def identity_attention(dim: int, num_points: int = 1) -> DeformableAttention:
    """One head, no offsets, value / output projections = identity: out = norm(query + V(ref))."""
    attn = DeformableAttention(dim, num_heads=1, num_points=num_points)
    with torch.no_grad():
        attn.offsets.bias.zero_()
        for lin in (attn.value_proj, attn.out_proj):
            lin.weight.copy_(torch.eye(dim))
            lin.bias.zero_()
    attn.norm = nn.Identity()
    return attn


def test_a_reference_at_a_token_centre_reads_that_token():
    h, w, d = 15, 8, 4
    value = torch.randn(1, d, h, w)
    centres = token_centres(h, w, BEV_X_RANGE, BEV_Y_RANGE)  # (h * w, 2) m, raster order
    ref = BEVBox().normalize(centres)[None]  # (1, h * w, 2)
    out = identity_attention(d)(torch.zeros(1, h * w, d), ref, value)
    torch.testing.assert_close(out, value.flatten(2).transpose(1, 2), atol=1e-5, rtol=1e-5)


def test_between_two_token_centres_it_reads_their_mean_and_outside_it_reads_zero():
    h, w, d = 15, 8, 2
    value = torch.randn(1, d, h, w)
    c = token_centres(h, w, BEV_X_RANGE, BEV_Y_RANGE).view(h, w, 2)
    between = (c[3, 5] + c[4, 5]) / 2  # halfway between rows 3 and 4 of column 5
    outside = torch.tensor([BEV_X_RANGE[1] + 10.0, 0.0])  # 10 m ahead of the front edge
    ref = BEVBox().normalize(torch.stack([between, outside]))[None]
    out = identity_attention(d)(torch.zeros(1, 2, d), ref, value)
    torch.testing.assert_close(out[0, 0], (value[0, :, 3, 5] + value[0, :, 4, 5]) / 2)
    torch.testing.assert_close(out[0, 1], torch.zeros(d))


def test_bev_grid_maps_the_front_left_corner_to_grid_minus_one():
    # u = 1 (x_max, the front edge = row 0), v = 1 (y_max, the left edge = column 0)
    torch.testing.assert_close(bev_grid(torch.tensor([1.0, 1.0])), torch.tensor([-1.0, -1.0]))
    torch.testing.assert_close(bev_grid(torch.tensor([0.0, 0.0])), torch.tensor([1.0, 1.0]))


def test_start_pattern_spreads_heads_and_weights_samples_equally():
    attn = DeformableAttention(8, num_heads=4, num_points=3)
    bias = attn.offsets.bias.view(4, 3, 2)
    torch.testing.assert_close(bias[0, :, 0], torch.tensor([1.0, 2.0, 3.0]))  # head 0 along +u, 1..K cells
    torch.testing.assert_close(bias[1, 2], torch.tensor([0.0, 3.0]), atol=1e-6, rtol=0)  # head 1 along +v
    assert attn.weights(torch.randn(5, 8)).abs().max() == 0  # equal softmax weights


def test_unknown_cross_attention_kind_is_refused():
    with pytest.raises(ValueError, match="cross_attention"):
        bev_cross_attention(8, 2, kind="sparse")


def test_deformable_decoders_with_deep_supervision_train_every_parameter():
    d = 32
    encoder = BEVRasterEncoder(dim=d)
    maps = MapDecoder(dim=d, num_queries=6, cross_attention="deformable", aux_outputs=True)
    agents = AgentDecoder(
        dim=d, num_queries=5, cross_attention="deformable", iterative_refine=True, aux_outputs=True
    )
    scene = encoder(fake_batch(B=2))
    scene.update(maps(scene))
    scene.update(agents(scene))
    assert scene["bev_map"].shape == (2, d, 15, 8)
    assert scene["map_aux_logits"].shape == (2, 1, 6, 5) and scene["map_aux_points"].shape == (2, 1, 6, 20, 2)
    assert scene["agent_aux_box"].shape == (2, 1, 5, 5) and scene["agent_aux_vel"].shape == (2, 1, 5, 2)
    keys = [k for k in scene if k.startswith(("map_", "agent_", "motion_"))]
    sum(scene[k].float().sum() for k in keys).backward()
    params = (
        list(encoder.named_parameters()) + list(maps.named_parameters()) + list(agents.named_parameters())
    )
    missing = [n for n, p in params if p.grad is None or not p.grad.abs().sum() > 0]
    assert not missing, missing


def test_aux_outputs_need_a_prediction_per_layer():
    with pytest.raises(ValueError, match="iterative_refine"):
        MapDecoder(dim=8, iterative_refine=False, aux_outputs=True)
    with pytest.raises(ValueError, match="iterative_refine"):
        AgentDecoder(dim=8, iterative_refine=False, aux_outputs=True)


def test_a_finer_map_stride_taps_the_cnn_and_keeps_the_tokens():
    encoder = BEVRasterEncoder(dim=16, map_stride=4)
    out = encoder(fake_batch(B=2))
    assert out["bev_map"].shape == (2, 16, 30, 15) and out["bev_tokens"].shape == (2, 120, 16)
    coarse = BEVRasterEncoder(dim=16)
    assert coarse(fake_batch(B=1))["bev_map"].shape == (1, 16, 15, 8)
    with pytest.raises(ValueError, match="map_stride 3"):
        BEVRasterEncoder(dim=16, map_stride=3)
