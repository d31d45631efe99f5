"""Map and agent decoders and the whole NTTModel: shapes, ranges, invariants, planner call."""

import math

import pytest
import torch
from fake_batch import fake_batch

from ntt.model.agent_decoder import AgentDecoder
from ntt.model.encoder import BEVRasterEncoder
from ntt.model.map_decoder import MapDecoder
from ntt.model.ntt_model import NTTModel
from ntt.model.planner import NoTargetPlanner

D = 32


def small_model(planner=None, **map_kw) -> NTTModel:
    return NTTModel(
        BEVRasterEncoder(dim=D),
        MapDecoder(dim=D, num_queries=6, **map_kw),
        AgentDecoder(dim=D, num_queries=5),
        planner,
    )


@pytest.mark.parametrize(
    "map_kw",
    [
        {},
        {"points_per_query": 1},
        {"iterative_refine": False, "aux_outputs": False},
        {"cross_attention": "global"},
    ],
)
def test_output_shapes_and_ranges(map_kw):
    out = small_model(**map_kw)(fake_batch(B=2))
    shapes = {
        "bev_tokens": (2, 120, D),
        "bev_pos": (2, 120, D),
        "map_logits": (2, 6, 5),
        "map_points": (2, 6, 20, 2),
        "map_tokens": (2, 6, D),
        "agent_logits": (2, 5, 5),
        "agent_box": (2, 5, 5),
        "agent_vel": (2, 5, 2),
        "agent_tokens": (2, 5, D),
        "motion_modes": (2, 5, 6, 6, 2),
        "motion_scores": (2, 5, 6),
        "scene_tokens": (2, 11, D),
        "scene_mask": (2, 11),
    }
    for key, shape in shapes.items():
        assert out[key].shape == shape, key
        assert torch.isfinite(out[key].float()).all(), key
    pts, box = out["map_points"], out["agent_box"]
    assert pts[..., 0].abs().max() <= 30 and pts[..., 1].abs().max() <= 15
    assert box[..., 0].abs().max() <= 30 and box[..., 1].abs().max() <= 15
    assert (box[..., 2:4] > 0).all()
    assert box[..., 4].abs().max() <= math.pi
    torch.testing.assert_close(out["scene_tokens"], torch.cat([out["map_tokens"], out["agent_tokens"]], 1))
    assert out["scene_mask"].all()


def test_motion_modes_are_absolute_from_the_agent_centre():
    dec = AgentDecoder(dim=D, num_queries=4)
    scene = BEVRasterEncoder(dim=D)(fake_batch(B=1))
    scene.update(MapDecoder(dim=D, num_queries=3)(scene))
    out = dec(scene)
    modes, centre = out["motion_modes"], out["agent_box"][..., :2]
    # Recompute the offsets from E_A and check modes = centre + cumsum(offsets).
    feat = out["agent_tokens"].unsqueeze(2) + dec.mode_embed.weight
    offsets = dec.traj_head(feat).unflatten(-1, (6, 2))
    torch.testing.assert_close(modes, centre[:, :, None, None] + offsets.cumsum(3))


def test_every_parameter_gets_a_gradient():
    model = small_model()
    out = model(fake_batch(B=2))
    keys = [
        "map_logits",
        "map_points",
        "agent_logits",
        "agent_box",
        "agent_vel",
        "motion_modes",
        "motion_scores",
    ]
    sum(out[k].sum() for k in keys).backward()
    missing = [n for n, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert not missing, missing


def test_planner_is_called_with_scene_and_batch():
    calls = {}

    def planner(scene, batch):
        calls["scene"], calls["batch"] = scene, batch
        return {"plan": scene["scene_tokens"].mean(1)[:, :12].reshape(-1, 6, 2)}

    model = small_model(planner=planner)
    batch = fake_batch(B=2)
    out = model(batch)
    assert out["plan"].shape == (2, 6, 2)
    assert calls["batch"] is batch
    assert {"scene_tokens", "scene_mask", "map_points", "agent_box"} <= set(calls["scene"])
    calls.clear()
    assert "plan" not in model(batch, run_planner=False) and not calls


def test_bad_configs_raise():
    with pytest.raises(ValueError, match="points_per_query"):
        MapDecoder(points_per_query=3)
    with pytest.raises(ValueError, match="widths"):
        NTTModel(BEVRasterEncoder(dim=32), MapDecoder(dim=64), AgentDecoder(dim=64))
    with pytest.raises(ValueError, match="'planner': 64"):  # checked when built, not at the first forward
        NTTModel(BEVRasterEncoder(dim=32), MapDecoder(dim=32), AgentDecoder(dim=32), NoTargetPlanner(dim=64))
    with pytest.raises(ValueError, match="model.dim=64"):
        NTTModel(BEVRasterEncoder(dim=32), MapDecoder(dim=32), AgentDecoder(dim=32), dim=64)
    with pytest.raises(ValueError):
        MapDecoder(dim=64)(BEVRasterEncoder(dim=32)(fake_batch(B=1)))
