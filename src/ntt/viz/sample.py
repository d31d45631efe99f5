"""A BEV picture of one Sample (matplotlib's Agg canvas): what the model sees and what it must output.

Drawn in the ego frame with **x up and y left** (the raster convention: the ego faces up, the
left of the car is on the left of the picture); picture axes are (-y, x) in meters.

Layers: the raster channels as background (drivable grey, crossings pale green, dividers and
boundaries dark, agent occupancy tinted light -> dark blue from t0 - 1.5 s to t0), the map
elements by class (centerlines dashed), agent boxes with their futures, the ego box, the ego's
past (grey) and ground-truth future (green), and the navigation path (magenta points + line).

A sample with camera images (``cam_images``, :mod:`ntt.sample.cameras`) shows the six beside the
BEV in the nuScenes layout (:data:`CAMERA_LAYOUT`): the front cameras above, the back ones below,
the left cameras on the left of each row.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.gridspec import SubplotSpec
from matplotlib.lines import Line2D

from ntt.camera_rig import CAMERAS
from ntt.viz.draw import (  # noqa: F401  (MAP_STYLE, AGENT_COLOURS, box_corners re-exported)
    AGENT_COLOURS,
    EGO_COLOUR,
    GT_FUTURE_COLOUR,
    MAP_STYLE,
    NAV_COLOUR,
    PICTURE_EXTENT,
    box_corners,
    draw_box,
    draw_map,
    new_figure,
    plot_path,
    setup_bev_axes,
)
from ntt.vocabulary import AGENT_CLASSES, command_name

OCCUPANCY_TINTS = np.array([[0.70, 0.80, 0.95], [0.50, 0.65, 0.90], [0.30, 0.45, 0.80], [0.10, 0.20, 0.60]])
CAMERA_LAYOUT = (  # rows of the camera panel
    ("CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT"),
    ("CAM_BACK_LEFT", "CAM_BACK", "CAM_BACK_RIGHT"),
)


def render_sample(sample: dict, path: str | Path, title: str | None = None, dpi: int = 110) -> Path:
    """Draw ``sample`` (a Sample dict, numpy or torch; padded keys are cut by ``map_mask`` /
    ``agent_mask`` where present) to the PNG ``path``; returns the path. ``title`` is put before
    the default title (scenario, step, speed, command)."""
    fig = sample_figure(sample, title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def sample_figure(sample: dict, title: str | None = None) -> Figure:
    """The figure of :func:`render_sample`: the BEV axes, and with ``cam_images`` the six camera
    images to its right (:data:`CAMERA_LAYOUT`)."""
    s = {k: np.asarray(v.detach().cpu() if hasattr(v, "detach") else v) for k, v in sample.items()}
    if "cam_images" in s:  # the BEV in the first column, the cameras in the middle rows of the next three
        fig = new_figure(figsize=(4.8 + 9.6, 8.6))
        grid = fig.add_gridspec(4, 4, width_ratios=(4.8, 3.2, 3.2, 3.2))
        ax = fig.add_subplot(grid[:, 0])
        draw_cameras(fig, grid[1:3, 1:], s["cam_images"])
    else:
        fig = new_figure(figsize=(4.8, 8.6))
        ax = fig.subplots()
    if "raster" in s:
        ax.imshow(raster_rgb(s["raster"]), extent=PICTURE_EXTENT, origin="upper")
    keep_map = s.get("map_mask", np.ones(len(s["map_class"]), bool))
    draw_map(ax, s["map_points"][keep_map], s["map_class"][keep_map], lw=1.3, alpha=0.9)
    keep = s.get("agent_mask", np.ones(len(s["agent_class"]), bool))
    for box, cls, fut, fmask in zip(
        s["agent_box"][keep],
        s["agent_class"][keep],
        s["agent_future"][keep],
        s["agent_future_mask"][keep],
        strict=True,
    ):
        colour = AGENT_COLOURS[int(cls)]
        draw_box(ax, box, fc=colour, ec="black", lw=0.5, alpha=0.75)
        plot_path(ax, fut[fmask.astype(bool)], ".-", color=colour, ms=2.5, lw=0.8)
    draw_box(ax, np.array([0.0, 0.0, *s["ego_size"], 0.0]), fc=EGO_COLOUR, ec="black", lw=0.8)
    plot_path(ax, s["ego_history"], "o-", color="0.35", ms=3, lw=1.2)
    plot_path(
        ax, s["ego_future"][s["ego_future_mask"].astype(bool)], "o-", color=GT_FUTURE_COLOUR, ms=3.5, lw=1.8
    )
    plot_path(ax, s["nav_path"], "-", color=NAV_COLOUR, lw=1.2)
    plot_path(ax, s["nav_path"], "o", color=NAV_COLOUR, ms=3, mfc="none")
    setup_bev_axes(ax)
    ax.set_title(" | ".join(p for p in (title, _default_title(s)) if p), fontsize=7)
    fig.legend(handles=_legend(), loc="lower center", ncol=4, fontsize=6, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def draw_cameras(fig: Figure, cells: SubplotSpec, images: np.ndarray) -> None:
    """The six camera images (6, 3, H, W) (uint8 RGB, :data:`ntt.camera_rig.CAMERAS` order) in the
    figure's ``cells`` (2 x 3 of its grid), laid out as :data:`CAMERA_LAYOUT`, titled."""
    grid = cells.subgridspec(len(CAMERA_LAYOUT), len(CAMERA_LAYOUT[0]))
    for r, row in enumerate(CAMERA_LAYOUT):
        for c, channel in enumerate(row):
            ax = fig.add_subplot(grid[r, c])
            ax.imshow(images[CAMERAS.index(channel)].transpose(1, 2, 0), interpolation="nearest")
            ax.set_title(channel, fontsize=7)
            ax.set_axis_off()


def raster_rgb(raster: np.ndarray) -> np.ndarray:
    """The (8, H, W) raster (uint8 0..255 or float 0..1) as an (H, W, 3) float RGB picture."""
    r = raster.astype(np.float32) / (255.0 if raster.dtype == np.uint8 else 1.0)
    img = np.ones((*r.shape[1:], 3), np.float32)
    layers = [
        (r[0], (0.80, 0.80, 0.80)),  # drivable
        (r[3], (0.75, 0.90, 0.75)),  # crossings
        (r[1], (0.45, 0.45, 0.45)),  # dividers
        (r[2], (0.15, 0.15, 0.15)),  # boundaries
        *[(r[4 + k], tuple(OCCUPANCY_TINTS[k])) for k in range(4)],  # agents, oldest first
    ]
    for alpha, colour in layers:
        img = img * (1.0 - alpha[..., None]) + alpha[..., None] * np.asarray(colour, np.float32)
    return img


def _default_title(s: dict) -> str:
    parts = []
    if "meta" in s:
        parts.append(f"scenario {int(s['meta'][0])} step {int(s['meta'][1])}")
    if "ego_status" in s:
        parts.append(f"v {float(s['ego_status'][0]):.1f} m/s")
    if "command" in s:
        turning = " turning" if "turning" in s and bool(s["turning"]) else ""
        parts.append(f"[LEAK] {command_name(int(s['command']))}{turning}")
    return " | ".join(parts)


def _legend() -> list[Line2D]:
    handles = [Line2D([], [], color=c, ls=st, label=n) for n, c, st in MAP_STYLE.values()]
    handles += [
        Line2D([], [], color=c, marker="s", ls="", label=n)
        for n, c in zip(AGENT_CLASSES, AGENT_COLOURS, strict=True)
    ]
    handles += [
        Line2D([], [], color="0.35", marker="o", label="ego past"),
        Line2D([], [], color=GT_FUTURE_COLOUR, marker="o", label="ego future (GT)"),
        Line2D([], [], color=NAV_COLOUR, marker="o", mfc="none", label="navigation path"),
    ]
    return handles
