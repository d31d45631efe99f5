"""From the data config (``conf/data/*.yaml``) to the scenario jobs of a split, and from a job to
its Samples: the sample-storage layer's view of the sources (:mod:`ntt.scenario.sources`).

Splits
    ``procedural``  ``num_<split>`` scenarios per split, seeds ``seed_base[split] + index``;
                    the seed ranges of the splits must not overlap (disjoint worlds), and each
                    split names its town style preset (``test``: the held-out style).
    ``scenarionet`` the ``.pkl`` files listed per split under ``splits``, read from ``dir``
                    (a relative ``dir`` is resolved against the repository root).
    ``nuscenes``    the scenes of ``splits.<split>`` (an official list of the devkit, e.g.
                    ``train`` / ``val``, or scene names) of ``reader.dataroot`` / ``reader.version``;
                    each converted scene is cached (:func:`nuscenes_scene_cache`), so that a
                    conversion interrupted after some scenes resumes with the next one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import ntt
from ntt.paths import REPO_ROOT
from ntt.sample.builder import build_samples
from ntt.sample.config import SampleConfig
from ntt.scenario.errors import DataError
from ntt.scenario.nuscenes.reader import READER_VERSION, NuScenesConfig
from ntt.scenario.sources import (
    SOURCES,
    ScenarioJob,
    from_overrides,
    make_scenario,
    reader_config,
    town_style,
    traffic_config,
)

SPLITS = ("train", "val", "test")
# The version of the code that turns a data config into samples (the scenario sources and the
# sample builder), part of every split's identity: bump it with a change of that code that alters
# what a split holds for the same config, so that caches built before are rebuilt, not reused.
# 2: left-hand towns; the navigation path matched the way the ego faces.
# 3: the ego status from a quadratic fit over a window (SampleConfig.status_window_s).
# 4: the ego_history_mask and route_source keys (SampleConfig.pad_history), a source's measured ego status.
BUILDER_VERSION = 4


# The fallbacks of validation (ntt.scenario.validate) a split's manifest lists per scenario.
FALLBACKS = ("route_extended_m", "agents_dropped_nonfinite", "agent_steps_invalidated")


@dataclass
class JobOutput:
    """A job's samples and the fallbacks applied to its scenario: ``notes`` = {file, scene, and
    each of :data:`FALLBACKS` that is not zero}."""

    samples: list[dict]
    notes: dict


def job_output(job: ScenarioJob, sample_cfg: Any) -> JobOutput:
    """The full pipeline of one job: scenario -> validated -> its Samples, with its notes."""
    scn = make_scenario(job)
    try:
        samples = build_samples(scn, sample_cfg, scenario_index=job.index, seed=job.seed)
    except DataError as e:
        if e.file:
            raise
        raise DataError(e.reason, file=job.name, scene=e.scene or scn.scenario_id) from e
    applied = {k: scn.meta[k] for k in FALLBACKS if scn.meta.get(k)}
    return JobOutput(samples, {"file": job.name, "scene": scn.scenario_id, **applied})


def job_samples(job: ScenarioJob, sample_cfg: Any) -> list[dict]:
    """The Samples of one job (:func:`job_output` without its notes)."""
    return job_output(job, sample_cfg).samples


@dataclass
class SplitPlan:
    """Everything :func:`ntt.data.storage.build_split` needs to make one split."""

    split: str
    jobs: list[ScenarioJob]
    sample_cfg: Any
    identity: dict  # JSON: everything that decides the split's content; its hash keys the cache
    skip_bad: bool = False
    # a job's samples, or a JobOutput (its samples and the fallbacks its manifest lists)
    runner: Callable[[ScenarioJob, Any], list[dict] | JobOutput] = field(default=job_output)


def check_split(split: str) -> None:
    """ValueError unless ``split`` is one of :data:`SPLITS`."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")


def split_plan(cfg: Mapping, split: str) -> SplitPlan:
    """The jobs of ``split`` (train | val | test) under the data config ``cfg``."""
    cfg = plain_config(cfg)
    check_split(split)
    source = cfg.get("source")
    sample_cfg = sample_config(cfg)
    seed0 = int(cfg["seed_base"][split])
    if source == "procedural":
        _check_disjoint_seeds(cfg)
        style, traffic = town_style(cfg, split), traffic_config(cfg)
        n = int(cfg[f"num_{split}"])
        jobs = [ScenarioJob(source, split, i, seed0 + i, style=style, traffic=traffic) for i in range(n)]
        what = {"style": _jsonable(style), "traffic": _jsonable(traffic), "seeds": [seed0, n]}
    elif source == "scenarionet":
        root = scenarionet_dir(cfg)
        files = [root / f for f in cfg["splits"][split]]
        for f in files:
            if not f.is_file():
                raise ValueError(f"scenarionet split {split!r} lists {f}, which is not a file")
        reader = reader_config(cfg)
        jobs = [
            ScenarioJob(source, split, i, seed0 + i, path=str(f), reader=reader) for i, f in enumerate(files)
        ]
        what = {
            "files": [[f.name, f.stat().st_size] for f in files],
            "seed_base": seed0,
            "reader": _jsonable(reader),
        }
    elif source == "nuscenes":
        reader = nuscenes_reader(cfg)
        scenes = nuscenes_scenes(cfg["splits"][split], reader, split)
        cache = nuscenes_scene_cache(cfg, reader)
        jobs = [
            ScenarioJob(
                source, split, i, seed0 + i, path=reader.table_dir, reader=reader, scene=name,
                cache=str(cache / f"{name}.pkl"),
            )
            for i, name in enumerate(scenes)
        ]  # fmt: skip
        what = {"scenes": scenes, "seed_base": seed0, "reader": _jsonable(reader)}
        what["reader_version"] = READER_VERSION
    else:
        raise ValueError(f"unknown data source {source!r}; expected one of {SOURCES}")
    identity = {
        "source": source,
        "split": split,
        **what,
        "sample": _jsonable(sample_cfg),
        "skip_bad": bool(cfg.get("skip_bad", False)),
        "ntt_version": ntt.__version__,
        "builder": BUILDER_VERSION,
    }
    return SplitPlan(split, jobs, sample_cfg, identity, skip_bad=bool(cfg.get("skip_bad", False)))


def dataset_dir(cfg: Mapping) -> Path:
    """Default cache folder of a data config: ``<cache_root>/<name>-<hash8>``, where the hash
    covers what every split shares (source, the town styles with their values, traffic, sample
    config), not the counts: a change of ``num_train`` rebuilds only the train split (its
    manifest no longer matches), a changed world gets its own folder."""
    cfg = plain_config(cfg)
    world = {k: v for k, v in cfg.items() if k in ("source", "traffic", "sample", "dir", "reader")}
    world["sample"] = _jsonable(sample_config(cfg))
    world["builder"] = BUILDER_VERSION
    if cfg.get("source") == "procedural":
        world["styles"] = {s: _jsonable(town_style(cfg, s)) for s in SPLITS}
    return Path(cfg["cache_root"]) / f"{cfg['name']}-{config_hash(world)[:8]}"


def config_hash(identity: Mapping) -> str:
    """sha256 (hex) of a JSON config, keys sorted."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def scenarionet_dir(cfg: Mapping) -> Path:
    path = Path(cfg["dir"]).expanduser()
    return path if path.is_absolute() else (REPO_ROOT / path).resolve()


def nuscenes_reader(cfg: Mapping) -> NuScenesConfig:
    """The NuScenesConfig of a ``source: nuscenes`` config, its ``dataroot`` made absolute (a
    relative one is resolved against the repository root)."""
    reader = reader_config(cfg)
    if not reader.dataroot:
        raise ValueError(
            "data=nuscenes needs data.reader.dataroot (the nuScenes folder) or NUSCENES_DATAROOT"
        )
    root = Path(reader.dataroot).expanduser()
    root = root if root.is_absolute() else (REPO_ROOT / root).resolve()
    return dataclasses.replace(reader, dataroot=str(root))


def nuscenes_scenes(spec: str | list[str], reader: NuScenesConfig, split: str) -> list[str]:
    """The scene names of a split: ``spec`` names a list of the devkit's ``create_splits_scenes``
    (train, val, mini_train, mini_val, ...: the official lists) or is a list of names. Every name
    must be a scene of the data root's version (checked against its scene.json)."""
    if isinstance(spec, str):
        from ntt.scenario.nuscenes.devkit import require_devkit

        require_devkit()
        from nuscenes.utils.splits import create_splits_scenes

        lists = create_splits_scenes(verbose=False)
        if spec not in lists:
            raise ValueError(
                f"splits.{split} = {spec!r}; expected a list of scene names or one of {sorted(lists)}"
            )
        names = list(lists[spec])
    else:
        names = [str(n) for n in spec]
    table = Path(reader.table_dir) / "scene.json"
    if not table.is_file():
        raise ValueError(f"data=nuscenes: no {table} (data.reader.dataroot / data.reader.version)")
    with table.open() as f:
        have = {r["name"] for r in json.load(f)}
    missing = [n for n in names if n not in have]
    if missing:
        raise ValueError(
            f"splits.{split}: {len(missing)} of {len(names)} scenes are not in {reader.version} "
            f"(first: {missing[:3]}); pick the split lists of that version "
            "(mini_train / mini_val for v1.0-mini)"
        )
    return names


def nuscenes_scene_cache(cfg: Mapping, reader: NuScenesConfig) -> Path:
    """The folder of the converted scenes (``<cache_root>/nuscenes-scenes-<hash8>``), keyed by the
    reader config and version: a conversion resumes there scene by scene."""
    key = {"reader": _jsonable(reader), "reader_version": READER_VERSION}
    return Path(cfg["cache_root"]) / f"nuscenes-scenes-{config_hash(key)[:8]}"


def sample_config(cfg: Mapping) -> Any:
    return from_overrides(SampleConfig(), cfg.get("sample") or {}, "sample")


def _check_disjoint_seeds(cfg: Mapping) -> None:
    ranges = sorted(
        (int(cfg["seed_base"][s]), int(cfg["seed_base"][s]) + int(cfg[f"num_{s}"]), s) for s in SPLITS
    )
    for (_, end, a), (start, _, b) in zip(ranges, ranges[1:], strict=False):
        if start < end:
            raise ValueError(f"seed ranges of splits {a} and {b} overlap; raise seed_base.{b}")


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj):
        return {f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy scalars / arrays
        return obj.tolist()
    return obj


def plain_config(cfg: Mapping) -> dict:
    """A DictConfig or mapping (possibly holding DictConfigs) -> a plain, resolved dict."""
    from omegaconf import DictConfig, OmegaConf

    return OmegaConf.to_container(
        cfg if isinstance(cfg, DictConfig) else OmegaConf.create(dict(cfg)), resolve=True
    )
