"""From a scenario job to its Scenario: the sources of the scenario layer, and the one place where
the data config's sections become their dataclasses.

Sources (``SOURCES``)
    ``procedural``  the embedded world: :func:`ntt.scenario.procedural.generate_scenario` from a
                    seed, a :class:`~ntt.scenario.procedural.TownStyle` and a ``TrafficConfig``.
    ``scenarionet`` a ScenarioNet ``.pkl`` file, read by :func:`ntt.scenario.scenarionet.read_scenarionet`.
    ``nuscenes``    a scene of a nuScenes data root, read through nuscenes-devkit by
                    :func:`ntt.scenario.nuscenes.reader.read_scene` (cached per scene in ``cache``).

A yaml section (``conf/data/*.yaml``) holds overrides of a dataclass's defaults
(:func:`from_overrides`): nested sections map to nested dataclasses, and an unknown key is an error.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ntt.scenario.nuscenes.reader import NuScenesConfig, read_scene
from ntt.scenario.procedural import TownStyle, TrafficConfig, generate_scenario
from ntt.scenario.scenarionet import ScenarioNetConfig, read_scenarionet
from ntt.scenario.schema import Scenario
from ntt.scenario.validate import validate_scenario

SOURCES = ("procedural", "scenarionet", "nuscenes")


@dataclass(frozen=True)
class ScenarioJob:
    """One scenario of a split: where it comes from and the seed of its samples' noise."""

    source: str
    split: str
    index: int  # scenario index in the split (Sample ``meta[0]``)
    seed: int  # procedural world seed; also seeds the sample builder (navigation noise)
    path: str = ""  # scenarionet: the .pkl file; nuscenes: the table folder <dataroot>/<version>
    style: Any = None  # procedural: TownStyle
    traffic: Any = None  # procedural: TrafficConfig
    reader: Any = None  # scenarionet: ScenarioNetConfig; nuscenes: NuScenesConfig
    scene: str = ""  # nuscenes: the scene name
    cache: str = ""  # nuscenes: the converted scene's cache file

    @property
    def name(self) -> str:
        """What a DataError names as the file."""
        return self.path or f"procedural seed {self.seed}"


def make_scenario(job: ScenarioJob) -> Scenario:
    """The (validated) Scenario of a job. Raises DataError naming the file and scene."""
    if job.source == "procedural":
        return validate_scenario(generate_scenario(job.seed, job.style, job.traffic), file=job.name)
    if job.source == "nuscenes":
        return read_scene(job.reader, job.scene, job.cache or None)  # validated, naming the root and scene
    return read_scenarionet(job.path, job.reader)  # validated by the reader, naming the same file


def town_style(cfg: Mapping, split: str) -> TownStyle:
    """The TownStyle preset ``styles.<split>`` with the ``town`` section's overrides (every split)."""
    presets = {"default": TownStyle.default, "heldout": TownStyle.heldout}
    name = cfg["styles"][split]
    if name not in presets:
        raise ValueError(f"styles.{split} = {name!r}; expected one of {sorted(presets)}")
    return from_overrides(presets[name](), cfg.get("town") or {}, "town")


def traffic_config(cfg: Mapping) -> TrafficConfig:
    return from_overrides(TrafficConfig(), cfg.get("traffic") or {}, "traffic")


def reader_config(cfg: Mapping) -> ScenarioNetConfig | NuScenesConfig:
    """The reader section of a real-data config: ScenarioNetConfig, or NuScenesConfig for
    ``source: nuscenes``."""
    default = NuScenesConfig() if cfg.get("source") == "nuscenes" else ScenarioNetConfig()
    return from_overrides(default, cfg.get("reader") or {}, "reader")


def from_overrides(default: Any, overrides: Mapping, where: str) -> Any:
    """A copy of the dataclass instance ``default`` with ``overrides`` applied; a nested
    mapping overrides a nested dataclass, a list becomes a tuple where the default is one."""
    fields = {f.name for f in dataclasses.fields(default)}
    changes = {}
    for key, value in overrides.items():
        if key not in fields:
            raise ValueError(f"unknown key {where}.{key}; expected one of {sorted(fields)}")
        current = getattr(default, key)
        if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
            value = from_overrides(current, value, f"{where}.{key}")
        elif isinstance(current, tuple) and isinstance(value, list):
            value = tuple(value)
        changes[key] = value
    return dataclasses.replace(default, **changes)
