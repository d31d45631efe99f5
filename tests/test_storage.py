"""Shards, manifest and cache: round trip, reuse vs rebuild, every corruption, bad scenarios."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import subprocess
import sys
import tempfile

import numpy as np
import pytest
from fake_storage import assert_same, expected, fake_plan, fake_runner, fake_sample

from ntt.data.dataset import ShardDataset
from ntt.data.errors import CacheError
from ntt.data.shards import pack_samples, write_shard
from ntt.data.splits import JobOutput
from ntt.data.storage import MANIFEST, build_split, ensure_split, file_sha256, read_manifest
from ntt.scenario.errors import DataError
from ntt.scenario.sources import ScenarioJob


@pytest.fixture
def built(tmp_path):
    plan = fake_plan(8)
    build_split(plan, tmp_path / "train", workers=1, shard_size=4, progress=False)
    return plan, tmp_path / "train"


def test_round_trip_every_key_dtype_and_shape(built):
    plan, split_dir = built
    ds = ShardDataset(split_dir)
    want = expected(plan)
    assert len(ds) == len(want) == sum(1 + i % 3 for i in range(8))
    for i, w in enumerate(want):
        assert_same(ds[i], w)
    assert_same(ds[-1], want[-1])
    with pytest.raises(IndexError):
        ds[len(want)]


def test_manifest_counts_checksums_and_whole_scenarios(built):
    plan, split_dir = built
    m = read_manifest(split_dir)
    assert m["num_scenarios"] == 8 and m["num_samples"] == len(expected(plan))
    assert len(m["shards"]) > 1
    per_scenario = [1 + i % 3 for i in range(8)]
    done = 0
    for shard in m["shards"]:
        # a shard closes after the scenario that brings it to >= shard_size samples
        assert shard["samples"] == sum(per_scenario[done : done + shard["scenarios"]])
        done += shard["scenarios"]
        path = split_dir / shard["file"]
        assert shard["size"] == path.stat().st_size and shard["sha256"] == file_sha256(path)
    assert m["keys"]["raster"] == ["|u1", [8, 120, 60]] and m["keys"]["map_points"] == ["<f4", [20, 2]]
    assert m["skipped"] == [] and m["split"] == "train" and m["ntt_version"]


def test_parallel_build_equals_serial(tmp_path):
    plan = fake_plan(6)
    build_split(plan, tmp_path / "a", workers=1, shard_size=3, progress=False)
    build_split(plan, tmp_path / "b", workers=2, shard_size=3, progress=False)
    ma, mb = read_manifest(tmp_path / "a"), read_manifest(tmp_path / "b")
    assert [s["sha256"] for s in ma["shards"]] == [s["sha256"] for s in mb["shards"]]


def test_cache_reused_when_config_matches_rebuilt_when_not(built, caplog):
    plan, split_dir = built
    before = {p.name: p.stat().st_mtime_ns for p in split_dir.iterdir()}
    with caplog.at_level(logging.INFO, logger="ntt.data.storage"):
        ensure_split(plan, split_dir, workers=1, shard_size=4, progress=False)
    assert "reusing cache" in caplog.text
    assert {p.name: p.stat().st_mtime_ns for p in split_dir.iterdir()} == before
    caplog.clear()
    changed = fake_plan(5, tag="b")
    with caplog.at_level(logging.INFO, logger="ntt.data.storage"):
        m = ensure_split(changed, split_dir, workers=1, shard_size=4, progress=False)
    assert "rebuilding cache" in caplog.text and "fake, seeds" in caplog.text
    assert m["num_scenarios"] == 5 and len(ShardDataset(split_dir)) == len(expected(changed))


def _first_shard(split_dir):
    return split_dir / read_manifest(split_dir)["shards"][0]["file"]


def test_truncated_shard_raises_naming_it(built):
    plan, split_dir = built
    shard = _first_shard(split_dir)
    shard.write_bytes(shard.read_bytes()[:-100])
    for check in (lambda: ShardDataset(split_dir), lambda: ensure_split(plan, split_dir, progress=False)):
        with pytest.raises(CacheError, match="truncated") as err:
            check()
        assert err.value.file == str(shard)
    with pytest.raises(CacheError) as err:  # unverified: the zip itself is unreadable
        ShardDataset(split_dir, verify=False)[0]
    assert err.value.file == str(shard)


def test_flipped_byte_raises_checksum_mismatch(built):
    _, split_dir = built
    shard = _first_shard(split_dir)
    data = bytearray(shard.read_bytes())
    data[len(data) // 2] ^= 0xFF
    shard.write_bytes(bytes(data))
    with pytest.raises(CacheError, match="checksum") as err:
        ShardDataset(split_dir)
    assert err.value.file == str(shard)


def test_deleted_shard_raises(built):
    _, split_dir = built
    shard = _first_shard(split_dir)
    shard.unlink()
    with pytest.raises(CacheError, match="missing") as err:
        ShardDataset(split_dir)
    assert err.value.file == str(shard)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: m.update(num_samples=m["num_samples"] + 1), "do not add up"),
        (lambda m: m["config"].update(fake="z"), "config does not match"),
        (lambda m: m["shards"][0].update(size=m["shards"][0]["size"] + 1), "truncated"),
        (lambda m: m.pop("shards"), "lacks"),
    ],
)
def test_edited_manifest_raises(built, edit, match):
    plan, split_dir = built
    path = split_dir / MANIFEST
    manifest = json.loads(path.read_text())
    edit(manifest)
    path.write_text(json.dumps(manifest))
    with pytest.raises(CacheError, match=match):
        ensure_split(plan, split_dir, progress=False)


def test_unparseable_or_missing_manifest_raises(built):
    _, split_dir = built
    (split_dir / MANIFEST).write_text("{not json")
    with pytest.raises(CacheError, match="unreadable manifest"):
        ShardDataset(split_dir)
    (split_dir / MANIFEST).unlink()
    with pytest.raises(CacheError, match="no manifest"):
        ShardDataset(split_dir)


def test_shard_missing_a_key_raises(built):
    _, split_dir = built
    path = split_dir / MANIFEST
    manifest = json.loads(path.read_text())
    entry = manifest["shards"][0]
    ds = ShardDataset(split_dir)
    samples = [{k: np.array(v) for k, v in ds[i].items() if k != "nav_path"} for i in range(entry["samples"])]
    shard = split_dir / entry["file"]
    write_shard(shard, samples)
    entry.update(size=shard.stat().st_size, sha256=file_sha256(shard))  # checksums fixed up
    path.write_text(json.dumps(manifest))
    with pytest.raises(CacheError, match="missing key 'nav_path'") as err:
        ShardDataset(split_dir)[0]
    assert err.value.file == str(shard)


def test_bad_scenario_stops_the_build_naming_file_and_scene(tmp_path):
    plan = fake_plan(4, seed0=11)  # seeds 11..14, 13 is bad
    for workers in (1, 2):
        with pytest.raises(DataError, match=r"fake_13.pkl \[scene scene-13\]: lane 3") as err:
            build_split(plan, tmp_path / "train", workers=workers, progress=False)
        assert err.value.file == "fake_13.pkl" and err.value.scene == "scene-13"
        assert list(tmp_path.iterdir()) == []  # no half-built cache left behind


def test_skip_bad_records_the_scenario_in_the_manifest(tmp_path):
    plan = fake_plan(4, seed0=11, skip_bad=True)
    m = build_split(plan, tmp_path / "train", workers=2, progress=False)
    assert m["skipped"] == [
        {"file": "fake_13.pkl", "scene": "scene-13", "reason": "lane 3 has a single point"}
    ]
    assert m["num_scenarios"] == 3
    ds = ShardDataset(tmp_path / "train")
    want = expected(plan)
    assert len(ds) == len(want)
    for i, w in enumerate(want):
        assert_same(ds[i], w)


def test_refuses_to_overwrite_a_folder_that_is_not_a_cache(tmp_path):
    (tmp_path / "train").mkdir()
    (tmp_path / "train" / "notes.txt").write_text("mine")
    with pytest.raises(CacheError, match="refusing"):
        build_split(fake_plan(2), tmp_path / "train", workers=1, progress=False)
    assert (tmp_path / "train" / "notes.txt").read_text() == "mine"


def test_pack_rejects_inconsistent_samples():
    rng = np.random.default_rng(0)
    s = fake_sample(rng, 3, 2)
    with pytest.raises(ValueError, match="ragged map keys disagree"):
        pack_samples([{**s, "map_class": s["map_class"][:2]}])
    with pytest.raises(ValueError, match="keys"):
        pack_samples([s, {k: v for k, v in s.items() if k != "meta"}])
    with pytest.raises(ValueError, match="different shapes"):
        pack_samples([s, {**s, "nav_path": s["nav_path"][:5]}])


def test_deleted_manifest_over_a_damaged_split_raises_then_rebuilds_on_request(built, caplog):
    plan, split_dir = built
    (split_dir / MANIFEST).unlink()
    shard = split_dir / "shard_00000.npz"
    shard.write_bytes(shard.read_bytes()[:-100])
    with pytest.raises(CacheError, match="no manifest beside 3 shard files: a damaged cache") as err:
        ensure_split(plan, split_dir, workers=1, shard_size=4, progress=False)
    assert err.value.file == str(split_dir / MANIFEST)
    assert shard.is_file() and not (split_dir / MANIFEST).exists()  # nothing rebuilt over it
    with caplog.at_level(logging.INFO, logger="ntt.data.storage"):
        m = ensure_split(plan, split_dir, workers=1, shard_size=4, rebuild=True, progress=False)
    assert f"rebuilding cache {split_dir}: rebuild requested" in caplog.text
    assert m["num_samples"] == len(ShardDataset(split_dir)) == len(expected(plan))


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_killed_builds_leftovers_are_removed_by_the_next_run(built, caplog):
    plan, split_dir = built
    left = split_dir.with_name(f"{split_dir.name}.tmp-{_dead_pid()}")  # as a SIGKILL leaves it
    left.mkdir()
    (left / "shard_00000.npz.partial").write_bytes(b"half a shard")
    empty = split_dir.with_name(f"{split_dir.name}.tmp-{_dead_pid()}")
    empty.mkdir()
    with caplog.at_level(logging.INFO, logger="ntt.data.storage"):
        ensure_split(plan, split_dir, workers=1, shard_size=4, progress=False)  # reused, and cleaned
    assert "left by an interrupted build" in caplog.text and "reusing cache" in caplog.text
    assert sorted(p.name for p in split_dir.parent.iterdir()) == ["train"]
    left.mkdir()
    build_split(plan, split_dir, workers=1, shard_size=4, progress=False)
    assert sorted(p.name for p in split_dir.parent.iterdir()) == ["train"]
    alive = split_dir.with_name(f"{split_dir.name}.tmp-{os.getppid()}")  # a running build's: kept
    alive.mkdir()
    ensure_split(plan, split_dir, workers=1, shard_size=4, progress=False)
    assert alive.is_dir()


def test_a_build_writes_nothing_to_the_system_temp_folder(tmp_path, monkeypatch):
    systmp = tmp_path / "systmp"
    systmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(systmp))  # the spawned workers' temp folder
    monkeypatch.setattr(tempfile, "tempdir", str(systmp))
    build_split(fake_plan(4), tmp_path / "data" / "train", workers=2, shard_size=2, progress=False)
    assert list(systmp.iterdir()) == []
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == ["train"]
    assert all(p.suffix in (".npz", ".json") for p in (tmp_path / "data" / "train").iterdir())


def test_manifest_lists_the_scenarios_each_fallback_changed(tmp_path, caplog):
    def runner(job: ScenarioJob, sample_cfg: object) -> JobOutput:
        notes = {"file": f"f{job.seed}.pkl", "scene": f"s{job.seed}"}
        if job.seed % 2:
            notes["route_extended_m"] = 12.5
        return JobOutput(fake_runner(job, sample_cfg), notes)

    plan = dataclasses.replace(fake_plan(4), runner=runner)
    with caplog.at_level(logging.INFO, logger="ntt.data.storage"):
        m = build_split(plan, tmp_path / "train", workers=1, progress=False)
    assert m["fallbacks"]["route_extended_m"] == [
        {"file": "f1.pkl", "scene": "s1", "value": 12.5},
        {"file": "f3.pkl", "scene": "s3", "value": 12.5},
    ]
    assert m["fallbacks"]["agents_dropped_nonfinite"] == []
    assert "train: route_extended_m in 2 of 4 scenarios" in caplog.text
    assert read_manifest(tmp_path / "train")["fallbacks"] == m["fallbacks"]


def test_a_new_builder_version_rebuilds_the_caches(tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir

    import ntt.data.splits as splits
    from ntt.paths import conf_dir

    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = splits.plain_config(compose(config_name="data", overrides=[f"paths.data_dir={tmp_path}"]).data)
    before, folder = splits.split_plan(cfg, "val").identity, splits.dataset_dir(cfg)
    monkeypatch.setattr(splits, "BUILDER_VERSION", splits.BUILDER_VERSION + 1)
    assert splits.split_plan(cfg, "val").identity != before and splits.dataset_dir(cfg) != folder
