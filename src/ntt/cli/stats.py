"""``ntt-stats``: statistics of the built splits of a data config (``conf/data.yaml``).

    ntt-stats                       # every split of data=procedural (build them with ntt-data first)
    ntt-stats data=scenarionet split=test stats.out=results/

Prints a table and writes ``stats.json`` and ``stats.md`` (into ``stats.out``, default the data folder).
"""

from __future__ import annotations

import json
from pathlib import Path

from omegaconf import DictConfig
from rich.console import Console

from ntt.cli.data import chosen_splits, data_folder
from ntt.cli.errors import ntt_main
from ntt.data.stats import split_stats, stats_markdown, stats_table


def stats(cfg: DictConfig) -> list[dict]:
    """Compute, print and write the statistics of the chosen splits; returns them."""
    folder = data_folder(cfg)
    result = [split_stats(folder / split) for split in chosen_splits(cfg)]
    Console().print(stats_table(result, title=f"data set statistics: {folder}"))
    out = Path(cfg.stats.out) if cfg.stats.out else folder
    out.mkdir(parents=True, exist_ok=True)
    (out / "stats.json").write_text(json.dumps(result, indent=1))
    (out / "stats.md").write_text(f"# Statistics of {folder.name}\n\n" + stats_markdown(result))
    print(out / "stats.json")
    return result


@ntt_main("data")
def main(cfg: DictConfig) -> None:
    stats(cfg)


if __name__ == "__main__":
    main()
