"""``ntt-viz`` end to end through a subprocess on a tiny end-to-end checkpoint trained here (the
tiny data / model / training overrides of test_train.py)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from tiny_run import compose_train

from ntt.cli.train import train


@pytest.fixture(scope="module")
def tiny_ckpt(data_root, tmp_path_factory) -> Path:
    log_dir = tmp_path_factory.mktemp("logs")
    cfg = compose_train(data_root, log_dir, "stage=e2e", "callbacks.bev_pictures.num_samples=0")
    train(cfg)
    return Path(cfg.paths.output_dir) / "checkpoints" / "last.ckpt"


def _check_picture(path: Path) -> None:
    img = mpimg.imread(path)[..., :3]
    assert img.shape[0] > 400 and img.shape[1] > 400, path
    assert img.std() > 0.05 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50, path  # a real drawing


def test_ntt_viz_writes_samples_side_by_side_and_worst_grids(tiny_ckpt, tmp_path):
    out = tmp_path / "viz"
    cmd = [
        str(Path(sys.executable).with_name("ntt-viz")),
        f"ckpt_path={tiny_ckpt}",
        f"compare_ckpt={tiny_ckpt}",
        "names=[ntt_a,ntt_b]",
        "split=val",
        "num_samples=2",
        "worst_k=3",
        f"out_dir={out}",
        f"paths.log_dir={tmp_path / 'logs'}",
        "wandb=true",
    ]
    env = {**os.environ, "WANDB_MODE": "offline", "WANDB_SILENT": "true"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    printed = [Path(line) for line in proc.stdout.splitlines() if line.endswith(".png")]
    samples = sorted(out.glob("sample_*.png"))
    assert len(samples) == 2 and (out / "worst_l2.png").is_file() and (out / "worst_collision.png").is_file()
    pairs = sorted(out.glob("side_by_side_*.png"))
    rows = list(csv.DictReader((out / "scores.csv").open()))
    worst = sorted(rows, key=lambda r: -float(r["l2"]))[:3]
    expected = {f"side_by_side_{int(r['index']):05d}.png" for r in worst} | {
        p.name.replace("sample_", "side_by_side_") for p in samples
    }
    assert {p.name for p in pairs} == expected  # the pictured samples and the worst-L2 ones
    assert set(printed) == {*samples, *pairs, out / "worst_l2.png", out / "worst_collision.png"}
    for p in printed:
        _check_picture(p)
    assert list((out / "wandb").glob("offline-run-*")), "no offline wandb run"
