"""Open-loop planning metrics at 1 / 2 / 3 s (nuScenes protocol, ST-P3 / VAD convention).

Both metrics are torchmetrics ``Metric`` objects whose states are sums (``dist_reduce_fx="sum"``),
so they aggregate correctly across devices and batches.

Conventions (see NTT_METHOD.md section 7), with the 6 future key frames at 0.5 s spacing:

* horizon ``t`` in {1, 2, 3} s covers steps ``1 .. 2t`` (indices ``0 .. 2t - 1``);
* **average-up-to-t** (ST-P3 / VAD, keys ``l2_1s``...): per sample, the mean over steps up to t;
  **at-t** (UniAD default, keys ``l2_at_1s``...): the value at step ``2t`` only;
* only samples with a full 3 s ground-truth future (every ``ego_future_mask`` step True) count;
  with no counted sample a value is NaN (not 0);
* collision, ``PlanCollision(mode="box")``: the ego box is placed on every waypoint with the
  heading of the plan (:func:`plan_headings`: the direction of travel from the previous waypoint,
  the first from the ego origin, where the waypoint moved at least :data:`HEADING_MIN_STEP`; else
  the previous heading, starting from the current one, 0 in the ego frame) and tested against
  every valid ground-truth agent box at the same future step by exact oriented-box intersection
  (separating axes). A step counts only when the ground-truth ego box does not collide at that
  step; the per-sample value is the fraction of colliding counted steps up to t (samples with no
  counted step are left out);
* collision, ``PlanCollision(mode="vad")``: VAD's ``plan_obj_box_col`` exactly
  (:mod:`ntt.metrics.collision_grid`: occupancy grid of the GT vehicles, pedestrians and
  cyclists, unrotated footprint shifted 0.5 m forward, 0.5 m cells). A step scores 1 when the
  plan collides and the GT trajectory does not; the per-sample value is the mean over **all**
  steps up to t (GT-colliding steps score 0 and stay in the denominator); every counted sample
  counts, also one whose GT collides at every step (as 0); both reported in percent.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric

from ntt.metrics.collision_grid import VADGrid, grid_collisions
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH

HORIZONS_S = (1, 2, 3)
STEPS_PER_SECOND = 2  # key frames at 0.5 s
# m a waypoint must move from the previous one (0.5 s earlier) to get a heading of its own: 1 m/s.
# Below it a plan's direction is noise (a stopped plan jitters by centimetres, which would turn the
# box by any angle); the waypoint carries the last heading instead.
HEADING_MIN_STEP = 0.5


def full_future(gt_mask: Tensor, where: Tensor | None) -> Tensor:
    """(B,) bool: samples with every future step valid (and selected by ``where``)."""
    keep = gt_mask.bool().all(dim=-1)
    return keep if where is None else keep & where.bool()


def box_corners(xy: Tensor, yaw: Tensor, length: Tensor, width: Tensor) -> Tensor:
    """Corners (..., 4, 2) of oriented boxes; all inputs broadcast to a common shape (...)."""
    xy, yaw, length, width = torch.broadcast_tensors(xy, yaw[..., None], length[..., None], width[..., None])
    yaw, length, width = yaw[..., 0], length[..., 0], width[..., 0]
    c, s = torch.cos(yaw), torch.sin(yaw)
    hl, hw = length / 2, width / 2
    sx = torch.tensor([1.0, -1.0, -1.0, 1.0], dtype=xy.dtype, device=xy.device)
    sy = torch.tensor([1.0, 1.0, -1.0, -1.0], dtype=xy.dtype, device=xy.device)
    lx, ly = sx * hl[..., None], sy * hw[..., None]  # (..., 4) local corners
    x = xy[..., 0:1] + c[..., None] * lx - s[..., None] * ly
    y = xy[..., 1:2] + s[..., None] * lx + c[..., None] * ly
    return torch.stack([x, y], dim=-1)


def boxes_intersect(a: Tensor, b: Tensor) -> Tensor:
    """Oriented rectangles with corners ``a``, ``b`` (..., 4, 2) overlap (touching counts): (...,) bool.

    Separating-axis test over the edge directions of the two rectangles (for a rectangle these
    are also its edge normals). ``a`` and ``b`` broadcast.
    """
    a, b = torch.broadcast_tensors(a, b)
    axes = torch.cat(
        [a[..., 1:3, :] - a[..., 0:2, :], b[..., 1:3, :] - b[..., 0:2, :]], dim=-2
    )  # (..., 4, 2)
    pa = torch.einsum("...kd,...cd->...kc", axes, a)  # (..., 4 axes, 4 corners)
    pb = torch.einsum("...kd,...cd->...kc", axes, b)
    separated = (pa.amax(-1) < pb.amin(-1)) | (pb.amax(-1) < pa.amin(-1))
    return ~separated.any(dim=-1)


def _moves(plan: Tensor) -> Tensor:
    """(B, T, 2) displacement of each waypoint of ``plan`` (B, T, 2) from the previous one (the
    first from the origin)."""
    return plan - torch.cat([torch.zeros_like(plan[:, :1]), plan[:, :-1]], dim=1)


def waypoint_moves(plan: Tensor, min_step: float = HEADING_MIN_STEP) -> Tensor:
    """(B, T) bool: waypoint t of ``plan`` (B, T, 2) lies at least ``min_step`` m from the previous
    one (the first from the origin), i.e. it has a heading of its own in :func:`plan_headings`."""
    return _moves(plan).norm(dim=-1) >= min_step


def plan_headings(plan: Tensor, min_step: float = HEADING_MIN_STEP) -> Tensor:
    """Heading (B, T) of each waypoint of ``plan`` (B, T, 2): direction from the previous waypoint
    (the first from the origin); a move shorter than ``min_step`` m keeps the previous heading
    (the first such waypoint the current heading, 0 in the ego frame)."""
    d = _moves(plan)
    raw = torch.atan2(d[..., 1], d[..., 0])
    moving = d.norm(dim=-1) >= min_step
    out = torch.zeros_like(raw)
    last = torch.zeros_like(raw[:, 0])
    for t in range(plan.shape[1]):
        last = torch.where(moving[:, t], raw[:, t], last)
        out[:, t] = last
    return out


def ego_agent_collisions(
    ego_xy: Tensor,
    ego_yaw: Tensor,
    agent_box: Tensor,
    agent_future: Tensor,
    agent_valid: Tensor,
    ego_length: float,
    ego_width: float,
) -> Tensor:
    """(B, T) bool: the ego box at each step overlaps any valid GT agent box at that step.

    ego_xy (B, T, 2), ego_yaw (B, T); agent_box (B, A, 5) gives length / width (columns 2, 3);
    agent_future (B, A, T, 3) x, y, yaw per step; agent_valid (B, A, T) bool.
    """
    ego = box_corners(ego_xy, ego_yaw, *(torch.full_like(ego_yaw, v) for v in (ego_length, ego_width)))
    ag = box_corners(
        agent_future[..., :2], agent_future[..., 2], agent_box[..., 2:3], agent_box[..., 3:4]
    )  # (B, A, T, 4, 2)
    hit = boxes_intersect(ego[:, None], ag) & agent_valid.bool()  # (B, A, T)
    return hit.any(dim=1)


class PlanL2(Metric):
    """L2 error (m) of the plan, ``l2_{1,2,3}s`` + ``l2_avg`` (average up to t, ST-P3 / VAD),
    ``l2_at_{1,2,3}s`` (at t, UniAD) and ``samples`` (the count they average over).
    ``update(plan (B, 6, 2), gt (B, 6, >=2), gt_mask (B, 6), where (B,) bool | None)``."""

    full_state_update = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        n = len(HORIZONS_S)
        self.add_state("sum_upto", default=torch.zeros(n, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("sum_at", default=torch.zeros(n, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, plan: Tensor, gt: Tensor, gt_mask: Tensor, where: Tensor | None = None) -> None:
        keep = full_future(gt_mask, where)
        err = (plan[keep, :, :2] - gt[keep, :, :2]).double().norm(dim=-1)  # (B', T)
        for i, h in enumerate(HORIZONS_S):
            k = h * STEPS_PER_SECOND
            self.sum_upto[i] += err[:, :k].mean(dim=1).sum()
            self.sum_at[i] += err[:, k - 1].sum()
        self.count += keep.sum()

    def compute(self) -> dict[str, Tensor]:
        c = torch.where(self.count > 0, self.count, torch.nan)  # no sample: NaN, not 0
        out = {f"l2_{h}s": (self.sum_upto[i] / c).float() for i, h in enumerate(HORIZONS_S)}
        out["l2_avg"] = torch.stack([out[f"l2_{h}s"] for h in HORIZONS_S]).mean()
        out.update({f"l2_at_{h}s": (self.sum_at[i] / c).float() for i, h in enumerate(HORIZONS_S)})
        out["samples"] = self.count.float()  # read here: compute() sees the states summed over processes
        return out


class PlanCollision(Metric):
    """Collision rate (%) of the plan with GT agents, ``col_{1,2,3}s`` + ``col_avg`` (average up to t).

    ``update(plan (B, 6, 2), gt (B, 6, 3), gt_mask (B, 6), agent_box (B, A, 5), agent_future
    (B, A, 6, 3), agent_future_mask (B, A, 6), agent_mask (B, A), where (B,) | None,
    agent_class=(B, A))``; ``agent_class`` is needed by ``"vad"`` (it draws vehicles, pedestrians
    and cyclists only) and ignored by ``"box"``. ``ego_length`` x ``ego_width`` default to the
    nuScenes ego box (:mod:`ntt.vocabulary`). ``mode`` (module docstring): ``"box"`` exact oriented boxes
    (plan heading from :func:`plan_headings` with ``min_step``, GT heading from ``gt[..., 2]``),
    rate over the GT-collision-free steps; ``"vad"`` VAD's occupancy grid ``grid`` (default
    :class:`VADGrid`) and VAD's rate over all steps.
    """

    full_state_update = False
    MODES = ("box", "vad")

    def __init__(
        self,
        ego_length: float = EGO_LENGTH,
        ego_width: float = EGO_WIDTH,
        min_step: float = HEADING_MIN_STEP,
        mode: str = "box",
        grid: VADGrid | None = None,
        **kwargs,
    ):
        super().__init__(**kwargs)
        if ego_length <= 0 or ego_width <= 0:
            raise ValueError(f"ego box must have positive size, got {ego_length} x {ego_width}")
        if mode not in self.MODES:
            raise ValueError(f"unknown collision mode {mode!r}; choose one of {self.MODES}")
        self.ego_length, self.ego_width, self.min_step = ego_length, ego_width, min_step
        self.mode, self.grid = mode, grid or VADGrid()
        n = len(HORIZONS_S)
        self.add_state("sum_rate", default=torch.zeros(n, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", default=torch.zeros(n, dtype=torch.float64), dist_reduce_fx="sum")

    def update(
        self,
        plan: Tensor,
        gt: Tensor,
        gt_mask: Tensor,
        agent_box: Tensor,
        agent_future: Tensor,
        agent_future_mask: Tensor,
        agent_mask: Tensor,
        where: Tensor | None = None,
        *,
        agent_class: Tensor | None = None,
    ) -> None:
        keep = full_future(gt_mask, where)
        valid = (agent_future_mask.bool() & agent_mask.bool()[..., None])[keep]
        box, fut = agent_box[keep], agent_future[keep]
        size = (self.ego_length, self.ego_width)
        pl, gl = plan[keep, :, :2], gt[keep, :, :2]
        if self.mode == "vad":
            if agent_class is None:
                raise ValueError("PlanCollision(mode='vad').update needs agent_class (batch['agent_class'])")
            cls = agent_class[keep]
            plan_hit = grid_collisions(pl, box, fut, valid, cls, *size, self.grid)
            gt_hit = grid_collisions(gl, box, fut, valid, cls, *size, self.grid)
            scored = plan_hit & ~gt_hit  # VAD's obj_box_col: 0 where the GT collides
            for i, h in enumerate(HORIZONS_S):
                self.sum_rate[i] += scored[:, : h * STEPS_PER_SECOND].double().mean(dim=1).sum()
                self.count[i] += keep.sum()
            return
        plan_hit = ego_agent_collisions(pl, plan_headings(pl, self.min_step), box, fut, valid, *size)
        counted = ~ego_agent_collisions(gl, gt[keep, :, 2], box, fut, valid, *size)
        for i, h in enumerate(HORIZONS_S):
            k = h * STEPS_PER_SECOND
            n = counted[:, :k].sum(dim=1)
            hits = (plan_hit[:, :k] & counted[:, :k]).sum(dim=1)
            has = n > 0
            self.sum_rate[i] += (hits[has].double() / n[has]).sum()
            self.count[i] += has.sum()

    def compute(self) -> dict[str, Tensor]:
        rate = 100.0 * self.sum_rate / torch.where(self.count > 0, self.count, torch.nan)
        out = {f"col_{h}s": rate[i].float() for i, h in enumerate(HORIZONS_S)}
        out["col_avg"] = rate.mean().float()
        return out
