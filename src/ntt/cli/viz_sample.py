"""``ntt-viz-sample``: draw samples of the built splits to PNG (``conf/data.yaml``, ``viz`` keys).

ntt-viz-sample                          # viz.num samples of every split, evenly spaced
ntt-viz-sample split=test viz.num=4 viz.out=pictures/
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from ntt.cli.data import chosen_splits, data_folder
from ntt.cli.errors import ntt_main
from ntt.data.dataset import ShardDataset
from ntt.viz.sample import render_sample


def render(cfg: DictConfig) -> list[Path]:
    """Render ``viz.num`` samples per chosen split; returns the PNG paths."""
    if int(cfg.viz.num) < 1:
        raise ValueError(f"viz.num must be >= 1, got {cfg.viz.num}")
    folder = data_folder(cfg)
    out = Path(cfg.viz.out) if cfg.viz.out else folder / "viz"
    paths = []
    for split in chosen_splits(cfg):
        ds = ShardDataset(folder / split)
        picks = (
            np.unique(np.linspace(0, len(ds) - 1, int(cfg.viz.num)).round().astype(int)) if len(ds) else []
        )
        for i in picks:
            sample = ds[int(i)]
            paths.append(render_sample(sample, out / f"{split}_{i:06d}.png", title=f"{split} #{i}"))
    for p in paths:
        print(p)
    return paths


@ntt_main("data")
def main(cfg: DictConfig) -> None:
    render(cfg)


if __name__ == "__main__":
    main()
