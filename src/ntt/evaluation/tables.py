"""Results tables: metrics of several runs (seeds) per planner -> mean +- std Markdown tables.

A run's metrics are a flat dict ``<subset>/<metric> -> float`` (:class:`~ntt.metrics.suite.EvalSuite`
keys). Over the seeds of a planner every cell is ``mean ± std`` with the **sample** standard
deviation (ddof = 1); a planner with a single run (the rule-based ones, which have no seed) shows
the value alone. NaN values (nothing counted, e.g. target metrics of a planner without a target)
are left out of the mean; a cell with no value shows ``–``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

Runs = Mapping[str, Sequence[Mapping[str, float]]]  # planner -> one metrics dict per seed


@dataclass(frozen=True)
class Column:
    """One table column: the metric key (without the subset), its header and, optionally, the
    subset it reads (None: the table's subset) and its decimals (None: the table's)."""

    key: str
    header: str
    subset: str | None = None
    digits: int | None = None


def horizon_columns(metric: str, name: str, unit: str) -> list[Column]:
    """The 1 s / 2 s / 3 s / avg columns of a horizon metric, e.g. ``l2_stp3`` -> ``l2_stp3_1s`` ..."""
    return [Column(f"{metric}_{t}", f"{name} {t} ({unit})") for t in ("1s", "2s", "3s", "avg")]


def mean_std(values: Sequence[float]) -> tuple[float, float, int]:
    """(mean, sample std (ddof 1; NaN for one value), count) of the finite values."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan, int(v.size)


def format_cell(mean: float, std: float, n: int, digits: int) -> str:
    """``mean ± std`` (``mean`` for one value, ``–`` for none)."""
    if n == 0:
        return "–"
    if n == 1 or not math.isfinite(std):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def markdown_table(
    runs: Runs, columns: Sequence[Column], subset: str = "all", digits: int = 2, first: str = "planner"
) -> str:
    """A Markdown table: one row per planner of ``runs`` (in order), one column per ``columns``,
    cells ``mean ± std`` over the planner's runs of ``<subset>/<key>`` (the column's own subset
    where it names one); a last column gives the number of runs (seeds)."""
    head = f"| {first} | " + " | ".join(c.header for c in columns) + " | runs |"
    lines = [head, "|---" * (len(columns) + 2) + "|"]
    for planner, metrics in runs.items():
        cells = [
            format_cell(
                *mean_std([m.get(f"{c.subset or subset}/{c.key}", math.nan) for m in metrics]),
                digits if c.digits is None else c.digits,
            )
            for c in columns
        ]
        lines.append(f"| {planner} | " + " | ".join(cells) + f" | {len(metrics)} |")
    return "\n".join(lines) + "\n"


def subset_table(runs: Runs, key: str, subsets: Sequence[str], digits: int = 2) -> str:
    """Planners x subsets for one metric ``key``; headers carry each subset's sample count."""

    def header(s: str) -> str:
        n = mean_std([m.get(f"{s}/n", math.nan) for ms in runs.values() for m in ms])[0]
        return f"{s} (n={n:.0f})" if math.isfinite(n) else s

    return markdown_table(runs, [Column(key, header(s), subset=s) for s in subsets], digits=digits)


def write_long_csv(path: str | Path, records: Sequence[Mapping[str, object]]) -> Path:
    """Every raw value, one row per (run identity..., metric): ``records`` are dicts with identity
    keys plus ``metrics`` (a flat dict); the CSV has the identity columns + ``metric`` + ``value``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ident = [k for k in (records[0] if records else {}) if k != "metrics"]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*ident, "metric", "value"])
        for r in records:
            for k, v in sorted(r["metrics"].items()):
                w.writerow([*(r[i] for i in ident), k, repr(float(v))])
    return path
