"""The nuscenes-devkit handles of a data root, opened once per process and checked first.

nuscenes-devkit 1.2.0 is the optional extra ``ntt[nuscenes]`` (it pins numpy < 2; the rest of
``ntt`` runs on numpy 1.26 too, docs/nuscenes.md). It is imported here only, lazily, so
that ``ntt`` imports without it and a missing devkit is one clear error.

A data root holds ``<version>/*.json`` (the 13 tables), ``maps/expansion/<location>.json`` (the
map expansion, version >= 1.3) and optionally ``can_bus/`` (the CAN bus expansion). Loading
v1.0-trainval's tables takes tens of seconds and several GB: :func:`open_root` caches the
handles per (data root, version) in the process, so each conversion worker loads them once.
"""

from __future__ import annotations

import contextlib
import io
import json
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from ntt.scenario.errors import DataError

TABLES = (
    "category", "attribute", "visibility", "instance", "sensor", "calibrated_sensor", "ego_pose",
    "log", "scene", "sample", "sample_data", "sample_annotation", "map",
)  # fmt: skip
MIN_MAP_VERSION = "1.3"  # the devkit's own minimum (NuScenesMap refuses older expansions)
INSTALL_HINT = "pip install -e '.[nuscenes]' (nuscenes-devkit 1.2.0; docs/nuscenes.md)"


class MissingDevkit(ValueError):
    """nuscenes-devkit is not installed: a set-up mistake, not bad data (``data.skip_bad`` must
    not skip it: it would skip every scene)."""


def require_devkit() -> None:
    """MissingDevkit with the install hint unless nuscenes-devkit can be imported."""
    try:
        import nuscenes  # noqa: F401
    except ImportError as err:
        raise MissingDevkit(
            f"data=nuscenes needs nuscenes-devkit, which is not installed: {INSTALL_HINT}"
        ) from err


def check_root(dataroot: Path, version: str) -> None:
    """DataError naming the missing file for a data root the devkit would fail on with an assert."""
    if not dataroot.is_dir():
        raise DataError(f"the nuScenes data root {dataroot} is not a folder (data.dataroot)")
    table_dir = dataroot / version
    if not table_dir.is_dir():
        have = sorted(p.name for p in dataroot.glob("v1.0-*"))
        raise DataError(
            f"no table folder for version {version!r} (have: {have or 'none'})", file=str(table_dir)
        )
    for name in TABLES:
        if not (table_dir / f"{name}.json").is_file():
            raise DataError(
                f"the table {name}.json of {version} is missing", file=str(table_dir / f"{name}.json")
            )


@dataclass
class Root:
    """One data root's devkit handles: the tables, a map per location (opened on first use) and
    the CAN bus expansion (None where ``can_bus/`` is absent)."""

    dataroot: Path
    version: str
    nusc: Any
    can_bus: Any
    maps: dict[str, Any] = field(default_factory=dict)
    indexes: dict[str, Any] = field(default_factory=dict)

    def index(self, location: str) -> Any:
        """The RecordIndex of a location's map (built on first use)."""
        if location not in self.indexes:
            from ntt.scenario.nuscenes.map import RecordIndex

            self.indexes[location] = RecordIndex(self.map(location))
        return self.indexes[location]

    def map(self, location: str) -> Any:
        """The NuScenesMap of a location; DataError for a missing file or an outdated version."""
        if location not in self.maps:
            from nuscenes.map_expansion.map_api import NuScenesMap

            path = self.dataroot / "maps" / "expansion" / f"{location}.json"
            if not path.is_file():
                raise DataError(f"the map expansion of {location} is missing", file=str(path))
            try:
                self.maps[location] = NuScenesMap(dataroot=str(self.dataroot), map_name=location)
            except Exception as err:  # noqa: BLE001 - the devkit raises a bare Exception for old versions
                if "outdated map version" not in str(err):
                    raise
                raise DataError(
                    f"an outdated map expansion; this reader needs version >= {MIN_MAP_VERSION} "
                    "(download the current map expansion)",
                    file=str(path),
                ) from err
        return self.maps[location]


@cache
def open_root(dataroot: str, version: str) -> Root:
    """The devkit handles of ``dataroot`` / ``version`` (cached per process; see the module docstring)."""
    require_devkit()
    from nuscenes.nuscenes import NuScenes

    root = Path(dataroot)
    check_root(root, version)
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            nusc = NuScenes(version=version, dataroot=str(root), verbose=False)
        except KeyError as err:  # the reverse index met a token its table lacks
            raise DataError(
                _broken_reference(root / version) or f"a missing token {err}", file=str(root / version)
            ) from err
        except (AssertionError, ValueError) as err:
            raise DataError(
                f"the devkit cannot load the tables ({type(err).__name__}: {err})", file=str(root / version)
            ) from err
    can_bus = None
    if (root / "can_bus").is_dir():
        from nuscenes.can_bus.can_bus_api import NuScenesCanBus

        can_bus = NuScenesCanBus(dataroot=str(root))
    return Root(root, version, nusc, can_bus)


REFERENCES = (  # (table, field, referenced table): the links the devkit's reverse index follows
    ("sample_annotation", "instance_token", "instance"),
    ("sample_annotation", "sample_token", "sample"),
    ("instance", "category_token", "category"),
    ("sample_data", "sample_token", "sample"),
    ("sample_data", "calibrated_sensor_token", "calibrated_sensor"),
    ("sample_data", "ego_pose_token", "ego_pose"),
    ("calibrated_sensor", "sensor_token", "sensor"),
    ("sample", "scene_token", "scene"),
)


def _broken_reference(table_dir: Path) -> str | None:
    """The first record that references a token its table lacks, with its scene where one is
    known: e.g. "sample_annotation <token> (scene-0061) references instance <token>, which
    instance.json does not hold". None when every reference of :data:`REFERENCES` resolves."""
    tables: dict[str, list[dict]] = {}

    def load(name: str) -> list[dict]:
        if name not in tables:
            with (table_dir / f"{name}.json").open() as f:
                tables[name] = json.load(f)
        return tables[name]

    for table, key, target in REFERENCES:
        have = {r["token"] for r in load(target)}
        for record in load(table):
            if record.get(key) not in have:
                where = f"{table} {record['token']}{_scene_of(record, load)}"
                return f"{where} references {target} {record.get(key)}, which {target}.json does not hold"
    return None


def _scene_of(record: dict, load) -> str:
    """ " (<scene name>)" of a record with a sample token whose sample and scene exist, else ""."""
    samples = {r["token"]: r for r in load("sample")}
    sample = samples.get(record.get("sample_token", ""))
    scenes = {r["token"]: r["name"] for r in load("scene")}
    return f" ({scenes[sample['scene_token']]})" if sample and sample.get("scene_token") in scenes else ""
