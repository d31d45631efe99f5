"""A torch Dataset over a split's shards, and the collate that pads ragged samples into a batch."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset, get_worker_info

from ntt.data.errors import CacheError
from ntt.data.shards import RAGGED_GROUPS, RAGGED_KEYS, num_rows, offsets_key, open_shard
from ntt.data.storage import read_manifest, verify_split

# batch key of each ragged group's mask
MASK_KEYS = {"map": "map_mask", "agent": "agent_mask", "exit": "exit_mask", "exit_lane": "exit_lane_mask"}


class ShardDataset(Dataset):
    """The Samples of one split folder (see :mod:`ntt.data.storage`), indexed by (shard, row).

    ``verify`` checks every shard's size and sha256 against the manifest once, here. Each
    process maps a shard the first time it reads from it and keeps it mapped (read-only memory
    maps: DataLoader workers share the OS page cache instead of holding copies). Items are
    Sample dicts of numpy arrays, read-only views into the shard (copy before writing).
    """

    def __init__(self, split_dir: str | Path, verify: bool = True):
        self.split_dir = Path(split_dir)
        self.manifest = read_manifest(self.split_dir)
        if verify:
            verify_split(self.split_dir, self.manifest)
        self._starts = np.cumsum([0] + [s["samples"] for s in self.manifest["shards"]])
        self._open: dict[int, dict[str, np.ndarray]] = {}

    def __len__(self) -> int:
        return int(self._starts[-1])

    def locate(self, index: int) -> tuple[int, int]:
        """(shard number, row in the shard) of sample ``index``."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"sample {index} out of range for {len(self)} samples in {self.split_dir}")
        index %= len(self)
        shard = int(np.searchsorted(self._starts, index, side="right")) - 1
        return shard, index - int(self._starts[shard])

    def shard(self, number: int) -> dict[str, np.ndarray]:
        """The mapped arrays of shard ``number`` (opened once per process)."""
        if number not in self._open:
            entry = self.manifest["shards"][number]
            path = self.split_dir / entry["file"]
            arrays = open_shard(path, self.manifest["keys"])
            rows = num_rows(arrays)
            if rows != entry["samples"]:
                raise CacheError(
                    f"shard holds {rows} samples, manifest says {entry['samples']}", file=str(path)
                )
            self._open[number] = arrays
        return self._open[number]

    def __getitem__(self, index: int) -> dict[str, np.ndarray]:
        shard, row = self.locate(index)
        arrays = self.shard(shard)
        sample = {}
        for key, a in arrays.items():
            if key.startswith("_"):
                continue
            group = RAGGED_KEYS.get(key)
            if group is None:
                sample[key] = a[row, ...]
            else:
                off = arrays[offsets_key(group)]
                sample[key] = a[off[row] : off[row + 1]]
        return sample

    def __getstate__(self) -> dict:
        # Workers started by pickling (spawn) map the shards themselves.
        return {**self.__dict__, "_open": {}}


def collate_samples(
    samples: Sequence[dict[str, np.ndarray]], float_raster: bool = True
) -> dict[str, torch.Tensor]:
    """Sample dicts -> a batch of torch tensors with a leading batch dim B.

    Ragged keys are zero-padded to the batch's largest count (at least 1, so that no dim is
    empty) and get a mask: ``map_mask`` (B, M), ``agent_mask`` (B, A), ``exit_mask`` (B, X) and
    ``exit_lane_mask`` (B, K) bool, True = real.
    ``raster`` becomes float32 in [0, 1] (:func:`raster_to_float`); with ``float_raster=False``
    it stays uint8 (0 / 255) for the caller to convert after the batch crossed a process or
    device boundary, 4x smaller (what :class:`~ntt.data.datamodule.NTTDataModule` does).

    Every tensor of the batch is a view into ONE buffer, allocated in shared memory inside a
    DataLoader worker: the batch then crosses to the main process as one shared-memory block
    instead of one per key (measured: ~0.5 ms per tensor, the loader's bottleneck otherwise).
    """
    if not samples:
        raise ValueError("collate_samples needs at least one sample")
    keys = list(samples[0])
    counts = {
        group: np.array([len(s[present[0]]) for s in samples])
        for group, group_keys in RAGGED_GROUPS.items()
        if (present := [k for k in group_keys if k in samples[0]])
    }
    specs = {}  # key -> (shape, numpy dtype)
    for key in keys:
        first = samples[0][key]
        group = RAGGED_KEYS.get(key)
        lead = (len(samples), max(int(counts[group].max()), 1)) if group else (len(samples),)
        specs[key] = (lead + first.shape[1 if group else 0 :], first.dtype)
    for group, n in counts.items():
        specs[MASK_KEYS[group]] = ((len(samples), max(int(n.max()), 1)), np.dtype(bool))
    batch = _views(specs)
    for key in keys:
        group = RAGGED_KEYS.get(key)
        out = batch[key].numpy()
        if group is None:
            np.stack([s[key] for s in samples], out=out)
        else:
            out.fill(0)
            for i, s in enumerate(samples):
                out[i, : counts[group][i]] = s[key]
    for group, n in counts.items():
        np.less(
            np.arange(specs[MASK_KEYS[group]][0][1])[None, :], n[:, None], out=batch[MASK_KEYS[group]].numpy()
        )
    return raster_to_float(batch) if float_raster else batch


def raster_to_float(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Convert a batch's uint8 ``raster`` (0..255) to float32 in [0, 1], in place of the key."""
    if "raster" in batch and batch["raster"].dtype == torch.uint8:
        batch["raster"] = batch["raster"].to(torch.float32).mul_(1.0 / 255.0)  # 8x faster than div_ here
    return batch


def _views(specs: dict[str, tuple[tuple[int, ...], np.dtype]]) -> dict[str, torch.Tensor]:
    """Uninitialised tensors of the given shapes / dtypes, all views into one (shared) buffer."""
    offsets, total = {}, 0
    for key, (shape, dtype) in specs.items():
        total = -(-total // 8) * 8  # 8-byte alignment for every dtype
        offsets[key] = total
        total += int(np.prod(shape)) * dtype.itemsize
    if get_worker_info() is not None:
        buf = torch.empty(0, dtype=torch.uint8).set_(torch.UntypedStorage._new_shared(total))
    else:
        buf = torch.empty(total, dtype=torch.uint8)
    out = {}
    for key, (shape, dtype) in specs.items():
        nbytes = int(np.prod(shape)) * dtype.itemsize
        view = buf[offsets[key] : offsets[key] + nbytes]
        tdtype = torch.from_numpy(np.empty(0, dtype)).dtype
        out[key] = view.view(tdtype).view(shape) if nbytes else torch.empty(shape, dtype=tdtype)
    return out
