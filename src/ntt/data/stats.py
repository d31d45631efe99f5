"""Statistics of a built split, read straight from its shards (numpy only, no per-sample loop).

Per split: scenarios, samples, the fraction of turning samples and the command histogram
(**both LEAK: from the ground-truth future**; here they only describe the data), the fraction of
decision samples (from the route, the lane graph and the ego's past) and their mean number of
exits, agents and map
elements per sample (mean / p50 / p95), ego speed (mean / p95, m/s, from the ego status) and the
navigation-path error applied (mean |lateral bias|, |longitudinal shift|, RMS jitter, m).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from rich.table import Table

from ntt.data.shards import offsets_key, open_shard
from ntt.data.storage import read_manifest, verify_split
from ntt.vocabulary import COMMANDS

NAV_ERRORS = ("lateral_bias", "shift", "jitter")  # Sample.nav_error components (m)


def split_stats(split_dir: str | Path, verify: bool = True) -> dict:
    """The statistics (a JSON-able dict) of the split at ``split_dir``."""
    split_dir = Path(split_dir)
    manifest = read_manifest(split_dir)
    if verify:
        verify_split(split_dir, manifest)
    shards = [open_shard(split_dir / s["file"], manifest["keys"]) for s in manifest["shards"]]

    def column(key: str) -> np.ndarray:
        return np.concatenate([s[key] for s in shards]) if shards else np.zeros(0)

    def counts(group: str) -> np.ndarray:
        return np.concatenate([np.diff(s[offsets_key(group)]) for s in shards]) if shards else np.zeros(0)

    command = column("command")
    nav_error = column("nav_error").reshape(-1, len(NAV_ERRORS))
    return {
        "split": manifest.get("split", split_dir.name),
        "scenarios": manifest["num_scenarios"],
        "samples": manifest["num_samples"],
        "turning_fraction": _mean(column("turning")),
        "decision_fraction": _mean(column("decision")),
        "exits_per_decision_sample": _mean(counts("exit")[column("decision").astype(bool)]),
        "commands": {name: int(np.sum(command == c)) for c, name in enumerate(COMMANDS)},
        "agents_per_sample": _summary(counts("agent"), (50, 95)),
        "map_elements_per_sample": _summary(counts("map"), (50, 95)),
        "ego_speed": _summary(column("ego_status").reshape(-1, 3)[:, 0], (95,)),
        "nav_error_mean_abs": {n: _mean(np.abs(nav_error[:, i])) for i, n in enumerate(NAV_ERRORS)},
        "skipped": len(manifest.get("skipped", [])),
    }


def _mean(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if len(x) else None


def _summary(x: np.ndarray, percentiles: Sequence[int]) -> dict[str, float | None]:
    out = {"mean": _mean(x)}
    for p in percentiles:
        out[f"p{p}"] = float(np.percentile(x, p)) if len(x) else None
    return out


def stats_rows(stats: Sequence[dict]) -> tuple[list[str], list[list[str]]]:
    """(header, rows): one row per statistic, one column per split, values formatted."""
    rows = []
    for label, get in (
        ("scenarios", lambda s: s["scenarios"]),
        ("samples", lambda s: s["samples"]),
        ("turning fraction (LEAK: GT future)", lambda s: s["turning_fraction"]),
        ("decision fraction", lambda s: s["decision_fraction"]),
        ("exits / decision sample", lambda s: s["exits_per_decision_sample"]),
        *[(f"command {n} (LEAK: GT future)", lambda s, n=n: s["commands"][n]) for n in COMMANDS],
        *[(f"agents / sample {k}", lambda s, k=k: s["agents_per_sample"][k]) for k in ("mean", "p50", "p95")],
        *[(f"map elements / sample {k}", lambda s, k=k: s["map_elements_per_sample"][k])
          for k in ("mean", "p50", "p95")],
        *[(f"ego speed {k} (m/s)", lambda s, k=k: s["ego_speed"][k]) for k in ("mean", "p95")],
        *[(f"nav error |{n}| mean (m)", lambda s, n=n: s["nav_error_mean_abs"][n]) for n in NAV_ERRORS],
        ("skipped scenarios", lambda s: s["skipped"]),
    ):  # fmt: skip
        rows.append([label, *(_fmt(get(s)) for s in stats)])
    return ["statistic", *(s["split"] for s in stats)], rows


def stats_table(stats: Sequence[dict], title: str = "data set statistics") -> Table:
    header, rows = stats_rows(stats)
    table = Table(title=title)
    for i, h in enumerate(header):
        table.add_column(h, justify="left" if i == 0 else "right")
    for row in rows:
        table.add_row(*row)
    return table


def stats_markdown(stats: Sequence[dict]) -> str:
    header, rows = stats_rows(stats)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _fmt(v: float | int | None) -> str:
    if v is None:
        return "-"
    return str(v) if isinstance(v, int) else f"{v:.3f}"
