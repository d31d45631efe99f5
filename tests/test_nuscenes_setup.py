"""data=nuscenes before the devkit reads anything: the config, the scene lists, the data root's
files, and a missing devkit. These run with or without nuscenes-devkit (the writer of the tests'
data root needs none)."""

from __future__ import annotations

import sys

import pytest

from ntt.data.splits import split_plan
from ntt.data.storage import ensure_split
from ntt.scenario.errors import DataError
from ntt.scenario.nuscenes.devkit import MissingDevkit, check_root, require_devkit
from ntt.scenario.nuscenes.reader import NuScenesConfig
from ntt.scenario.nuscenes.synthetic import procedural_scenarios, write_nuscenes_root


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    out = tmp_path_factory.mktemp("nuscenes")
    ((_, scn),) = procedural_scenarios(1, duration_s=8.0)
    write_nuscenes_root(out, [("scene-0061", scn)])
    return out


def _cfg(root, cache, **data) -> dict:
    return {
        "source": "nuscenes",
        "name": "nuscenes",
        "cache_root": str(cache),
        "seed_base": {"train": 0, "val": 1000000, "test": 2000000},
        "splits": {"train": ["scene-0061"], "val": ["scene-0061"], "test": ["scene-0061"]},
        "reader": {"dataroot": str(root), "version": "v1.0-mini"},
        **data,
    }


def test_a_missing_devkit_is_one_error_that_skip_bad_does_not_skip(root, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "nuscenes", None)  # import nuscenes now raises ImportError
    with pytest.raises(MissingDevkit, match=r"pip install -e '\.\[nuscenes\]'"):
        require_devkit()
    plan = split_plan(_cfg(root, tmp_path, skip_bad=True), "train")
    with pytest.raises(MissingDevkit):  # not a DataError: skipping would leave an empty data set
        ensure_split(plan, tmp_path / "train", workers=1, progress=False)
    assert not issubclass(MissingDevkit, DataError)
    with pytest.raises(MissingDevkit):  # an official list needs the devkit's split lists
        split_plan(_cfg(root, tmp_path, splits={"train": "mini_train"}), "train")


def test_the_data_root_and_the_scene_lists_are_checked_first(root, tmp_path):
    plan = split_plan(_cfg(root, tmp_path), "train")
    (job,) = plan.jobs
    assert (job.scene, job.path) == ("scene-0061", f"{root}/v1.0-mini")
    assert job.cache.endswith("scene-0061.pkl") and "nuscenes-scenes-" in job.cache
    with pytest.raises(ValueError, match=r"1 of 2 scenes are not in v1.0-mini \(first: \['scene-0103'\]\)"):
        split_plan(_cfg(root, tmp_path, splits={"train": ["scene-0061", "scene-0103"]}), "train")
    with pytest.raises(ValueError, match="needs data.reader.dataroot"):
        split_plan(_cfg(root, tmp_path, reader={"version": "v1.0-mini"}), "train")
    with pytest.raises(ValueError, match="no .*scene.json"):
        split_plan(_cfg(root, tmp_path, reader={"dataroot": str(root), "version": "v1.0-trainval"}), "train")
    with pytest.raises(ValueError, match="unknown key reader.versoin"):
        split_plan(_cfg(root, tmp_path, reader={"dataroot": str(root), "versoin": "x"}), "train")


def test_a_reader_config_change_gets_its_own_scene_cache(root, tmp_path):
    a = split_plan(_cfg(root, tmp_path), "train").jobs[0].cache
    b = split_plan(_cfg(root, tmp_path, reader={"dataroot": str(root), "reference": "rear_axle"}), "train")
    assert a != b.jobs[0].cache


def test_check_root_names_the_missing_table_or_version(root, tmp_path):
    check_root(root, "v1.0-mini")
    with pytest.raises(
        DataError, match=r"no table folder for version 'v1.0-trainval' \(have: \['v1.0-mini'\]\)"
    ):
        check_root(root, "v1.0-trainval")
    broken = tmp_path / "broken"
    (broken / "v1.0-mini").mkdir(parents=True)
    for table in (root / "v1.0-mini").glob("*.json"):
        if table.name != "sample_data.json":
            (broken / "v1.0-mini" / table.name).write_bytes(table.read_bytes())
    with pytest.raises(DataError, match=r"sample_data\.json of v1.0-mini is missing"):
        check_root(broken, "v1.0-mini")


def test_reader_options_are_checked():
    with pytest.raises(ValueError, match="reader.reference must be one of"):
        NuScenesConfig(reference="roof")
    with pytest.raises(ValueError, match="reader.route_source must be one of"):
        NuScenesConfig(route_source="gps")
    with pytest.raises(ValueError, match="needs reader.route_file"):
        NuScenesConfig(route_source="latlon")
