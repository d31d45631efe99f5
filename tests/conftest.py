"""Fixtures shared by the test modules."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def data_root(tmp_path_factory) -> Path:
    """One data cache for every test of the session (built on first use by the DataModule)."""
    return tmp_path_factory.mktemp("data")
