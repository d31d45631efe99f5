"""The LightningDataModule: builds missing caches, opens the splits, serves reproducible loaders."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, Sampler

from ntt.data.dataset import ShardDataset, collate_samples, raster_to_float
from ntt.data.splits import SPLITS, check_split, dataset_dir, plain_config, split_plan
from ntt.data.storage import DEFAULT_SHARD_SIZE, ensure_split

STAGE_SPLITS = {"fit": ("train", "val"), "validate": ("val",), "test": ("test",), "predict": ("test",)}


class EpochShuffleSampler(Sampler[int]):
    """A shuffle whose order is a function of (seed, epoch) only.

    Lightning calls :meth:`set_epoch` before every training epoch, so epoch ``e`` sees the same
    order in an uninterrupted run and in one resumed from a checkpoint (a generator-driven
    ``shuffle=True`` would replay epoch 0's order after a resume).
    """

    def __init__(self, num_samples: int, seed: int):
        self.num_samples, self.seed, self.epoch = num_samples, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __iter__(self):
        gen = torch.Generator().manual_seed(self.seed * 1_000_003 + self.epoch)
        return iter(torch.randperm(self.num_samples, generator=gen).tolist())

    def __len__(self) -> int:
        return self.num_samples


def seed_worker(worker_id: int) -> None:
    """DataLoader ``worker_init_fn``: seed numpy from the worker's torch seed (itself derived from
    the loader's generator), so that any numpy randomness in a worker is reproducible."""
    np.random.seed(torch.initial_seed() % 2**32)


class NTTDataModule(pl.LightningDataModule):
    """The splits of one data config (``conf/data/*.yaml``) as DataLoaders of collated batches.

    The data-set keys (source, counts, styles, traffic, sample ...; see :mod:`ntt.data.splits`)
    come as the mapping ``data`` or, as Hydra's ``instantiate`` passes the flat ``conf/data``
    group, as keyword arguments; the loader knobs are named:

    data_dir            the cache folder holding ``train/ val/ test/``; default
                        :func:`ntt.data.splits.dataset_dir` (``<cache_root>/<name>-<hash8>``)
    batch_size          samples per batch
    num_workers         DataLoader worker processes (0: load in the main process)
    pin_memory          pin batches in page-locked memory (for a GPU)
    persistent_workers  keep workers alive between epochs (only with num_workers > 0)
    seed                seeds the training shuffle (the same seed: the same batch order)
    verify              check every shard's sha256 against the manifest in ``setup``

    Batches leave the loaders with ``raster`` still uint8; Lightning's
    :meth:`on_after_batch_transfer` makes it float32 in [0, 1] on the device. Outside a Trainer,
    call :func:`ntt.data.dataset.raster_to_float` on each batch.
    """

    def __init__(
        self,
        data: Mapping | None = None,
        *,
        data_dir: str | Path | None = None,
        batch_size: int = 32,
        num_workers: int = 2,
        pin_memory: bool = False,
        persistent_workers: bool = False,
        seed: int = 0,
        verify: bool = True,
        **data_keys: object,
    ):
        super().__init__()
        if batch_size < 1 or num_workers < 0:
            raise ValueError(f"need batch_size >= 1 and num_workers >= 0, got {batch_size}, {num_workers}")
        self.cfg = plain_config({**(data or {}), **data_keys})
        self.data_dir = Path(data_dir) if data_dir is not None else dataset_dir(self.cfg)
        self.batch_size, self.num_workers, self.seed, self.verify = batch_size, num_workers, seed, verify
        self.pin_memory, self.persistent_workers = pin_memory, persistent_workers and num_workers > 0
        self.datasets: dict[str, ShardDataset] = {}

    def split_dir(self, split: str) -> Path:
        return self.data_dir / split

    def prepare_data(self) -> None:
        """Build every split whose cache is missing or from another config (see ensure_split)."""
        for split in SPLITS:
            ensure_split(
                split_plan(self.cfg, split),
                self.split_dir(split),
                workers=self.cfg.get("workers"),
                shard_size=self.cfg.get("shard_size") or DEFAULT_SHARD_SIZE,
            )

    def setup(self, stage: str | None = None) -> None:
        for split in STAGE_SPLITS.get(stage, SPLITS) if stage else SPLITS:
            self._open(split)

    def _open(self, split: str) -> None:
        """Open ``split``'s shards once."""
        if split not in self.datasets:
            self.datasets[split] = ShardDataset(self.split_dir(split), verify=self.verify)

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        if split not in self.datasets:
            raise RuntimeError(f"split {split!r} is not set up; call setup() first")
        if len(self.datasets[split]) == 0:
            where = self.split_dir(split)
            raise ValueError(
                f"split {split!r} at {where} is empty: the data config lists no scenarios for it"
            )
        dataset = self.datasets[split]
        return DataLoader(
            dataset,
            batch_size=self.batch_size,
            sampler=EpochShuffleSampler(len(dataset), self.seed) if shuffle else None,
            num_workers=self.num_workers,
            collate_fn=_collate_uint8_raster,
            pin_memory=self.pin_memory,
            persistent_workers=self.persistent_workers,
            worker_init_fn=seed_worker,
            generator=torch.Generator().manual_seed(self.seed),
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)

    def predict_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)

    def eval_dataloader(self, split: str) -> DataLoader:
        """Any split in its stored order, set up on demand (evaluation: the train split too, to tell
        a model that underfits from one that does not generalise)."""
        check_split(split)
        self._open(split)
        return self._loader(split, shuffle=False)

    def on_after_batch_transfer(self, batch: dict, dataloader_idx: int) -> dict:
        """The loaders ship the raster as uint8 (4x less to move between processes and to the
        device); here, on the device, it becomes float32 in [0, 1] as the batch contract says."""
        return raster_to_float(batch)


def _collate_uint8_raster(samples: list[dict]) -> dict:
    return collate_samples(samples, float_raster=False)
