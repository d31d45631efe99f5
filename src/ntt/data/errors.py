"""Errors of the sample storage: a cache that cannot be used."""

from __future__ import annotations

from ntt.scenario.errors import DataError


class CacheError(DataError):
    """A cached shard or manifest is missing, truncated, corrupted or from another config."""
