"""``ntt-data``: build (or reuse) the cached splits of a data config (``conf/data.yaml``).

    ntt-data                                   # every split of data=procedural
    ntt-data split=train data.num_train=500    # one split; only a changed split is rebuilt
    ntt-data data=scenarionet data.workers=1

Prints the data folder; a matching cache is reused, a mismatched one rebuilt (both logged).
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from ntt.cli.errors import ntt_main
from ntt.data.splits import SPLITS, dataset_dir, plain_config, split_plan
from ntt.data.storage import DEFAULT_SHARD_SIZE, ensure_split

log = logging.getLogger(__name__)


def data_folder(cfg: DictConfig) -> Path:
    """The cache folder of the run config's data set (``data.data_dir`` or the hashed default)."""
    data = plain_config(cfg.data)
    return Path(data["data_dir"]) if data.get("data_dir") else dataset_dir(data)


def chosen_splits(cfg: DictConfig) -> tuple[str, ...]:
    if cfg.split == "all":
        return SPLITS
    if cfg.split not in SPLITS:
        raise ValueError(f"split must be 'all' or one of {SPLITS}, got {cfg.split!r}")
    return (cfg.split,)


def build(cfg: DictConfig) -> Path:
    """Ensure every chosen split of ``cfg.data``; returns the data folder."""
    data = plain_config(cfg.data)
    folder = data_folder(cfg)
    for split in chosen_splits(cfg):
        manifest = ensure_split(
            split_plan(data, split),
            folder / split,
            workers=data.get("workers"),
            shard_size=data.get("shard_size") or DEFAULT_SHARD_SIZE,
            rebuild=bool(cfg.rebuild),
            progress=bool(cfg.progress),
        )
        log.info("%s: %d scenarios, %d samples", split, manifest["num_scenarios"], manifest["num_samples"])
    print(folder)
    return folder


@ntt_main("data")
def main(cfg: DictConfig) -> None:
    build(cfg)


if __name__ == "__main__":
    main()
