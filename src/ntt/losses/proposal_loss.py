"""The dense loss of the map and agent proposals (:mod:`ntt.model.proposals`), CenterNet-style.

Every GT instance has one **anchor**: a map element's is the arc-length midpoint of a line
(direction-free) or the centroid of a polygon (free of its start point), :func:`element_anchors`;
an agent's is its box centre. Targets, per class c and BEV cell:

* heatmap: ``max over the elements of class c of exp(-|centre - anchor|^2 / (2 sigma^2))``, and
  exactly 1 in the cell holding an anchor (the positives); loss: CenterNet's penalty-reduced focal
  loss ``-(1 - p)^a log p`` on positives, ``-(1 - t)^b p^a log(1 - p)`` elsewhere (a = 2, b = 4),
  summed and divided by the number of positives;
* points: in an anchor's cell, L1 in normalized BEV coordinates (mean over points and coordinates)
  against a map element's P points in the best of its equivalent orders (as the map loss), or
  against an agent's centre; averaged over the instances. Two instances of one class anchored in
  one cell both pull on that cell's points.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from ntt.losses.point_orders import kind_groups, min_order_l1
from ntt.model.layers import BEVBox


def element_anchors(points: Tensor, polygon: Tensor) -> Tensor:
    """Anchors (..., 2) of elements (..., P, 2): the point at half the arc length of a line, the mean
    of the points of a polygon (``polygon`` (...) bool)."""
    seg = (points[..., 1:, :] - points[..., :-1, :]).norm(dim=-1)  # (..., P - 1)
    cum = torch.cat([torch.zeros_like(seg[..., :1]), seg.cumsum(-1)], dim=-1)  # (..., P)
    half = cum[..., -1:] / 2
    end = torch.searchsorted(cum.contiguous(), half.contiguous(), right=True).clamp(1, points.shape[-2] - 1)
    c0, c1 = cum.gather(-1, end - 1), cum.gather(-1, end)
    t = ((half - c0) / (c1 - c0).clamp_min(1e-9)).clamp(0, 1)  # (..., 1)
    take = lambda i: points.gather(-2, i[..., None].expand(*i.shape, 2)).squeeze(-2)  # noqa: E731
    middle = take(end - 1) + t * (take(end) - take(end - 1))
    return torch.where(polygon[..., None], points.mean(dim=-2), middle)


def anchor_cells(anchor: Tensor, h: int, w: int, bev_box: BEVBox) -> Tensor:
    """Raster-order cell index (...) int64 of the h x w grid over the BEV range holding each anchor
    (..., 2) m (row 0 at the front edge, column 0 at the left edge; outside points clamp to the edge)."""
    uv = bev_box.normalize(anchor)
    row = ((1.0 - uv[..., 0]) * h).floor().long().clamp(0, h - 1)
    col = ((1.0 - uv[..., 1]) * w).floor().long().clamp(0, w - 1)
    return row * w + col


def heatmap_targets(
    anchor: Tensor,
    cls: Tensor,
    batch_index: Tensor,
    shape: tuple[int, int, int, int],
    sigma: float,
    bev_box: BEVBox,
) -> Tensor:
    """Heatmap targets (B, C, h, w) in [0, 1] of K anchors (K, 2) m of class ``cls`` (K,) in sample
    ``batch_index`` (K,) (see the module docstring)."""
    b, c, h, w = shape
    centres = bev_box.cell_centres(h, w).to(anchor)
    gauss = torch.exp(-((centres[None] - anchor[:, None]) ** 2).sum(-1) / (2.0 * sigma**2))  # (K, h * w)
    rows = batch_index * c + cls
    target = torch.zeros(b * c, h * w, dtype=anchor.dtype, device=anchor.device)
    target.scatter_reduce_(0, rows[:, None].expand_as(gauss), gauss, "amax")
    target[rows, anchor_cells(anchor, h, w, bev_box)] = 1.0
    return target.view(b, c, h, w)


def penalty_reduced_focal(logits: Tensor, target: Tensor, alpha: float = 2.0, beta: float = 4.0) -> Tensor:
    """CenterNet's focal loss, summed over every cell / number of positives (target == 1)."""
    p = logits.sigmoid()
    log_p, log_not_p = torch.nn.functional.logsigmoid(logits), torch.nn.functional.logsigmoid(-logits)
    pos = target.eq(1.0)
    loss = torch.where(pos, (1 - p) ** alpha * log_p, (1 - target) ** beta * p**alpha * log_not_p)
    return -loss.sum() / pos.sum().clamp_min(1)


def map_proposal_loss(
    outputs: dict[str, Tensor],
    batch: dict[str, Tensor],
    class_orders: Sequence[str],
    sigma: float,
    bev_box: BEVBox,
) -> tuple[Tensor, Tensor]:
    """Unweighted (heatmap, point) losses of ``map_heatmap`` (B, C, h, w) and ``map_proposal_points``
    (B, C, h, w, P, 2) m against the batch's map GT."""
    heatmap, points = outputs["map_heatmap"], outputs["map_proposal_points"]
    b, c, h, w = heatmap.shape
    gt_pts, gt_cls, gt_mask = batch["map_points"].to(points), batch["map_class"], batch["map_mask"]
    bg = gt_mask.nonzero()  # (K, 2)
    bi, cls, elements = (
        bg[:, 0],
        gt_cls[bg[:, 0], bg[:, 1]],
        gt_pts[bg[:, 0], bg[:, 1]],
    )  # (K,), (K,), (K, P, 2)
    polygon = torch.tensor([k == "polygon" for k in class_orders], device=cls.device)[cls]
    anchor = element_anchors(elements, polygon)
    with torch.no_grad():
        target = heatmap_targets(anchor, cls, bi, (b, c, h, w), sigma, bev_box)
    heat = penalty_reduced_focal(heatmap, target)
    cell = anchor_cells(anchor, h, w, bev_box)
    pred = bev_box.normalize(points.flatten(2, 3)[bi, cls, cell])  # (K, P, 2)
    gt = bev_box.normalize(elements)
    pts = pred.sum() * 0.0  # differentiable zero without GT
    for orders, idx in kind_groups(class_orders, cls, torch.ones_like(cls, dtype=torch.bool), gt.shape[-2]):
        k = idx[:, 0]
        pts = pts + min_order_l1(pred[k][:, None], gt[k], orders).sum()
    return heat, pts / max(len(bi), 1)


def agent_proposal_loss(
    outputs: dict[str, Tensor], batch: dict[str, Tensor], sigma: float, bev_box: BEVBox
) -> tuple[Tensor, Tensor]:
    """Unweighted (heatmap, centre) losses of ``agent_heatmap`` (B, C, h, w) and
    ``agent_proposal_centre`` (B, C, h, w, 1, 2) m against the batch's agent boxes."""
    heatmap, centres = outputs["agent_heatmap"], outputs["agent_proposal_centre"]
    b, c, h, w = heatmap.shape
    bg = batch["agent_mask"].nonzero()  # (K, 2)
    bi, cls = bg[:, 0], batch["agent_class"][bg[:, 0], bg[:, 1]]
    anchor = batch["agent_box"][bg[:, 0], bg[:, 1], :2].to(centres)  # (K, 2) m
    with torch.no_grad():
        target = heatmap_targets(anchor, cls, bi, (b, c, h, w), sigma, bev_box)
    heat = penalty_reduced_focal(heatmap, target)
    pred = centres.flatten(2, 3)[bi, cls, anchor_cells(anchor, h, w, bev_box), 0]  # (K, 2) m
    ctr = (bev_box.normalize(pred) - bev_box.normalize(anchor)).abs().mean(-1).sum()
    return heat, ctr / max(len(bi), 1)


__all__ = [
    "element_anchors",
    "anchor_cells",
    "heatmap_targets",
    "penalty_reduced_focal",
    "map_proposal_loss",
    "agent_proposal_loss",
]
