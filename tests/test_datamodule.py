"""Collate padding / masks on hand-made samples; the DataModule's loaders and reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from fake_storage import fake_exits, fake_plan, fake_sample

from ntt.data.datamodule import NTTDataModule
from ntt.data.dataset import ShardDataset, collate_samples, raster_to_float
from ntt.data.storage import build_split


def hand_samples() -> list[dict]:
    rng = np.random.default_rng(0)
    counts = [(2, 1), (0, 3), (3, 0)]  # (M map elements, A agents) per sample
    samples = [fake_sample(rng, m, a, (i, 7)) for i, (m, a) in enumerate(counts)]
    samples[0]["raster"][:] = 0
    samples[0]["raster"][0, 0, :3] = [0, 128, 255]
    return samples


def test_collate_pads_ragged_keys_and_masks_the_padding():
    samples = hand_samples()
    batch = collate_samples(samples)
    assert batch["map_points"].shape == (3, 3, 20, 2) and batch["map_class"].shape == (3, 3)
    assert batch["agent_box"].shape == (3, 3, 5) and batch["agent_future"].shape == (3, 3, 6, 3)
    assert batch["agent_future_mask"].shape == (3, 3, 6) and batch["agent_future_mask"].dtype == torch.bool
    assert batch["map_mask"].tolist() == [[True, True, False], [False, False, False], [True, True, True]]
    assert batch["agent_mask"].tolist() == [[True, False, False], [True, True, True], [False, False, False]]
    for i, s in enumerate(samples):
        m, a = len(s["map_class"]), len(s["agent_class"])
        np.testing.assert_array_equal(batch["map_points"][i, :m].numpy(), s["map_points"])
        np.testing.assert_array_equal(batch["agent_future"][i, :a].numpy(), s["agent_future"])
        assert not batch["map_points"][i, m:].any() and not batch["agent_box"][i, a:].any()  # zero padding
        np.testing.assert_array_equal(batch["ego_future"][i].numpy(), s["ego_future"])
    assert batch["command"].shape == (3,) and batch["command"].dtype == torch.int64
    assert batch["turning"].dtype == torch.bool and batch["meta"].tolist() == [[0, 7], [1, 7], [2, 7]]


def test_collate_pads_the_exits_of_decision_samples():
    rng = np.random.default_rng(2)
    samples = [fake_sample(rng, 1, 1) for _ in range(3)]
    for s, x in zip(samples, (0, 3, 2), strict=True):
        s.update(fake_exits(rng, x))
    batch = collate_samples(samples)
    assert batch["exit_nav"].shape == (3, 3, 11, 2) and batch["exit_lanes"].shape == (3, 3, 20, 2)
    assert batch["exit_mask"].tolist() == [[False] * 3, [True] * 3, [True, True, False]]
    assert torch.equal(batch["exit_lane_mask"], batch["exit_mask"])
    assert batch["decision"].tolist() == [False, True, True]
    assert batch["exit_lane_exit"].tolist() == [[0, 0, 0], [0, 1, 2], [0, 1, 0]]
    np.testing.assert_array_equal(batch["exit_nav"][2, :2].numpy(), samples[2]["exit_nav"])
    none = collate_samples([fake_sample(rng, 1, 1) | fake_exits(rng, 0)])
    assert none["exit_nav"].shape == (1, 1, 11, 2) and not none["exit_mask"].any()


def test_collate_raster_float_in_unit_range_or_uint8():
    samples = hand_samples()
    raster = collate_samples(samples)["raster"]
    assert raster.dtype == torch.float32 and raster.shape == (3, 8, 120, 60)
    assert raster[0, 0, 0, 0] == 0.0 and raster[0, 0, 0, 2] == 1.0  # exactly
    assert raster[0, 0, 0, 1].item() == pytest.approx(128 / 255, rel=1e-6)
    assert raster.min() >= 0.0 and raster.max() <= 1.0
    raw = collate_samples(samples, float_raster=False)
    assert raw["raster"].dtype == torch.uint8
    assert torch.equal(raster_to_float(raw)["raster"], raster)


def test_collate_keeps_a_padded_slot_when_no_sample_has_any_agent():
    rng = np.random.default_rng(1)
    batch = collate_samples([fake_sample(rng, 1, 0), fake_sample(rng, 2, 0)])
    assert batch["agent_box"].shape == (2, 1, 5) and not batch["agent_mask"].any()


def test_collate_in_dataloader_workers_matches_in_process(tmp_path):
    build_split(fake_plan(6), tmp_path / "train", workers=1, progress=False)
    ds = ShardDataset(tmp_path / "train")
    loaders = [
        torch.utils.data.DataLoader(ds, batch_size=4, num_workers=n, collate_fn=collate_samples)
        for n in (0, 2)
    ]
    for b0, b2 in zip(*loaders, strict=True):
        assert b0.keys() == b2.keys()
        for k in b0:
            assert torch.equal(b0[k], b2[k]), k


@pytest.fixture
def module_dir(tmp_path):
    for split, n in (("train", 6), ("val", 2), ("test", 3)):
        build_split(fake_plan(n, seed0=100 * len(split)), tmp_path / split, workers=1, progress=False)
    return tmp_path


def _order(dm: NTTDataModule) -> list[list[int]]:
    return [b["meta"].tolist() for b in dm.train_dataloader()]


def test_datamodule_loaders_are_reproducible(module_dir):
    dms = [NTTDataModule({}, data_dir=module_dir, batch_size=3, num_workers=n, seed=5) for n in (0, 2, 0)]
    for dm in dms:
        dm.setup("fit")
    assert _order(dms[0]) == _order(dms[1]) == _order(dms[2])
    other = NTTDataModule({}, data_dir=module_dir, batch_size=3, num_workers=0, seed=6)
    other.setup("fit")
    assert _order(other) != _order(dms[0])  # the seed, not luck, fixes the order
    val = [b["meta"][:, 0].tolist() for b in dms[0].val_dataloader()]
    assert sorted(sum(val, [])) == sum(val, [])  # val is not shuffled
    batch = dms[0].on_after_batch_transfer(next(iter(dms[0].val_dataloader())), 0)
    assert batch["raster"].dtype == torch.float32


def test_datamodule_setup_opens_only_the_stage_splits(module_dir):
    dm = NTTDataModule({}, data_dir=module_dir, num_workers=0)
    dm.setup("test")
    assert set(dm.datasets) == {"test"}
    with pytest.raises(RuntimeError, match="not set up"):
        dm.train_dataloader()
    assert len(dm.datasets["test"]) == sum(1 + s % 3 for s in range(400, 403))


def test_datamodule_from_the_yaml_prepares_and_serves_real_batches(tmp_path):
    """conf/data/procedural.yaml instantiated as ntt-train does; the real pipeline, 1 scenario per split."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from ntt.paths import REPO_ROOT

    cfg = OmegaConf.load(REPO_ROOT / "conf" / "data" / "procedural.yaml")
    cfg.merge_with({"cache_root": str(tmp_path), "seed": 0, "workers": 1, "num_workers": 0, "batch_size": 4})
    cfg.merge_with({"num_train": 1, "num_val": 1, "num_test": 1})
    dm = instantiate(cfg)
    assert isinstance(dm, NTTDataModule) and dm.data_dir.parent == tmp_path
    dm.prepare_data()
    dm.setup("fit")
    batch = dm.on_after_batch_transfer(next(iter(dm.train_dataloader())), 0)
    B = 4
    assert batch["raster"].shape == (B, 8, 120, 60) and batch["raster"].dtype == torch.float32
    assert batch["map_points"].shape[0::2] == (B, 20) and batch["map_mask"].shape == batch["map_class"].shape
    assert batch["agent_box"].shape[-1] == 5 and batch["agent_mask"].shape == batch["agent_class"].shape
    assert batch["nav_path"].shape == (B, 11, 2) and batch["ego_future"].shape == (B, 6, 3)
    assert batch["map_mask"].any() and (batch["map_points"][~batch["map_mask"]] == 0).all()


def test_datamodule_refuses_an_empty_split(tmp_path):
    plan = fake_plan(0)
    build_split(plan, tmp_path / "test", workers=1, progress=False)
    dm = NTTDataModule({}, data_dir=tmp_path, num_workers=0)
    dm.setup("test")
    with pytest.raises(ValueError, match="'test' .* is empty"):
        dm.test_dataloader()


def test_epoch_shuffle_sampler_order_depends_only_on_seed_and_epoch():
    from ntt.data.datamodule import EpochShuffleSampler

    running = EpochShuffleSampler(50, seed=3)
    orders = []
    for epoch in range(3):
        running.set_epoch(epoch)
        orders.append(list(running))
    resumed = EpochShuffleSampler(50, seed=3)
    resumed.set_epoch(2)  # a run resumed at epoch 2 sees the uninterrupted run's epoch-2 order
    assert list(resumed) == orders[2]
    assert orders[0] != orders[1] != orders[2]
    assert sorted(orders[1]) == list(range(50))
    other = EpochShuffleSampler(50, seed=4)
    assert list(other) != orders[0]
