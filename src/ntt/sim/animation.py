"""Animated GIFs of simulated drives: a bird's-eye view, north up (global frame, x east drawn right,
y north drawn up, equal aspect), that follows the simulated ego.

Layers, bottom to top: the drivable area (light grey), crossings (green, faint fill), boundaries
(red), dividers (orange; dashed where the divider is dashed), the route polyline (magenta, dashed),
the agents as oriented boxes filled by class (:data:`ntt.viz.draw.AGENT_COLOURS`; edged red while
the ego box overlaps them), the expert's logged box (green dashed outline: the deviation from the
log), the ego's driven trail, the ego box (filled, :data:`~ntt.viz.draw.EGO_COLOUR`), the latest
plan made at or before the frame's step (from the ego's position where it was made, through its
waypoints), its target candidates (grey dots) and chosen target (gold star), and a status line:
time, speed, distance to the logged box and ``collision (<class>)`` while the ego box overlaps an
agent box (separating axes, :mod:`ntt.scenario.procedural.boxes`; every overlap, not nuPlan's
at-fault rule of :mod:`ntt.sim.metrics`).

The map is drawn once, clipped to the drive's bounding box plus half the view; each frame moves
the dynamic artists and the view, and :class:`matplotlib.animation.PillowWriter` renders it (Agg,
no display). The title and the legend are rendered once; frames are reduced to 256 colours by fast
octree. A 200-step drive with 125 agents renders in about 3 s (every=2) on one core.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from PIL import Image

from ntt.frames import from_ego
from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.sim.metrics.drive import Drive
from ntt.viz.draw import AGENT_COLOURS, EGO_COLOUR, GT_FUTURE_COLOUR, MAP_STYLE, NAV_COLOUR, new_figure
from ntt.vocabulary import AGENT_CLASSES, BOUNDARY, CROSSING, DIVIDER

PLAN_COLOUR = "#cc4778"
DRIVABLE_GREY = "0.87"
FIG_SIZE = (5.0, 5.8)  # inches; the axes below are square in inches (equal aspect, square view)
AXES_RECT = (0.1, 0.16, 0.86, 0.86 * FIG_SIZE[0] / FIG_SIZE[1])  # left, bottom, width, height


@dataclass(frozen=True)
class AnimationConfig:
    """fps: frames per second of the GIF; every: a frame every ``every``-th simulated step (steps
    0, every, 2 every, ... < T); view_m: side of the square view centred on the ego (m); dpi: pixels
    per inch of the frame (``FIG_SIZE`` inches)."""

    fps: int = 10
    every: int = 2
    view_m: float = 60.0
    dpi: int = 80

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not value > 0:
                raise ValueError(f"AnimationConfig.{f.name} must be > 0, got {value}")
            if f.type in (int, "int") and value != int(value):
                raise ValueError(f"AnimationConfig.{f.name} must be an integer, got {value}")


@dataclass
class PlanAt:
    """One re-plan of the route: made at the drive's ``step``; ``xy`` (K, 2) its waypoints, global
    frame (m); ``candidates`` (N, 2) target candidates and ``target`` (2,) the chosen target point,
    global frame, for planners with a target module."""

    step: int
    xy: np.ndarray
    candidates: np.ndarray | None = None
    target: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name, ndim in (("xy", 2), ("candidates", 2), ("target", 1)):
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, dtype=np.float64)
                if value.ndim != ndim or value.shape[-1] != 2:
                    shape = "(N, 2)" if ndim == 2 else "(2,)"
                    raise ValueError(f"PlanAt.{name} must be {shape}, got {value.shape}")
                setattr(self, name, value)


def plans_from_ego_frame(
    drive: Drive,
    plans: np.ndarray,
    replan_steps: int,
    candidates: Sequence[np.ndarray] | None = None,
    targets: np.ndarray | None = None,
) -> list[PlanAt]:
    """The route's plans (J, K, 2), plan j made at step ``j * replan_steps`` in the ego frame of the
    simulated pose there (x forward, y left, m; the planners' contract), as global :class:`PlanAt`;
    with a target planner's candidates (J arrays (N_j, 2): their number changes from plan to plan)
    and chosen targets (J, 2) in the same frames."""
    plans = np.asarray(plans, dtype=np.float64)
    if plans.ndim != 3 or plans.shape[2] != 2:
        raise ValueError(f"plans must be (J, K, 2), got {plans.shape}")
    steps = replan_steps * np.arange(len(plans))
    if len(plans) and steps[-1] >= drive.num_steps:
        raise ValueError(f"the last plan's step {steps[-1]} is past the drive's {drive.num_steps} steps")
    out = []
    for j, (s, p) in enumerate(zip(steps, plans, strict=True)):
        pose = (drive.ego_xy[s], float(drive.ego_yaw[s]))
        cand = None if candidates is None else from_ego(np.asarray(candidates[j], np.float64), *pose)
        target = None if targets is None else from_ego(np.asarray(targets[j], np.float64), *pose)
        out.append(PlanAt(int(s), from_ego(p, *pose), cand, target))
    return out


def _near(polylines: Sequence[np.ndarray], lo: np.ndarray, hi: np.ndarray) -> list[int]:
    """Indices of the polylines (N_i, 2) whose bounding box meets the box [lo, hi]."""
    return [
        i for i, p in enumerate(polylines) if len(p) and np.all(p.min(0) <= hi) and np.all(p.max(0) >= lo)
    ]


class DriveFrames:
    """The figure of one drive's animation (``fig``, square ``ax``); :meth:`draw` shows a step."""

    def __init__(
        self,
        drive: Drive,
        plans: Sequence[PlanAt] = (),
        title: str = "",
        cfg: AnimationConfig = AnimationConfig(),
    ):
        self.drive, self.cfg = drive, cfg
        t = drive.num_steps  # Drive checks its own shapes
        if any(not 0 <= p.step < t for p in plans):
            raise ValueError(f"PlanAt.step must lie in [0, {t}), got {[p.step for p in plans]}")
        self.plans = sorted(plans, key=lambda p: p.step)
        self._plan_steps = np.array([p.step for p in self.plans], dtype=np.int64)
        self.steps = np.arange(0, t, cfg.every)

        self._ego = ego = drive.ego_corners()  # (T, 4, 2)
        agents = drive.agents
        self._expert = box_corners(drive.expert_xy, drive.expert_yaw, drive.ego_length, drive.ego_width)
        self._agents = box_corners(agents.xy, agents.yaw, agents.length[:, None], agents.width[:, None])
        self._hits = boxes_overlap(ego[None], self._agents) & agents.valid.astype(bool)  # (A, T)
        cls = np.asarray(agents.cls, dtype=np.int64)
        self._colours, self._classes = np.array(AGENT_COLOURS)[cls], np.array(AGENT_CLASSES)[cls]

        self.fig = new_figure(FIG_SIZE, dpi=cfg.dpi)
        self.ax = ax = self.fig.add_axes(AXES_RECT)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=8)
        self._draw_map(np.min(drive.ego_xy, 0) - cfg.view_m / 2, np.max(drive.ego_xy, 0) + cfg.view_m / 2)
        ax.plot(*drive.route.polyline.T, "--", color=NAV_COLOUR, lw=1.5, zorder=2)
        self._agent_boxes = ax.add_collection(PolyCollection([], ec="k", lw=0.5, zorder=4))
        self._expert_box = ax.add_patch(
            Polygon(self._expert[0], closed=True, fill=False, ec=GT_FUTURE_COLOUR, ls="--", lw=1.3, zorder=5)
        )
        (self._trail,) = ax.plot([], [], "-", color=EGO_COLOUR, lw=1.5, alpha=0.8, zorder=5)
        self._ego_box = ax.add_patch(Polygon(ego[0], closed=True, fc=EGO_COLOUR, ec="k", lw=0.8, zorder=6))
        (self._plan,) = ax.plot([], [], "-o", color=PLAN_COLOUR, lw=2.0, ms=4, mec="k", mew=0.4, zorder=7)
        (self._candidates,) = ax.plot([], [], ".", color="0.35", ms=2.5, zorder=7)
        (self._target,) = ax.plot([], [], "*", color="gold", ms=12, mec="k", mew=0.7, zorder=8)
        self.status = ax.text(
            0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=7, zorder=9,
            bbox={"fc": "white", "ec": "none", "alpha": 0.8},
        )  # fmt: skip
        self.draw(0)  # the square view: the axes box is square from here on
        self._freeze_chrome(
            self.fig.legend(handles=_legend(), loc="lower center", ncol=4, fontsize=6, frameon=False)
        )

    def _freeze_chrome(self, legend: Legend) -> None:
        """Render the title (above the axes) and the legend (below) once, as figure images: they are
        the same in every frame, and text is most of the cost of a frame."""
        self.fig.canvas.draw()
        chrome = np.asarray(self.fig.canvas.buffer_rgba())
        height = chrome.shape[0]
        _, bottom, _, top = (round(v) for v in self.ax.bbox.extents)  # pixels from the bottom edge
        self.fig.figimage(chrome[: height - top].copy(), yo=top, origin="upper", zorder=-1)
        self.fig.figimage(chrome[height - bottom :].copy(), yo=0, origin="upper", zorder=-1)
        legend.remove()
        self.ax.set_title("")

    def _draw_map(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """The static map layers, only the elements whose bounding box meets [lo, hi]."""
        m, ax = self.drive.map, self.ax
        drivable = [m.drivable[i] for i in _near(m.drivable, lo, hi)]
        ax.add_collection(PolyCollection(drivable, fc=DRIVABLE_GREY, ec="none", zorder=0))
        crossings, colour = [m.crossings[i] for i in _near(m.crossings, lo, hi)], MAP_STYLE[CROSSING][1]
        ax.add_collection(PolyCollection(crossings, fc=colour, ec=colour, alpha=0.3, lw=0.8, zorder=1))
        boundaries = [m.boundaries[i] for i in _near(m.boundaries, lo, hi)]
        ax.add_collection(LineCollection(boundaries, colors=MAP_STYLE[BOUNDARY][1], lw=1.2, zorder=1))
        keep = _near(m.dividers, lo, hi)
        styles = ["-" if m.divider_solid[i] else "--" for i in keep] or "-"
        dividers = [m.dividers[i] for i in keep]
        ax.add_collection(
            LineCollection(dividers, colors=MAP_STYLE[DIVIDER][1], linestyles=styles, lw=1.0, zorder=1)
        )

    def draw(self, step: int) -> None:
        """Move every dynamic artist and the view to the drive's ``step``."""
        d, half = self.drive, self.cfg.view_m / 2
        valid = d.agents.valid[:, step].astype(bool)
        hit = self._hits[:, step]
        self._agent_boxes.set_verts(self._agents[valid, step])
        self._agent_boxes.set_facecolor(self._colours[valid])
        self._agent_boxes.set_edgecolor(np.where(hit[valid], "red", "k"))
        self._agent_boxes.set_linewidth(np.where(hit[valid], 1.5, 0.5))
        self._expert_box.set_xy(self._expert[step])
        self._ego_box.set_xy(self._ego[step])
        self._trail.set_data(*d.ego_xy[: step + 1].T)
        self._draw_plan(step)
        cx, cy = d.ego_xy[step]
        self.ax.set_xlim(cx - half, cx + half)
        self.ax.set_ylim(cy - half, cy + half)
        deviation = float(np.linalg.norm(d.ego_xy[step] - d.expert_xy[step]))
        parts = [f"t = {step * d.dt:4.1f} s", f"{d.ego_speed[step]:4.1f} m/s", f"{deviation:.1f} m from log"]
        if hit.any():
            parts.append(f"collision ({', '.join(sorted(set(self._classes[hit])))})")
        self.status.set_text("   ".join(parts))

    def _draw_plan(self, step: int) -> None:
        """The latest plan made at or before ``step`` (none before the first)."""
        j = int(np.searchsorted(self._plan_steps, step, side="right")) - 1
        plan = self.plans[j] if j >= 0 else PlanAt(0, np.zeros((0, 2)))
        line = np.concatenate([self.drive.ego_xy[plan.step][None], plan.xy]) if len(plan.xy) else plan.xy
        self._plan.set_data(*line.T)
        self._candidates.set_data(*(plan.xy[:0] if plan.candidates is None else plan.candidates).T)
        self._target.set_data(*(plan.xy[:0] if plan.target is None else plan.target[None]).T)


def _legend() -> list[Line2D]:
    handles = [
        Line2D([], [], color=EGO_COLOUR, marker="s", mec="k", ls="-", label="ego (trail)"),
        Line2D([], [], color=GT_FUTURE_COLOUR, marker="s", mfc="none", ls="", label="expert log"),
        Line2D([], [], color=PLAN_COLOUR, marker="o", mec="k", label="plan"),
        Line2D([], [], color="gold", marker="*", mec="k", ms=8, ls="", label="target (cand. dots)"),
        Line2D([], [], color=NAV_COLOUR, ls="--", label="route"),
    ]
    handles += [
        Line2D([], [], color=c, marker="s", mec="k", ls="", label=n)
        for n, c in zip(AGENT_CLASSES, AGENT_COLOURS, strict=True)
    ]
    return handles


class _OctreeGifWriter(PillowWriter):
    """:class:`PillowWriter` that quantizes each frame to its 256-colour palette as it is grabbed, by
    Pillow's fast octree (the GIF encoder's default, median cut, takes ten times as long)."""

    def grab_frame(self, **savefig_kwargs) -> None:
        super().grab_frame(**savefig_kwargs)  # appends the frame (RGB) to the writer's ``_frames``
        self._frames[-1] = self._frames[-1].quantize(256, method=Image.Quantize.FASTOCTREE)


def animate_drive(
    drive: Drive,
    path: Path,
    plans: Sequence[PlanAt] = (),
    title: str = "",
    cfg: AnimationConfig = AnimationConfig(),
) -> Path:
    """Write the GIF ``path`` (``.gif``; parent folders created) of ``drive``: a frame at each of
    steps 0, every, 2 every, ... < T, ``cfg.fps`` frames per second (see the module docstring);
    returns the path. ``plans``: the route's re-plans, in any order (optional)."""
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"animate_drive writes a .gif, got {path}")
    frames = DriveFrames(drive, plans, title, cfg)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = _OctreeGifWriter(fps=cfg.fps)
    with writer.saving(frames.fig, str(path), cfg.dpi):
        for step in frames.steps:
            frames.draw(int(step))
            writer.grab_frame()
    return path
