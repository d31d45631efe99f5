"""The DETR-style sanity check of stage 1: a small perception model trained on a few samples must
fit them (map AP and detection AP on those same samples far above what an untrained model, or one
that cannot see its input, reaches). Runs scripts/overfit_perception.py's loop on the tests' tiny
procedural data set, one thread."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "overfit_perception.py"
SAMPLES, STEPS = 4, 200  # one sample of each scenario of the tiny data set (2 train, 1 val, 1 test)
# a smaller model than the default, with 64 agent queries (the default 32 are fewer than the GT
# agents of some samples: roadworks, parked bicycles and pedestrians beside the ego)
SMALL = [
    "model.dim=32",
    "model.agent_decoder.num_queries=64",
    "model.encoder.widths=[16,32,32]",
    "model.map_decoder.num_layers=1",
    "model.map_decoder.ffn_dim=64",
    "model.agent_decoder.num_layers=1",
    "model.agent_decoder.ffn_dim=64",
    "optim.lr=3e-3",
    "optim.warmup_steps=20",
]
# AP floors on the training samples after STEPS steps, two-stage (proposal) decoders (measured:
# map 0.65, det 0.56 trained; 0.01, 0.02 with an all-zero raster; 0.00 untrained)
MAP_FLOOR, DET_FLOOR = 0.4, 0.35


def _harness():
    spec = importlib.util.spec_from_file_location("overfit_perception", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def setup(data_root):
    harness = _harness()
    cfg = harness.compose_config(data_root, 2, SMALL)
    batch = harness.fixed_batch(cfg, SAMPLES, ("train", "val", "test"))
    assert int(batch["map_mask"].sum(1).max()) <= cfg.model.map_decoder.num_queries
    assert int(batch["agent_mask"].sum(1).max()) <= cfg.model.agent_decoder.num_queries
    return harness, cfg, batch


def _fit(setup, batch=None, **kwargs) -> list[dict[str, float]]:
    harness, cfg, own = setup
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return harness.overfit(
            cfg, own if batch is None else batch, STEPS, STEPS, log=lambda row: None, **kwargs
        )
    finally:
        torch.set_num_threads(threads)


def test_gt_as_predictions_scores_ap_one(setup):
    harness, _, batch = setup
    ap = harness.oracle_ap(batch)
    assert ap["map_map"] == pytest.approx(1.0) and ap["det_map"] == pytest.approx(1.0)


def test_perception_overfits_a_few_samples(setup):
    start, end = _fit(setup)
    assert start["map_map"] < 0.05 and start["det_map"] < 0.05, start  # untrained
    assert end["map_map"] > MAP_FLOOR and end["det_map"] > DET_FLOOR, end


def test_input_blind_model_cannot_reach_the_floor(setup):
    _, _, batch = setup
    blind = {**batch, "raster": torch.zeros_like(batch["raster"])}
    end = _fit(setup, blind)[-1]
    assert end["map_map"] < MAP_FLOOR and end["det_map"] < DET_FLOOR, end
