"""Fixtures shared by several test files (helpers that are not fixtures live in helper modules:
fake_batch.py, synthetic.py, planner_scene.py, tiny_run.py, fake_storage.py, ap_helpers.py)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def data_root(tmp_path_factory) -> Path:
    """One tiny data cache for every test of the session (built on first use by the DataModule;
    a data config of its own gets its own cache folder inside)."""
    return tmp_path_factory.mktemp("data")
