"""The split cache: shards + ``manifest.json``, built in parallel, reused only when intact.

A split folder holds ``shard_00000.npz`` ... (:mod:`ntt.data.shards`; each shard holds whole
scenarios) and ``manifest.json``::

    format, ntt_version, created (UTC, ISO), split, source,
    config (the split's identity, JSON) and config_hash (its sha256),
    num_scenarios, num_samples, keys ({key: [dtype, trailing shape]}),
    shards: [{file, scenarios, samples, size, sha256}],
    skipped: [{file, scene, reason}]   (only under skip_bad)
    fallbacks: {name: [{file, scene, value}]}   (the scenarios each validation fallback of
               ntt.scenario.validate changed: route_extended_m = a route extended along the lane
               graph, agents_dropped_nonfinite, agent_steps_invalidated; each logged as a count)

:func:`ensure_split` reuses a cache whose config hash matches (logged "reusing cache ..."),
rebuilds a mismatched one (logged why), and raises :class:`~ntt.data.errors.CacheError` naming
the file where a shard or the manifest is missing, truncated, corrupted or edited (shards
without a manifest included); it never rebuilds over damage silently (delete the folder, or
pass ``rebuild=True``: ``ntt-data rebuild=true``; logged "rebuilding cache ...: rebuild
requested").

A scenario that fails (DataError) stops the build with the error naming its file and scene;
with ``skip_bad: true`` it is left out and recorded under ``skipped``. Other exceptions are bugs
and always propagate. A build writes into a temporary sibling folder ``<split>.tmp-<pid>``
(shards are written there as ``*.partial`` and renamed) and renames it at the end, so an
interrupted build leaves no half cache behind; the folder a killed build leaves (its process
gone) is removed, logged, by the next :func:`ensure_split` or :func:`build_split` of that
split. Nothing is written to the system temp folder.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import logging
import multiprocessing as mp
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

import ntt
from ntt.data.errors import CacheError
from ntt.data.shards import key_schema, pack_samples, write_shard
from ntt.data.splits import FALLBACKS, JobOutput, SplitPlan, config_hash
from ntt.scenario.errors import DataError
from ntt.scenario.sources import ScenarioJob

log = logging.getLogger(__name__)
MANIFEST = "manifest.json"
FORMAT = 1
DEFAULT_SHARD_SIZE = 1024


def default_workers() -> int:
    """CPUs this process may use (``os.sched_getaffinity`` where available)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def ensure_split(
    plan: SplitPlan,
    split_dir: Path,
    *,
    workers: int | None = None,
    shard_size: int = DEFAULT_SHARD_SIZE,
    rebuild: bool = False,
    progress: bool = True,
) -> dict:
    """Reuse the cache at ``split_dir`` if it was built from ``plan`` and is intact; build it
    if missing, mismatched or ``rebuild``. Returns the manifest."""
    split_dir = Path(split_dir)
    _remove_stale_tmp(split_dir)
    wanted = config_hash(plan.identity)
    orphans = [] if (split_dir / MANIFEST).exists() else _cache_files(split_dir)
    if rebuild:
        log.info("rebuilding cache %s: rebuild requested", split_dir)
    elif orphans:
        raise CacheError(
            f"no manifest beside {len(orphans)} shard files: a damaged cache; delete the folder "
            "or rebuild it (rebuild=True; ntt-data rebuild=true)",
            file=str(split_dir / MANIFEST),
        )
    if (split_dir / MANIFEST).exists() and not rebuild:
        manifest = read_manifest(split_dir)
        if manifest["config_hash"] == wanted:
            verify_split(split_dir, manifest)
            log.info(
                "reusing cache %s (%d scenarios, %d samples, config %s)",
                split_dir, manifest["num_scenarios"], manifest["num_samples"], wanted[:8],
            )  # fmt: skip
            return manifest
        log.info("rebuilding cache %s: %s", split_dir, _diff(manifest["config"], plan.identity))
    return build_split(plan, split_dir, workers=workers, shard_size=shard_size, progress=progress)


def build_split(
    plan: SplitPlan,
    split_dir: Path,
    *,
    workers: int | None = None,
    shard_size: int = DEFAULT_SHARD_SIZE,
    progress: bool = True,
) -> dict:
    """Make every scenario of ``plan`` (``workers`` processes; default: all CPUs) into shards
    of about ``shard_size`` samples at ``split_dir``, replacing what a previous build left."""
    if shard_size < 1:
        raise ValueError(f"shard_size must be >= 1, got {shard_size}")
    split_dir = Path(split_dir)
    _remove_stale_tmp(split_dir)
    tmp = split_dir.with_name(f"{split_dir.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        manifest = _write(plan, tmp, workers or default_workers(), shard_size, progress)
        _remove_cache(split_dir)
        tmp.rename(split_dir)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    log.info(
        "built %s: %d scenarios, %d samples", split_dir, manifest["num_scenarios"], manifest["num_samples"]
    )
    return manifest


def read_manifest(split_dir: Path) -> dict:
    """The manifest of a split folder, checked for completeness and self-consistency."""
    path = Path(split_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError as e:
        raise CacheError("no manifest: build the split first (ntt-data)", file=str(path)) from e
    except (OSError, ValueError) as e:
        raise CacheError(f"unreadable manifest: {e}", file=str(path)) from e
    need = ("format", "config", "config_hash", "num_scenarios", "num_samples", "keys", "shards")
    missing = [k for k in need if k not in manifest]
    if missing:
        raise CacheError(f"manifest lacks {missing}", file=str(path))
    if manifest["format"] != FORMAT:
        raise CacheError(f"manifest format {manifest['format']}, this code reads {FORMAT}", file=str(path))
    if config_hash(manifest["config"]) != manifest["config_hash"]:
        raise CacheError("manifest edited: its config does not match its config_hash", file=str(path))
    shards = manifest["shards"]
    for what, key in (("samples", "num_samples"), ("scenarios", "num_scenarios")):
        if sum(s[what] for s in shards) != manifest[key]:
            raise CacheError(f"manifest edited: shard {what} do not add up to {key}", file=str(path))
    return manifest


def verify_split(split_dir: Path, manifest: dict) -> None:
    """Check every shard's size and sha256 against the manifest (CacheError naming the shard)."""
    for shard in manifest["shards"]:
        path = Path(split_dir) / shard["file"]
        if not path.is_file():
            raise CacheError("shard listed in the manifest is missing", file=str(path))
        size = path.stat().st_size
        if size != shard["size"]:
            raise CacheError(
                f"shard is {size} bytes, manifest says {shard['size']} (truncated?)", file=str(path)
            )
        if file_sha256(path) != shard["sha256"]:
            raise CacheError("shard checksum mismatch (corrupted)", file=str(path))


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 22):
            h.update(chunk)
    return h.hexdigest()


def _write(plan: SplitPlan, out: Path, workers: int, shard_size: int, progress: bool) -> dict:
    shards, skipped, keys = [], [], None
    fallbacks: dict[str, list[dict]] = {name: [] for name in FALLBACKS}
    buffer: list[dict] = []
    scenarios = 0

    def flush() -> None:
        nonlocal buffer, scenarios, keys
        path = out / f"shard_{len(shards):05d}.npz"
        schema = key_schema(pack_samples(buffer[:1]))
        if keys is not None and schema != keys:
            raise ValueError(f"samples of {path.name} have keys/dtypes {schema}, earlier shards {keys}")
        write_shard(path, buffer)
        keys = schema
        shards.append({
            "file": path.name, "scenarios": scenarios, "samples": len(buffer),
            "size": path.stat().st_size, "sha256": file_sha256(path),
        })  # fmt: skip
        buffer, scenarios = [], 0

    for _job, output, error in _run_all(plan, workers, progress):
        if error is not None:
            if not plan.skip_bad:
                raise error
            log.warning("skipping %s", error)
            skipped.append({"file": error.file, "scene": error.scene, "reason": error.reason})
            continue
        samples = output.samples if isinstance(output, JobOutput) else output
        notes = output.notes if isinstance(output, JobOutput) else {}
        for name in FALLBACKS:
            if notes.get(name):
                fallbacks[name].append({"file": notes["file"], "scene": notes["scene"], "value": notes[name]})
        buffer.extend(samples)
        scenarios += 1
        if len(buffer) >= shard_size:
            flush()
    if buffer:
        flush()
    for name, hits in fallbacks.items():
        if hits:
            log.warning(
                "%s: %s in %d of %d scenarios (listed in the manifest's fallbacks)",
                plan.split, name, len(hits), len(plan.jobs),
            )  # fmt: skip
    manifest = {
        "format": FORMAT,
        "ntt_version": ntt.__version__,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "split": plan.split,
        "source": plan.identity.get("source"),
        "config": plan.identity,
        "config_hash": config_hash(plan.identity),
        "num_scenarios": sum(s["scenarios"] for s in shards),
        "num_samples": sum(s["samples"] for s in shards),
        "keys": keys or {},
        "shards": shards,
        "skipped": skipped,
        "fallbacks": fallbacks,
    }
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1))
    return manifest


def _run_all(
    plan: SplitPlan, workers: int, progress: bool
) -> Iterator[tuple[ScenarioJob, list | JobOutput, DataError | None]]:
    """(job, samples, error) in job order, from ``workers`` processes (in-process for 1)."""
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    args = [(plan.runner, plan.sample_cfg, job) for job in plan.jobs]
    with Progress(*columns, disable=not progress) as bar:
        task = bar.add_task(f"{plan.split}: scenarios", total=len(args))
        if workers <= 1 or len(args) <= 1:
            results = map(_run_job, args)
            for result in results:
                bar.advance(task)
                yield result
            return
        with mp.get_context("spawn").Pool(min(workers, len(args))) as pool:
            for result in pool.imap(_run_job, args, chunksize=1):
                bar.advance(task)
                yield result


def _run_job(arg: tuple) -> tuple[ScenarioJob, list | JobOutput, DataError | None]:
    runner, sample_cfg, job = arg
    try:
        return job, runner(job, sample_cfg), None
    except DataError as e:
        # DataError pickles by its message only: rebuild it with its file / scene on this side.
        return job, [], _PicklableDataError(e.reason, e.file or job.name, e.scene)


class _PicklableDataError(DataError):
    def __reduce__(self):
        return DataError, (self.reason, self.file, self.scene)


def _is_cache_file(name: str) -> bool:
    return name == MANIFEST or (name.startswith("shard_") and name.endswith((".npz", ".npz.partial")))


def _cache_files(split_dir: Path) -> list[Path]:
    """The shard files (``.npz`` and ``.npz.partial``) in ``split_dir``."""
    if not split_dir.is_dir():
        return []
    return [p for p in split_dir.iterdir() if p.name != MANIFEST and _is_cache_file(p.name)]


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def _remove_stale_tmp(split_dir: Path) -> None:
    """Remove the ``<split>.tmp-<pid>`` folders of builds whose process is gone (killed)."""
    if not split_dir.parent.is_dir():
        return
    for tmp in split_dir.parent.glob(f"{split_dir.name}.tmp-*"):
        pid = tmp.name.rsplit("-", 1)[1]
        if pid.isdigit() and int(pid) != os.getpid() and not _process_alive(int(pid)):
            log.warning("removing %s, left by an interrupted build (process %s is gone)", tmp, pid)
            shutil.rmtree(tmp, ignore_errors=True)


def _remove_cache(split_dir: Path) -> None:
    """Remove a previous cache at ``split_dir``; refuse if the folder holds anything else."""
    if not split_dir.exists():
        return
    ours = {p for p in split_dir.iterdir() if _is_cache_file(p.name)}
    others = [p.name for p in split_dir.iterdir() if p not in ours]
    if others:
        raise CacheError(
            f"not a cache folder (holds {others[:3]}); refusing to overwrite it", file=str(split_dir)
        )
    for p in ours:
        p.unlink()
    split_dir.rmdir()


def _diff(old: dict, new: dict) -> str:
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return "config changed in " + ", ".join(keys) if keys else "config hash changed"
