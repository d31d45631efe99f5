"""From the data config (``conf/data/*.yaml``) to the scenario jobs of a split, and from a job to
its Samples: the sample-storage layer's view of the sources (:mod:`ntt.scenario.sources`).

Splits
    ``procedural``  ``num_<split>`` scenarios per split, seeds ``seed_base[split] + index``;
                    the seed ranges of the splits must not overlap (disjoint worlds), and each
                    split names its town style preset (``test``: the held-out style).
    ``scenarionet`` the ``.pkl`` files listed per split under ``splits``, read from ``dir``
                    (a relative ``dir`` is resolved against the repository root).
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
BUILDER_VERSION = 3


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
