"""L_map: MapTR-style vectorized map detection loss (Hungarian matching, point-order equivariant).

Points are compared **normalized by the BEV range** (x / 60 m, y / 30 m after shifting to
[0, 1], MapTR's convention), as the mean absolute difference over the P points and 2 coordinates,
each GT element in the best of its class's equivalent point orders (:mod:`ntt.losses.point_orders`).

The matching cost of (query, GT) is ``cls_weight * focal_class_cost + pts_weight * min over orders
of the point L1``; the point loss uses the order of that minimum. Classification is a softmax
focal loss over all queries (unmatched -> no-object), normalized by the number of matched GT.
Defaults follow MapTR (cls 2.0, pts 5.0).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE
from ntt.losses.base import LossTerm
from ntt.losses.focal import focal_class_cost, no_object_weights, softmax_focal_loss
from ntt.losses.matching import batched_assignment, class_targets
from ntt.losses.point_orders import kind_groups, min_order_l1, point_orders
from ntt.losses.proposal_loss import map_proposal_loss
from ntt.model.layers import BEVBox
from ntt.vocabulary import MAP_CLASSES


class MapDetectionLoss(LossTerm):
    """Map detection loss -> {"map_cls", "map_pts"} (+ ``*_aux`` with deep supervision, ``map_prop_*``
    with proposals).

    Args:
        num_classes: map classes C (the logits have C + 1, last = no-object).
        class_orders: point-order kind per class (see module docstring).
        cls_weight, pts_weight: weights of the sub-terms (also of the matching cost terms).
        gamma: focal gamma; alpha: focal alpha of the matching cost.
        no_object_weight: focal-loss weight of the no-object class.
        proposal_heat_weight, proposal_pts_weight: weights of the dense proposal sub-terms
            ``map_prop_heat`` / ``map_prop_pts`` (:mod:`ntt.losses.proposal_loss`), computed when
            the decoder outputs proposals (``map_heatmap``).
        proposal_sigma: Gaussian radius (m) of the proposal heatmap targets.
        x_range, y_range: the BEV range used to normalize points.
    """

    name = "map"

    def __init__(
        self,
        num_classes: int = len(MAP_CLASSES),
        class_orders: Sequence[str] = ("line", "line", "polygon", "line"),
        cls_weight: float = 2.0,
        pts_weight: float = 5.0,
        gamma: float = 2.0,
        alpha: float = 0.25,
        no_object_weight: float = 1.0,
        proposal_heat_weight: float = 1.0,
        proposal_pts_weight: float = 5.0,
        proposal_sigma: float = 2.0,
        x_range: tuple[float, float] = BEV_X_RANGE,
        y_range: tuple[float, float] = BEV_Y_RANGE,
    ):
        super().__init__()
        if len(class_orders) != num_classes:
            raise ValueError(
                f"class_orders needs one kind per class ({num_classes}), got {list(class_orders)}"
            )
        for kind in class_orders:
            point_orders(kind, 2)  # validates the kind
        self.num_classes, self.class_orders = num_classes, tuple(class_orders)
        self.cls_weight, self.pts_weight, self.gamma, self.alpha = cls_weight, pts_weight, gamma, alpha
        self.no_object_weight = no_object_weight
        self.proposal_heat_weight, self.proposal_pts_weight = proposal_heat_weight, proposal_pts_weight
        self.proposal_sigma = proposal_sigma
        self.bev_box = BEVBox(tuple(x_range), tuple(y_range))

    def kind_groups(self, gt_class: Tensor, where: Tensor, num_points: int) -> list[tuple[Tensor, Tensor]]:
        """:func:`ntt.losses.point_orders.kind_groups` with this loss's class orders."""
        return kind_groups(self.class_orders, gt_class, where, num_points)

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        cls_loss, pts_loss = self.layer_loss(outputs["map_logits"], outputs["map_points"], batch)
        terms = {"map_cls": self.cls_weight * cls_loss, "map_pts": self.pts_weight * pts_loss}
        if "map_aux_logits" in outputs:  # deep supervision: each earlier decoder layer, matched anew
            aux = [
                self.layer_loss(logits, points, batch)
                for logits, points in zip(
                    outputs["map_aux_logits"].unbind(1), outputs["map_aux_points"].unbind(1), strict=True
                )
            ]
            terms["map_cls_aux"] = self.cls_weight * sum(c for c, _ in aux)
            terms["map_pts_aux"] = self.pts_weight * sum(p for _, p in aux)
        if "map_heatmap" in outputs:  # two-stage decoder: its dense proposals
            heat, pts = map_proposal_loss(
                outputs, batch, self.class_orders, self.proposal_sigma, self.bev_box
            )
            terms["map_prop_heat"] = self.proposal_heat_weight * heat
            terms["map_prop_pts"] = self.proposal_pts_weight * pts
        return terms

    def layer_loss(self, logits: Tensor, points: Tensor, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """Unweighted (classification, point) losses of one layer's ``map_logits`` (B, Q, C + 1) and
        ``map_points`` (B, Q, P, 2) m, each with its own Hungarian matching."""
        pred = self.bev_box.normalize(points)
        gt_pts, gt_cls, gt_mask = batch["map_points"], batch["map_class"], batch["map_mask"]
        if pred.shape[-2] != gt_pts.shape[-2]:
            raise ValueError(f"predicted {pred.shape[-2]} points per element, GT has {gt_pts.shape[-2]}")
        if logits.shape[-1] != self.num_classes + 1:
            raise ValueError(f"map_logits has {logits.shape[-1]} classes, expected {self.num_classes} + 1")
        valid_cls = gt_cls[gt_mask]
        if valid_cls.numel() and (valid_cls.min() < 0 or valid_cls.max() >= self.num_classes):
            raise ValueError(f"map_class outside [0, {self.num_classes}): {valid_cls.unique().tolist()}")
        gt_norm = self.bev_box.normalize(gt_pts.to(pred))
        num_points = pred.shape[-2]

        with torch.no_grad():  # matching cost (B, Q, G) of the whole batch, float32 (under autocast too)
            cls = focal_class_cost(
                logits.float(), gt_cls.clamp(0, self.num_classes - 1), self.alpha, self.gamma
            )
            pts = torch.zeros_like(cls)
            for orders, idx in self.kind_groups(gt_cls, gt_mask, num_points):
                b, g = idx[:, 0], idx[:, 1]
                pts[b, :, g] = min_order_l1(pred[b].float(), gt_norm[b, g].float(), orders)
            assign = batched_assignment(self.cls_weight * cls + self.pts_weight * pts, gt_mask)
        num_matched = max(int((assign >= 0).sum()), 1)

        target = class_targets(assign, gt_cls, self.num_classes)
        weight = no_object_weights(self.num_classes, self.no_object_weight, logits.device)
        cls_loss = softmax_focal_loss(logits, target, self.gamma, weight).sum() / num_matched

        bq = (assign >= 0).nonzero()  # (K, 2) matched queries
        b, q = bq[:, 0], bq[:, 1]
        g = assign[b, q]
        pts_loss = pred.sum() * 0.0  # differentiable zero when nothing is matched
        for orders, idx in self.kind_groups(gt_cls[b, g], torch.ones_like(g, dtype=torch.bool), num_points):
            k = idx[:, 0]
            pts_loss = pts_loss + min_order_l1(pred[b[k], q[k]][:, None], gt_norm[b[k], g[k]], orders).sum()
        pts_loss = pts_loss / num_matched
        return cls_loss, pts_loss
