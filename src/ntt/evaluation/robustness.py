"""The navigation-robustness sweep: test-time navigation-path errors vs planning quality.

The grid (:func:`perturbation_grid`) varies one error at a time — lateral bias, longitudinal
shift, dropped points, a wrong turn, the exit swap of the decision samples (the path through
another exit of the junction ahead) — around the clean path (every family starts at 0). Each
planner is evaluated on the same test samples for every perturbation
(:func:`ntt.evaluation.runner.evaluate`); :func:`plot_robustness` draws each metric against the
error size, one line per planner (mean over seeds, error bars = sample std). Heading error is
judged against the CLEAN path, so it measures how far a planner follows a wrong path.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

from ntt.evaluation.tables import format_cell, mean_std
from ntt.planning.nav_perturb import NavPerturbation

FAMILIES = {  # family -> (NavPerturbation field, x-axis label)
    "lateral": ("lateral_m", "lateral bias (m)"),
    "longitudinal": ("longitudinal_m", "longitudinal shift (m)"),
    "dropped": ("drop_points", "dropped points"),
    "wrong_turn": ("wrong_turn", "wrong turn (0 no, 1 yes)"),
    "exit_swap": ("exit_swap", "exit swap (0 no, 1 yes)"),
}
METRICS = {  # metric key (subset all) -> y-axis label
    "all/l2_stp3_avg": "L2 avg (m, stp3)",
    "all/col_box_avg": "collision avg (%, box)",
    "all/heading_err_deg": "heading error vs clean path (deg)",
    "all/exit_match": "route's exit taken (%, decision samples)",
    "all/exit_swap_follow": "swapped-in exit taken (%, decision samples)",
}


def perturbation_grid(
    lateral: Sequence[float] = (1.0, 2.0, 5.0, 10.0),
    longitudinal: Sequence[float] = (-10.0, -5.0, 5.0, 10.0),
    dropped: Sequence[int] = (2, 4, 6),
    wrong_turn: bool = True,
    exit_swap: bool = True,
    seed: int = 0,
) -> list[NavPerturbation]:
    """The clean path first, then one perturbation per listed value of each family."""
    clean = NavPerturbation(seed=seed)
    grid = [clean]
    grid += [replace(clean, lateral_m=float(v)) for v in lateral if v]
    grid += [replace(clean, longitudinal_m=float(v)) for v in longitudinal if v]
    grid += [replace(clean, drop_points=int(v)) for v in dropped if v]
    grid += [replace(clean, wrong_turn=True)] if wrong_turn else []
    grid += [replace(clean, exit_swap=True)] if exit_swap else []
    return grid


def family_of(p: NavPerturbation) -> tuple[str | None, float]:
    """(family, size) of a one-error perturbation; (None, 0.0) for the clean path."""
    active = [(f, float(getattr(p, field))) for f, (field, _) in FAMILIES.items() if getattr(p, field)]
    if len(active) > 1:
        raise ValueError(f"perturbation {p} varies more than one error")
    return active[0] if active else (None, 0.0)


def curves(records: Sequence[Mapping], metric: str) -> dict[str, dict[str, list[tuple[float, float, float]]]]:
    """planner -> family -> [(size, mean, std)] sorted by size, the clean value at size 0 of every
    family. ``records``: dicts with ``planner``, ``perturbation`` (NavPerturbation), ``metrics``."""
    values: dict[tuple[str, str | None, float], list[float]] = {}
    for r in records:
        fam, size = family_of(r["perturbation"])
        values.setdefault((r["planner"], fam, size), []).append(r["metrics"].get(metric, math.nan))
    out: dict[str, dict[str, list[tuple[float, float, float]]]] = {}
    for (planner, fam, size), v in values.items():
        mean, std, _ = mean_std(v)
        for f in FAMILIES if fam is None else (fam,):
            out.setdefault(planner, {}).setdefault(f, []).append(
                (size, mean, 0.0 if math.isnan(std) else std)
            )
    for fams in out.values():
        for pts in fams.values():
            pts.sort()
    return out


def plot_robustness(
    records: Sequence[Mapping], path: str | Path, metrics: Mapping[str, str] = METRICS
) -> Path:
    """A grid (metrics x families) of metric vs error size, one line per planner; saved as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(metrics), len(FAMILIES), figsize=(4 * len(FAMILIES), 3 * len(metrics)), squeeze=False
    )
    for row, (metric, ylabel) in enumerate(metrics.items()):
        for planner, fams in curves(records, metric).items():
            for col, fam in enumerate(FAMILIES):
                pts = fams.get(fam, [])
                if pts:
                    x, y, e = zip(*pts, strict=True)
                    axes[row, col].errorbar(x, y, yerr=e, marker="o", capsize=3, label=planner)
        for col, (_, xlabel) in enumerate(FAMILIES.values()):
            ax = axes[row, col]
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Navigation robustness: test-time path errors (mean ± std over seeds)")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def robustness_table(records: Sequence[Mapping], metric: str, digits: int = 2) -> str:
    """Markdown: planners x perturbations (by name) of ``metric`` (mean ± std over seeds)."""

    names = list(dict.fromkeys(r["perturbation"].name for r in records))
    planners = list(dict.fromkeys(r["planner"] for r in records))
    lines = ["| planner | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for planner in planners:
        cells = []
        for name in names:
            v = [
                r["metrics"].get(metric, math.nan)
                for r in records
                if r["planner"] == planner and r["perturbation"].name == name
            ]
            cells.append(format_cell(*mean_std(v), digits))
        lines.append(f"| {planner} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
