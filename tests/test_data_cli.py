"""ntt-data / ntt-stats / ntt-viz-sample through subprocess on the real pipeline, tiny configs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from real_scenes import REAL_DIR

from ntt.data.dataset import ShardDataset, collate_samples

BIN = Path(sys.executable).parent
TINY = ["data.num_train=2", "data.num_val=2", "data.num_test=2", "data.workers=1", "progress=false"]


def run(tool: str, tmp: Path, *overrides: str) -> subprocess.CompletedProcess:
    args = [str(BIN / tool), f"paths.data_dir={tmp / 'data'}", f"paths.log_dir={tmp / 'logs'}", *overrides]
    proc = subprocess.run(args, capture_output=True, text=True, cwd=tmp, timeout=600)
    assert proc.returncode == 0, f"{tool} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc


def test_ntt_data_builds_reuses_and_rebuilds_only_the_changed_split(tmp_path):
    first = run("ntt-data", tmp_path, *TINY)
    folder = Path(first.stdout.strip().splitlines()[-1])
    assert folder.parent == tmp_path / "data" and folder.name.startswith("procedural-")
    for split in ("train", "val", "test"):
        m = json.loads((folder / split / "manifest.json").read_text())
        assert m["num_scenarios"] == 2 and m["num_samples"] > 0 and m["source"] == "procedural"
    test_cfg = json.loads((folder / "test" / "manifest.json").read_text())["config"]
    assert test_cfg["style"]["name"] == "heldout" and test_cfg["seeds"] == [2_000_000, 2]

    again = run("ntt-data", tmp_path, *TINY)
    assert again.stdout.count("reusing cache") == 3

    more = run("ntt-data", tmp_path, *TINY, "data.num_train=3", "split=all")
    assert "rebuilding cache" in more.stdout and f"{folder / 'train'}: config changed in seeds" in more.stdout
    assert more.stdout.count("reusing cache") == 2  # val and test untouched
    ds = ShardDataset(folder / "train")
    assert ds.manifest["num_scenarios"] == 3
    batch = collate_samples([ds[i] for i in range(4)])
    assert batch["raster"].shape == (4, 8, 120, 60) and float(batch["raster"].max()) <= 1.0
    assert np.isfinite(batch["nav_path"].numpy()).all()

    stats = run("ntt-stats", tmp_path, *TINY, "data.num_train=3")
    written = json.loads((folder / "stats.json").read_text())
    assert [s["split"] for s in written] == ["train", "val", "test"]
    assert written[0]["scenarios"] == 3 and written[0]["samples"] == len(ds)
    assert "turning fraction" in stats.stdout and (folder / "stats.md").is_file()

    viz = run("ntt-viz-sample", tmp_path, *TINY, "data.num_train=3", "split=val", "viz.num=2")
    pngs = sorted((folder / "viz").glob("val_*.png"))
    assert len(pngs) == 2 and all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    assert str(pngs[0]) in viz.stdout


@pytest.mark.slow
@pytest.mark.skipif(not REAL_DIR.is_dir(), reason=f"the ScenarioNet scenes are not at {REAL_DIR}")
def test_ntt_data_converts_scenarionet_scenes(tmp_path):
    out = run("ntt-data", tmp_path, "data=scenarionet", "split=test", "data.splits.test=[scene-0103.pkl]")
    folder = Path(out.stdout.strip().splitlines()[-1])
    m = json.loads((folder / "test" / "manifest.json").read_text())
    assert m["source"] == "scenarionet" and m["num_scenarios"] == 1 and m["num_samples"] >= 25
    assert m["config"]["files"][0][0] == "scene-0103.pkl"


def test_ntt_data_rejects_a_bad_split_name(tmp_path):
    args = [str(BIN / "ntt-data"), f"paths.data_dir={tmp_path}", f"paths.log_dir={tmp_path}", "split=tain"]
    proc = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode != 0 and "split must be 'all' or one of" in proc.stderr
