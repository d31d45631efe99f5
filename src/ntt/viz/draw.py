"""Drawing primitives shared by every BEV picture (Sample pictures, training callbacks, evaluation
figures): colours by class, box corners, the ego-frame -> picture mapping, the axes set-up and the
Agg canvas.

Pictures are drawn in the ego frame with **x (forward) up and y (left) to the left**: picture
coordinates are (-y, x) in meters, so the left of the car is on the left of the picture (the
raster convention of :mod:`ntt.frames`: row 0 = front edge, column 0 = left edge).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE
from ntt.vocabulary import BOUNDARY, CENTERLINE, CROSSING, DIVIDER, MAP_CLASSES

MAP_STYLE = {  # map_class -> (name, colour, line style)
    c: (MAP_CLASSES[c], colour, style)
    for c, colour, style in (
        (DIVIDER, "#e69f00", "-"),
        (BOUNDARY, "#d62728", "-"),
        (CROSSING, "#2ca02c", "-"),
        (CENTERLINE, "#1f77b4", "--"),
    )
}
AGENT_COLOURS = ("#1f4e9c", "#9467bd", "#17becf", "#7f7f7f")  # by AGENT_CLASSES index
EGO_COLOUR = "#2ca02c"
GT_FUTURE_COLOUR = "#00a000"
NAV_COLOUR = "#e377c2"
PICTURE_EXTENT = (-BEV_Y_RANGE[1], -BEV_Y_RANGE[0], *BEV_X_RANGE)  # imshow extent of a raster (l, r, b, t)


def box_corners(box: np.ndarray) -> np.ndarray:
    """Corners (4, 2) in the ego frame of a box (x, y, length, width, yaw)."""
    x, y, length, width, yaw = (float(v) for v in box[:5])
    local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
    c, s = np.cos(yaw), np.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def to_picture(xy: np.ndarray) -> np.ndarray:
    """Ego-frame points (..., 2) (x forward, y left) -> picture coordinates (..., 2) = (-y, x)."""
    xy = np.asarray(xy)
    return np.stack([-xy[..., 1], xy[..., 0]], axis=-1)


def plot_path(ax: Axes, xy: np.ndarray, *args, **kwargs):
    """``ax.plot`` of ego-frame points (N, 2) in picture coordinates; returns the Line2D."""
    p = to_picture(xy)
    return ax.plot(p[:, 0], p[:, 1], *args, **kwargs)[0]


def draw_box(ax: Axes, box: np.ndarray, **kwargs) -> Polygon:
    """Add the (x, y, length, width, yaw) box as a closed polygon (``Polygon`` kwargs)."""
    patch = Polygon(to_picture(box_corners(box)), closed=True, **kwargs)
    ax.add_patch(patch)
    return patch


def draw_map(ax: Axes, points: np.ndarray, classes: np.ndarray, **kwargs) -> list:
    """Map polylines (M, P, 2) coloured / styled by class (M,) (``MAP_STYLE``); returns the lines."""
    lines = []
    for pts, cls in zip(points, classes, strict=True):
        _, colour, style = MAP_STYLE[int(cls)]
        lines.append(plot_path(ax, pts, style, color=colour, **kwargs))
    return lines


def setup_bev_axes(ax: Axes, labels: bool = True) -> None:
    """The BEV range with equal aspect; axis labels say the orientation (x forward drawn up)."""
    ax.set_xlim(PICTURE_EXTENT[0], PICTURE_EXTENT[1])
    ax.set_ylim(PICTURE_EXTENT[2], PICTURE_EXTENT[3])
    ax.set_aspect("equal")
    if labels:
        ax.set_xlabel("-y (m; ego's left on the left)", fontsize=7)
        ax.set_ylabel("x (m; ego forward = up)", fontsize=7)
    ax.tick_params(labelsize=6)


def new_figure(figsize: tuple[float, float], dpi: int = 100, layout: str | None = None) -> Figure:
    """A Figure on its own Agg canvas (no pyplot: no global state, no backend switch); ``layout``
    as in ``Figure`` (e.g. ``"constrained"``)."""
    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def figure_to_array(fig: Figure) -> np.ndarray:
    """RGB uint8 (H, W, 3) of a figure (a pyplot figure is closed afterwards)."""
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    arr = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    if fig.canvas.manager is not None:  # created by pyplot: release it
        import matplotlib.pyplot as plt

        plt.close(fig)
    return arr


def sample_slice(batch: Mapping, i: int, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Sample ``i`` of a collated batch (torch or numpy) as numpy arrays (floats as float32), for
    ``keys`` (default: every array; name the keys when the mapping holds unbatched arrays such as
    the outputs' ``bev_xy``)."""
    out = {}
    for k, v in batch.items():
        if keys is not None and k not in keys:
            continue
        if hasattr(v, "detach"):
            v = v[i].detach().cpu()
            v = v.float() if v.is_floating_point() else v
            out[k] = v.numpy()
        elif isinstance(v, np.ndarray) and v.ndim > 0:
            out[k] = v[i]
    return out
