"""Shared fixtures: tiny checkpoints of both training stages, trained once per session with the
tiny data / model / training overrides of test_train.py (one procedural data cache for both)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_data_root(tmp_path_factory) -> Path:
    """The data cache of the tiny checkpoints (built on first use)."""
    return tmp_path_factory.mktemp("tiny_data")


def _trained(data_root: Path, log_dir: Path, *overrides: str) -> Path:
    from test_train import compose_train  # lazy: only sessions that use these fixtures import lightning

    from ntt.cli.train import train

    cfg = compose_train(data_root, log_dir, *overrides, "callbacks.bev_pictures.num_samples=0")
    train(cfg)
    return Path(cfg.paths.output_dir) / "checkpoints" / "last.ckpt"


@pytest.fixture(scope="session")
def e2e_ckpt(tiny_data_root, tmp_path_factory) -> Path:
    """``last.ckpt`` of a tiny end-to-end run (NTT planner trained)."""
    return _trained(tiny_data_root, tmp_path_factory.mktemp("logs_e2e"), "stage=e2e")


@pytest.fixture(scope="session")
def perception_ckpt(tiny_data_root, tmp_path_factory) -> Path:
    """``last.ckpt`` of a tiny perception run (planner built but not run: untrained)."""
    return _trained(tiny_data_root, tmp_path_factory.mktemp("logs_perception"), "experiment=perception")
