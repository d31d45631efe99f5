"""The raster scene encoder: token grid, positions in the raster convention, positional encoding."""

import pytest
import torch
from fake_batch import fake_batch

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE, RASTER_RES
from ntt.model.encoder import BEVRasterEncoder, SceneEncoder
from ntt.model.layers import sine_embedding


def test_tokens_shape_15_by_8():
    enc = BEVRasterEncoder(dim=32)
    out = enc(fake_batch(B=2))
    assert isinstance(enc, SceneEncoder)
    assert out["bev_tokens"].shape == (2, 15 * 8, 32)
    assert out["bev_pos"].shape == (2, 15 * 8, 32)
    assert out["bev_xy"].shape == (15 * 8, 2)


def test_token_positions_follow_raster_convention():
    xy = BEVRasterEncoder()(fake_batch(B=1))["bev_xy"]
    # Token 0 is the front-left cell: largest x and largest y.
    assert xy[0, 0] == xy[:, 0].max() and xy[0, 1] == xy[:, 1].max()
    grid = xy.reshape(15, 8, 2)
    assert (grid[1:, :, 0] < grid[:-1, :, 0]).all()  # rows run backwards
    assert (grid[:, 1:, 1] < grid[:, :-1, 1]).all()  # columns run rightwards
    # Rows: 120 raster rows / 15 tokens = 8 cells each; a token's x is the mean of its cells'
    # centres from the frames.py formula x = x_max - (i + 0.5) * res.
    cell_x = BEV_X_RANGE[1] - (torch.arange(120) + 0.5) * RASTER_RES
    torch.testing.assert_close(grid[:, 0, 0], cell_x.reshape(15, 8).mean(1))
    # The token grid spans the BEV range symmetrically.
    assert xy[:, 0].max() + xy[:, 0].min() == pytest.approx(0.0, abs=1e-5)
    assert xy[:, 1].max() < BEV_Y_RANGE[1] and xy[:, 1].min() > BEV_Y_RANGE[0]


def test_bev_pos_is_sine_embedding_of_centres():
    enc = BEVRasterEncoder(dim=32, pos_scale=2.0)
    out = enc(fake_batch(B=2))
    torch.testing.assert_close(out["bev_pos"][1], sine_embedding(out["bev_xy"], 32, 2.0))


def test_front_content_moves_front_tokens_most():
    """Receptive fields are local: an object painted at the front edge changes front tokens more
    than back tokens."""
    enc = BEVRasterEncoder().eval()
    batch = fake_batch(B=1)
    batch["raster"].zero_()
    with torch.no_grad():
        base = enc(batch)["bev_tokens"][0]
        batch["raster"][0, 4, 0:8, 24:36] = 1.0  # occupancy in the first 4 m ahead of the front edge
        moved = (enc(batch)["bev_tokens"][0] - base).norm(dim=-1).reshape(15, 8)
    assert moved[0].max() > 0 and moved[-1].max() == 0


def test_bad_raster_and_config_raise():
    with pytest.raises(ValueError, match="raster"):
        BEVRasterEncoder()({"raster": torch.zeros(1, 3, 120, 60)})
    with pytest.raises(ValueError):
        BEVRasterEncoder(widths=(32, 64), strides=(2,))


def test_channels_last_is_the_same_function_and_gradient():
    torch.manual_seed(0)
    nchw, nhwc = BEVRasterEncoder(channels_last=False), BEVRasterEncoder(channels_last=True)
    nhwc.load_state_dict(nchw.state_dict())  # the weights keep nhwc's layout
    assert nhwc.stem[0].weight.is_contiguous(memory_format=torch.channels_last)
    raster = fake_batch(B=3)["raster"]
    out = {}
    for name, enc in (("nchw", nchw), ("nhwc", nhwc)):
        tokens = enc({"raster": raster})["bev_tokens"]
        tokens.square().mean().backward()
        out[name] = (tokens.detach(), enc.stem[0].weight.grad.contiguous())
    torch.testing.assert_close(out["nhwc"][0], out["nchw"][0], rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(out["nhwc"][1], out["nchw"][1], rtol=1e-4, atol=1e-5)
