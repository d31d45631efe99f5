"""Evaluation figures of the planner, BEV with x forward drawn up: one sample (:func:`plan_figure`),
the same sample under two planners with the same axes (:func:`side_by_side`) and a grid of chosen
samples, e.g. the worst ones (:func:`worst_grid`). Each axis is drawn by
:func:`ntt.viz.layers.draw_plan_figure` (the layers are listed there).

Titles give the per-sample L2 avg up to 3 s (ST-P3), the collision flag (see
:mod:`ntt.viz.selection`) and the command / turning tag, **LEAK (from the GT future): a label only**.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from torch import Tensor

from ntt.metrics.per_sample import sample_scores
from ntt.viz.draw import (
    AGENT_COLOURS,
    EGO_COLOUR,
    GT_FUTURE_COLOUR,
    MAP_STYLE,
    NAV_COLOUR,
    new_figure,
    setup_bev_axes,
)
from ntt.viz.layers import STEP_S, draw_plan_figure
from ntt.viz.selection import one_sample
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH, command_name

__all__ = ["draw_plan_figure", "plan_figure", "side_by_side", "worst_grid", "sample_title"]


def sample_title(
    batch: Mapping[str, Tensor],
    outputs: Mapping[str, Tensor],
    i: int,
    ego_length=EGO_LENGTH,
    ego_width=EGO_WIDTH,
) -> str:
    """Per-sample L2 avg up to 3 s (ST-P3), collision flag and the LEAK command / turning tag."""
    parts = []
    if "plan" in outputs:
        s = sample_scores(outputs["plan"][i : i + 1], one_sample(batch, i), ego_length, ego_width)
        if s["full"][0]:
            hits = STEP_S * (1 + np.flatnonzero(s["hit_steps"][0].cpu().numpy()))
            col = f"COLLISION@{','.join(f'{t:g}' for t in hits)} s" if len(hits) else "no collision"
            parts += [f"L2≤3s {s['l2'][0].item():.2f} m (stp3 avg)", col]
        else:
            parts.append("future < 3 s: not scored")
    if "command" in batch:  # LEAK (from GT future): a label only
        turning = ", turning" if "turning" in batch and bool(batch["turning"][i]) else ""
        parts.append(f"[LEAK] {command_name(int(batch['command'][i]))}{turning}")
    return " | ".join(parts)


def _sample_tag(batch: Mapping[str, Tensor], i: int, title: str | None) -> str:
    meta = f"scn {int(batch['meta'][i, 0])} step {int(batch['meta'][i, 1])}" if "meta" in batch else ""
    return " | ".join(p for p in (title, meta) if p)


def plan_figure(
    batch: Mapping[str, Tensor],
    outputs: Mapping[str, Tensor],
    i: int,
    title: str | None = None,
    ego_size: tuple[float, float] = (EGO_LENGTH, EGO_WIDTH),
    **style,
) -> Figure:
    """One sample (``style``: :func:`draw_plan_figure` keywords), titled ``title`` + its scores."""
    fig = new_figure((5.4, 9.4), layout="constrained")
    ax = fig.subplots()
    art = draw_plan_figure(ax, batch, outputs, i, ego_size=ego_size, **style)
    ax.set_title(_sample_tag(batch, i, title) + "\n" + sample_title(batch, outputs, i, *ego_size), fontsize=7)
    _finish(fig, [ax], art)
    if "candidates" in art:
        fig.colorbar(art["candidates"], ax=ax, location="bottom", shrink=0.7, aspect=30).set_label(
            "target probability", size=7
        )
    return fig


def side_by_side(
    batch: Mapping[str, Tensor],
    outputs_a: Mapping[str, Tensor],
    outputs_b: Mapping[str, Tensor],
    i: int,
    names: Sequence[str] = ("A", "B"),
    title: str | None = None,
    ego_size: tuple[float, float] = (EGO_LENGTH, EGO_WIDTH),
    **style,
) -> Figure:
    """The same sample under two planners (same axes limits), each titled with its scores."""
    if len(names) != 2:
        raise ValueError(f"side_by_side needs two names, got {list(names)}")
    fig = new_figure((9.0, 8.8), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    arts = []
    for ax, out, name in zip(axes, (outputs_a, outputs_b), names, strict=True):
        arts.append(draw_plan_figure(ax, batch, out, i, ego_size=ego_size, **style))
        ax.set_title(f"{name}\n{sample_title(batch, out, i, *ego_size)}", fontsize=7)
        ax.label_outer()
    fig.suptitle(_sample_tag(batch, i, title), fontsize=8)
    _finish(fig, list(axes), {k: v for a in arts for k, v in a.items()})
    return fig


def worst_grid(
    batch: Mapping[str, Tensor],
    outputs: Mapping[str, Tensor],
    indices: Sequence[int],
    title: str,
    ncols: int = 3,
    ego_size: tuple[float, float] = (EGO_LENGTH, EGO_WIDTH),
    **style,
) -> Figure:
    """Grid of the samples of ``batch`` / ``outputs`` (gathered: sample ``j`` is dataset sample
    ``indices[j]``), worst first; an empty selection gives a single "no sample" panel."""
    n = len(indices)
    rows, cols = max(1, math.ceil(n / ncols)), max(1, min(ncols, n))
    fig = new_figure((3.3 * cols + 0.8, 6.2 * rows + 1.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
    arts = {}
    if n == 0:
        setup_bev_axes(axes[0])
        axes[0].text(0, 0, "no sample", ha="center", va="center")
    for j, ax in enumerate(axes[:n]):
        arts.update(draw_plan_figure(ax, batch, outputs, j, ego_size=ego_size, **style))
        label = f"#{int(indices[j])} " + _sample_tag(batch, j, None)
        ax.set_title(label + "\n" + sample_title(batch, outputs, j, *ego_size), fontsize=6)
        ax.label_outer()
    for ax in axes[max(n, 1) :]:
        ax.set_axis_off()
    fig.suptitle(title, fontsize=9)
    _finish(fig, list(axes), arts)
    return fig


def _finish(fig: Figure, axes: list[Axes], art: dict) -> None:
    """Legend of the layers present (below the axes) and the plan-time colourbar."""
    fig.legend(handles=_legend(art), loc="outside lower center", ncol=4, fontsize=6, frameon=False)
    if "plan" in art:
        bar = fig.colorbar(art["plan"], ax=axes, fraction=0.03, pad=0.01)
        bar.set_label("plan time (s)", size=7)


def _legend(art: dict) -> list[Line2D]:
    handles = [Line2D([], [], color=c, ls=st, label=n) for n, c, st in MAP_STYLE.values()]
    handles += [
        Line2D([], [], color=c, lw=w, alpha=a, label=lbl)
        for key, c, w, a, lbl in (
            ("gt_map", "0.3", 2.5, 0.3, "GT map (wide)"),
            ("map", "0.3", 1.1, 1.0, "decoded map (thin)"),
        )
        if key in art
    ]
    handles += [
        Line2D([], [], color="0.45", marker="s", mfc="none", ls="", label="GT agents (future dotted)"),
        Line2D([], [], color=AGENT_COLOURS[0], marker="s", ls="-", lw=0.9, label="detected + modes"),
        Line2D([], [], color=NAV_COLOUR, marker="o", mfc="none", label="navigation path"),
        Line2D([], [], color=GT_FUTURE_COLOUR, marker="o", label="GT future"),
        Line2D([], [], color=EGO_COLOUR, marker="s", ls="", mec="k", label="ego"),
    ]
    optional = {  # layer -> its legend entry, shown when the layer is drawn
        "plan": Line2D([], [], color="#cc4778", marker="o", mec="k", label="plan (colour = time)"),
        "collisions": Line2D([], [], color="red", marker="x", mew=2, ls="", label="plan collides (GT agent)"),
        "agents_at_collision": Line2D([], [], color="red", ls="--", label="GT agent hit (1st collision)"),
        "candidates": Line2D(
            [], [], color="#21918c", marker="s", ls="", label="top-k targets (shade = prob.)"
        ),
        "target_point": Line2D([], [], color="gold", marker="*", ms=9, mec="k", ls="", label="target point"),
    }
    handles += [h for key, h in optional.items() if key in art]
    return handles
