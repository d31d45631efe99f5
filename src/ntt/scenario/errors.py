"""Errors for bad data: every message names the file and the scene it came from."""

from __future__ import annotations


class DataError(ValueError):
    """Bad input data. ``str(err)`` reads ``<file> [scene <id>]: <what is wrong>``."""

    def __init__(self, message: str, file: str | None = None, scene: str | None = None):
        self.file, self.scene, self.reason = file, scene, message
        where = " ".join(p for p in (file or "", f"[scene {scene}]" if scene else "") if p)
        super().__init__(f"{where}: {message}" if where else message)


class CacheError(DataError):
    """A cached shard or manifest is missing, truncated, corrupted or from another config."""
