"""The shard file format: many Samples in one uncompressed ``.npz``.

A shard holds N samples. A fixed-shape key (``raster``, ``ego_future`` ...) is stored stacked,
shape ``(N, ...)``. The ragged keys of a group (``map_*``: M elements, ``agent_*``: A agents,
``exit_nav``: X exits, ``exit_lane*``: K exit lanes; see :data:`RAGGED_GROUPS`) are concatenated
along their first axis, shape ``(sum M, ...)``, with an offsets array ``_offsets_<group>`` of
shape ``(N + 1,)`` int64: sample ``i`` owns rows ``offsets[i]:offsets[i + 1]``.

The archive is written uncompressed (``np.savez``) so that :func:`open_shard` can map every
member straight from the file (``mmap``, read-only): opening a shard costs no copy, and the OS
page cache is shared by every process (DataLoader workers) that reads it.
"""

from __future__ import annotations

import mmap
import os
import struct
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ntt.data.errors import CacheError

# Ragged keys by group: every key of a group has the same first dimension within a sample.
RAGGED_GROUPS: dict[str, tuple[str, ...]] = {
    "map": ("map_points", "map_class"),
    "agent": ("agent_box", "agent_vel", "agent_class", "agent_future", "agent_future_mask"),
    "exit": ("exit_nav",),
    "exit_lane": ("exit_lanes", "exit_lane_exit"),
}
RAGGED_KEYS: dict[str, str] = {k: g for g, keys in RAGGED_GROUPS.items() for k in keys}
_LOCAL_HEADER = 30  # size of a zip local file header before its name and extra field


def offsets_key(group: str) -> str:
    return f"_offsets_{group}"


def pack_samples(samples: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Samples -> the shard's arrays (stacked fixed keys, concatenated ragged keys + offsets)."""
    if not samples:
        raise ValueError("pack_samples needs at least one sample")
    keys = sorted(samples[0])
    for i, s in enumerate(samples):
        if sorted(s) != keys:
            raise ValueError(f"sample {i} has keys {sorted(s)}, sample 0 has {keys}")
    out: dict[str, np.ndarray] = {}
    groups = {RAGGED_KEYS[k] for k in keys if k in RAGGED_KEYS}
    for group in groups:
        present = [k for k in RAGGED_GROUPS[group] if k in keys]
        counts = []
        for i, s in enumerate(samples):
            lengths = {k: np.shape(s[k])[0] for k in present}
            if len(set(lengths.values())) != 1:
                raise ValueError(f"sample {i}: ragged {group} keys disagree on their length: {lengths}")
            counts.append(lengths[present[0]])
        out[offsets_key(group)] = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        for k in present:
            out[k] = np.ascontiguousarray(np.concatenate([np.asarray(s[k]) for s in samples], axis=0))
    for k in keys:
        if k not in RAGGED_KEYS:
            try:
                out[k] = np.ascontiguousarray(np.stack([np.asarray(s[k]) for s in samples]))
            except ValueError as e:
                raise ValueError(f"key {k!r} has different shapes across samples: {e}") from e
    return out


def write_shard(path: Path, samples: Sequence[dict[str, np.ndarray]]) -> None:
    """Write samples as one uncompressed ``.npz`` shard at ``path``. Written aside and renamed,
    so that a process mapping an older file at ``path`` keeps reading that file intact."""
    tmp = Path(f"{path}.partial")
    with open(tmp, "wb") as fh:
        np.savez(fh, **pack_samples(samples))
    os.replace(tmp, path)


def key_schema(arrays: dict[str, np.ndarray]) -> dict[str, list]:
    """``{key: [dtype, per-sample trailing shape]}`` of a shard's sample keys (the manifest's)."""
    return {k: [a.dtype.str, list(a.shape[1:])] for k, a in sorted(arrays.items()) if not k.startswith("_")}


def num_rows(arrays: dict[str, np.ndarray]) -> int:
    """Number of samples in a shard's arrays."""
    for k, a in arrays.items():
        if k.startswith("_offsets_"):
            return len(a) - 1
        if k not in RAGGED_KEYS:
            return len(a)
    raise ValueError("no array tells the number of samples")


def open_shard(path: Path, schema: dict[str, list] | None = None) -> dict[str, np.ndarray]:
    """Map a shard's arrays read-only from the file (no copy). Checks that every key of
    ``schema`` (the manifest's) is present with its dtype and trailing shape, and that the
    offsets fit the ragged arrays. Raises :class:`CacheError` naming the file otherwise."""
    name = str(path)
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
        with open(path, "rb") as fh:
            buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    except (OSError, zipfile.BadZipFile, ValueError) as e:
        raise CacheError(f"unreadable shard: {e}", file=name) from e
    arrays = {}
    for info in infos:
        if info.compress_type != zipfile.ZIP_STORED or not info.filename.endswith(".npy"):
            raise CacheError(f"member {info.filename} is not an uncompressed .npy", file=name)
        arrays[info.filename[:-4]] = _map_member(buf, info, name)
    _check(arrays, schema, name)
    return arrays


def _map_member(buf: mmap.mmap, info: zipfile.ZipInfo, name: str) -> np.ndarray:
    start = info.header_offset
    header = buf[start : start + _LOCAL_HEADER]
    if len(header) < _LOCAL_HEADER or header[:4] != b"PK\x03\x04":
        raise CacheError(f"member {info.filename}: bad zip local header", file=name)
    name_len, extra_len = struct.unpack("<HH", header[26:30])
    pos = start + _LOCAL_HEADER + name_len + extra_len
    try:
        npy = _BufferReader(buf, pos)
        version = np.lib.format.read_magic(npy)
        read_header = {
            (1, 0): np.lib.format.read_array_header_1_0,
            (2, 0): np.lib.format.read_array_header_2_0,
        }
        shape, fortran, dtype = read_header[version](npy)
    except (ValueError, KeyError) as e:
        raise CacheError(f"member {info.filename}: bad .npy header ({e})", file=name) from e
    count = int(np.prod(shape))
    if dtype.hasobject or fortran or npy.pos + count * dtype.itemsize > len(buf):
        raise CacheError(f"member {info.filename}: truncated or not a plain C array", file=name)
    return np.frombuffer(buf, dtype=dtype, count=count, offset=npy.pos).reshape(shape)


class _BufferReader:
    """The minimal file interface numpy's .npy header readers need, over a buffer."""

    def __init__(self, buf: mmap.mmap, pos: int):
        self.buf, self.pos = buf, pos

    def read(self, n: int) -> bytes:
        out = self.buf[self.pos : self.pos + n]
        self.pos += len(out)
        return out


def _check(arrays: dict[str, np.ndarray], schema: dict[str, list] | None, name: str) -> None:
    for key, (dtype, shape) in (schema or {}).items():
        if key not in arrays:
            raise CacheError(f"missing key {key!r}", file=name)
        a = arrays[key]
        if a.dtype.str != dtype or list(a.shape[1:]) != list(shape):
            raise CacheError(
                f"key {key!r} is {a.dtype.str} {a.shape}, manifest says {dtype} {shape}", file=name
            )
    n = num_rows(arrays)
    for group, keys in RAGGED_GROUPS.items():
        off = arrays.get(offsets_key(group))
        present = [k for k in keys if k in arrays]
        if not present:
            continue
        if off is None or len(off) != n + 1 or off[0] != 0 or np.any(np.diff(off) < 0):
            raise CacheError(f"bad or missing offsets for the {group} keys", file=name)
        for k in present:
            if len(arrays[k]) != off[-1]:
                raise CacheError(f"key {k!r} has {len(arrays[k])} rows, offsets say {off[-1]}", file=name)
    for k, a in arrays.items():
        if k not in RAGGED_KEYS and not k.startswith("_") and len(a) != n:
            raise CacheError(f"key {k!r} has {len(a)} rows, expected {n}", file=name)
