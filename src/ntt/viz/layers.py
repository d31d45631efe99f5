"""The layers of one planning picture (like Figure 4 of the NTT paper) on a matplotlib axis, BEV
with x forward drawn up (:mod:`ntt.viz.draw`).

Bottom to top: the GT drivable area (raster channel 0, light grey); the GT map (wide, faint) and
the decoded map above ``score`` (thin), by class (centerlines dashed); GT agents (grey outlines)
with their futures (grey, dotted); detected agents above ``score`` (filled by class) with their
``num_modes`` likeliest motion modes (opacity = mode probability); the navigation path (magenta,
with its points); the GT future (green); every valid target candidate (grey dots) and the
``top_k`` likeliest shaded by probability (squares, per sample) with the chosen target point
(star); the ego box; the plan coloured along its 6 steps (0.5 .. 3 s), its colliding waypoints
crossed in red with the GT agents it hits at the first of them (red, dashed).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from torch import Tensor

from ntt.metrics.per_sample import sample_scores
from ntt.model.planner.base import class_probabilities
from ntt.viz.draw import (
    AGENT_COLOURS,
    EGO_COLOUR,
    GT_FUTURE_COLOUR,
    NAV_COLOUR,
    PICTURE_EXTENT,
    draw_box,
    draw_map,
    plot_path,
    sample_slice,
    setup_bev_axes,
    to_picture,
)
from ntt.viz.selection import agent_hits, one_sample
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH

BATCH_KEYS = ("raster", "map_points", "map_class", "map_mask", "agent_box", "agent_mask")
BATCH_KEYS += ("agent_future", "agent_future_mask", "ego_future", "ego_future_mask", "nav_path", "ego_size")
OUTPUT_KEYS = ("map_logits", "map_points", "agent_logits", "agent_box", "motion_modes", "motion_scores")
OUTPUT_KEYS += ("plan", "target_candidates", "target_logits", "target_mask", "target_point")
MAP_SOURCES = ("gt", "pred", "both")
AGENT_KEYS = ("agent_box", "agent_future", "agent_future_mask")  # a GT agent's box and future
PLAN_CMAP, TARGET_CMAP = "plasma", "viridis"
STEP_S = 0.5  # key-frame spacing of the plan
PLAN_NORM = Normalize(0.0, 3.0)  # plan colours: time (s) from t0 to 3 s


def top_candidates(logits: np.ndarray, mask: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(indices (k',), probabilities (N_t,)) of the ``k`` likeliest valid candidates, likeliest
    first (k' = min(k, number valid)); probabilities are the softmax over the valid candidates
    (0 for invalid ones)."""
    mask = np.asarray(mask, bool)
    z = np.where(mask, logits, -np.inf)
    prob = np.zeros_like(z, dtype=np.float64)
    if mask.any():
        e = np.exp(z[mask] - z[mask].max())
        prob[mask] = e / e.sum()
    order = np.argsort(-np.where(mask, prob, -1.0), kind="stable")
    return order[: min(k, int(mask.sum()))], prob


def draw_plan_figure(
    ax: Axes,
    batch: Mapping[str, Tensor],
    outputs: Mapping[str, Tensor],
    i: int,
    score: float = 0.5,
    top_k: int = 10,
    num_modes: int = 3,
    map_source: str = "both",
    ego_size: tuple[float, float] = (EGO_LENGTH, EGO_WIDTH),
) -> dict:
    """Draw sample ``i`` of ``batch`` / ``outputs`` (the collated batch and model-output contracts;
    any output key may be absent) on ``ax``. ``score``: class-probability threshold of decoded map
    elements and agents; ``top_k`` target candidates shaded; ``num_modes`` motion modes per agent;
    ``map_source``: ``gt``, ``pred`` or ``both`` maps; plan waypoints whose ``ego_size`` (length,
    width) box hits a GT agent at a counted step are crossed in red (:func:`sample_scores`).
    Returns the main artists by layer name (``plan``, ``collisions``, ``candidates``,
    ``target_point``, ``gt_future``, ``nav_path``, ...)."""
    if map_source not in MAP_SOURCES:
        raise ValueError(f"map_source must be one of {MAP_SOURCES}, got {map_source!r}")
    b, o = sample_slice(batch, i, BATCH_KEYS), sample_slice(outputs, i, OUTPUT_KEYS)
    art: dict = {}
    if "raster" in b:  # channel 0: the GT drivable area (no sensor noise)
        img = 1.0 - 0.13 * np.clip(b["raster"][0], 0.0, 1.0)[..., None].repeat(3, -1)
        art["drivable"] = ax.imshow(img, extent=PICTURE_EXTENT, origin="upper", zorder=0)
    both = map_source == "both"
    if map_source != "pred":
        keep = b["map_mask"].astype(bool)
        w, a = (2.5, 0.25) if both else (1.3, 0.9)
        art["gt_map"] = draw_map(ax, b["map_points"][keep], b["map_class"][keep], lw=w, alpha=a, zorder=1)
    if map_source != "gt" and "map_logits" in o:
        p = class_probabilities(torch.from_numpy(o["map_logits"])).numpy()
        keep = p.max(-1) >= score
        art["map"] = draw_map(ax, o["map_points"][keep], p.argmax(-1)[keep], lw=1.1, zorder=2)
    gt_agents = b["agent_mask"].astype(bool)
    art["gt_agents"] = [
        draw_box(ax, box, fill=False, ec="0.45", lw=0.8, alpha=0.7, zorder=3)
        for box in b["agent_box"][gt_agents]
    ]
    art["gt_agent_futures"] = [
        plot_path(ax, np.concatenate([box[None, :2], fut[ok, :2]]), ":", color="0.3", lw=1.1, zorder=3)
        for box, fut, ok in zip(
            b["agent_box"][gt_agents],
            b["agent_future"][gt_agents],
            b["agent_future_mask"][gt_agents],
            strict=True,
        )
    ]
    if "agent_logits" in o:
        art["agents"], art["modes"] = _draw_agents(ax, o, score, num_modes)
    nav = b["nav_path"]
    art["nav_path"] = plot_path(ax, nav, "-o", color=NAV_COLOUR, lw=1.2, ms=3, mfc="none", zorder=4)
    fut = np.concatenate([[[0.0, 0.0]], b["ego_future"][b["ego_future_mask"].astype(bool), :2]])
    art["gt_future"] = plot_path(ax, fut, "o-", color=GT_FUTURE_COLOUR, lw=1.8, ms=3.5, zorder=5)
    if "target_candidates" in o:
        art.update(_draw_targets(ax, o, top_k))
    art["ego"] = draw_box(
        ax, np.array([0.0, 0.0, *b["ego_size"], 0.0]), fc=EGO_COLOUR, ec="k", lw=0.8, zorder=6
    )
    if "plan" in o:
        plan = np.concatenate([[[0.0, 0.0]], o["plan"][:, :2]])
        pic = to_picture(plan)
        times = STEP_S * np.arange(len(plan))
        seg = LineCollection(
            np.stack([pic[:-1], pic[1:]], 1), cmap=PLAN_CMAP, norm=PLAN_NORM, lw=2.0, zorder=8
        )
        seg.set_array(times[1:])
        ax.add_collection(seg)
        art["plan"] = ax.scatter(
            *pic[1:].T, c=times[1:], cmap=PLAN_CMAP, norm=PLAN_NORM, s=18, ec="k", lw=0.5, zorder=9
        )
        one, plan_i = one_sample(batch, i), outputs["plan"][i : i + 1]
        hit = sample_scores(plan_i, one, *ego_size)["hit_steps"][0].cpu().numpy()
        art["collisions"] = ax.scatter(*pic[1:][hit].T, marker="x", s=60, color="red", lw=2, zorder=10)
        if hit.any():  # the GT agents hit at the first colliding step, there (red, dashed)
            t = int(np.argmax(hit))
            hit_agents = np.flatnonzero(agent_hits(plan_i, one, *ego_size)[:, t].cpu().numpy())
            art["agents_at_collision"] = [
                draw_box(ax, np.array([*f[t, :2], *box[2:4], f[t, 2]]), fill=False, ec="red", ls="--", lw=1.0)
                for box, f in zip(b["agent_box"][hit_agents], b["agent_future"][hit_agents], strict=True)
            ]
    setup_bev_axes(ax)
    return art


def _draw_agents(ax: Axes, o: dict, score: float, num_modes: int) -> tuple[list, list]:
    """Decoded agent boxes above ``score`` and their likeliest motion modes (alpha = probability)."""
    probs = class_probabilities(torch.from_numpy(o["agent_logits"])).numpy()
    boxes, modes = [], []
    for q in np.flatnonzero(probs.max(-1) >= score):
        colour = AGENT_COLOURS[int(probs[q].argmax())]
        boxes.append(draw_box(ax, o["agent_box"][q], fc=colour, ec="k", lw=0.5, alpha=0.7, zorder=3))
        if "motion_modes" not in o:
            continue
        mode_p = torch.from_numpy(o["motion_scores"][q]).softmax(-1).numpy()
        for m in np.argsort(-mode_p)[:num_modes]:
            path = np.concatenate([o["agent_box"][q, None, :2], o["motion_modes"][q, m]])
            alpha = float(np.clip(mode_p[m], 0.15, 1.0))
            modes.append(plot_path(ax, path, "-", color=colour, lw=0.9, alpha=alpha, zorder=3))
    return boxes, modes


def _draw_targets(ax: Axes, o: dict, top_k: int) -> dict:
    """Every valid candidate (grey dots), the ``top_k`` likeliest shaded by probability (viridis,
    0 .. the sample's maximum) and the chosen target point (star)."""
    mask = o["target_mask"].astype(bool)
    top, prob = top_candidates(o["target_logits"], mask, top_k)
    cand = to_picture(o["target_candidates"])
    out = {"all_candidates": ax.scatter(*cand[mask].T, s=2, color="0.55", alpha=0.5, lw=0, zorder=6)}
    vmax = float(prob[top].max()) if len(top) else 1.0
    out["candidates"] = ax.scatter(
        *cand[top].T,
        c=prob[top],
        cmap=TARGET_CMAP,
        vmin=0.0,
        vmax=vmax,
        marker="s",
        s=16,
        ec="k",
        lw=0.3,
        zorder=7,
    )
    if "target_point" in o:
        out["target_point"] = ax.scatter(
            *to_picture(o["target_point"]), marker="*", s=150, color="gold", ec="k", lw=0.7, zorder=10
        )
    return out
