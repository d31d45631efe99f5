"""Fixtures shared by several test files (helpers that are not fixtures live in helper modules:
fake_batch.py, synthetic.py, planner_scene.py, tiny_run.py, fake_storage.py, ap_helpers.py)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def data_root(tmp_path_factory) -> Path:
    """One data cache for every test of the session (built on first use by the DataModule)."""
    return tmp_path_factory.mktemp("data")


def _trained(data_root: Path, log_dir: Path, *overrides: str) -> Path:
    from tiny_run import compose_train  # lazy: only sessions that use these fixtures import lightning

    from ntt.cli.train import train

    cfg = compose_train(data_root, log_dir, *overrides, "callbacks.bev_pictures.num_samples=0")
    train(cfg)
    return Path(cfg.paths.output_dir) / "checkpoints" / "last.ckpt"


@pytest.fixture(scope="session")
def e2e_ckpt(data_root, tmp_path_factory) -> Path:
    """``last.ckpt`` of a tiny end-to-end run (NTT planner trained)."""
    return _trained(data_root, tmp_path_factory.mktemp("logs_e2e"), "stage=e2e")


@pytest.fixture(scope="session")
def perception_ckpt(data_root, tmp_path_factory) -> Path:
    """``last.ckpt`` of a tiny perception run (planner built but not run: untrained)."""
    return _trained(data_root, tmp_path_factory.mktemp("logs_perception"), "experiment=perception")
