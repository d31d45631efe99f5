"""L_agent (detection part): DETR-style agent detection loss on the shared agent assignment.

Sub-terms (each times its weight; defaults follow VAD: cls 2.0, box 0.25):
``agent_cls``  softmax focal loss over all queries (unmatched -> no-object) / #matched;
``agent_box``  L1 of (x, y, length, width) in meters and (sin yaw, cos yaw), summed over the 6
               components, mean over matched queries (sin / cos make yaw errors wrap-free);
``agent_vel``  L1 of (vx, vy) in m/s, summed, mean over matched queries;
with a two-stage decoder (``agent_heatmap`` in the outputs) also its dense proposals'
``agent_prop_heat`` and ``agent_prop_ctr`` (:func:`ntt.losses.proposal_loss.agent_proposal_loss`).
"""

from __future__ import annotations

import torch
from torch import Tensor

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE
from ntt.losses.base import LossTerm
from ntt.losses.focal import no_object_weights, softmax_focal_loss
from ntt.losses.matching import AgentMatcher, agent_assignment, class_targets, gather_matched
from ntt.losses.proposal_loss import agent_proposal_loss
from ntt.model.layers import BEVBox
from ntt.vocabulary import AGENT_CLASSES


def box_features(box: Tensor) -> Tensor:
    """Boxes (..., 5) x, y, length, width, yaw -> (..., 6) x, y, length, width, sin yaw, cos yaw."""
    return torch.cat([box[..., :4], box[..., 4:5].sin(), box[..., 4:5].cos()], dim=-1)


class AgentDetectionLoss(LossTerm):
    """Agent detection loss -> {"agent_cls", "agent_box", "agent_vel"}.

    Args:
        num_classes: agent classes C (logits have C + 1, last = no-object).
        cls_weight, box_weight, vel_weight: sub-term weights.
        gamma: focal gamma; no_object_weight: focal weight of the no-object class.
        matcher: the agent matching cost (shared with :class:`MotionLoss`; default AgentMatcher()).
        proposal_heat_weight, proposal_ctr_weight: weights of the dense proposal sub-terms.
        proposal_sigma: Gaussian radius (m) of the proposal heatmap targets around each centre.
        x_range, y_range: the BEV range normalizing the proposal centres.
    """

    name = "agent"

    def __init__(
        self,
        num_classes: int = len(AGENT_CLASSES),
        cls_weight: float = 2.0,
        box_weight: float = 0.25,
        vel_weight: float = 0.25,
        gamma: float = 2.0,
        no_object_weight: float = 1.0,
        matcher: AgentMatcher | None = None,
        proposal_heat_weight: float = 1.0,
        proposal_ctr_weight: float = 5.0,
        proposal_sigma: float = 1.0,
        x_range: tuple[float, float] = BEV_X_RANGE,
        y_range: tuple[float, float] = BEV_Y_RANGE,
    ):
        super().__init__()
        self.num_classes, self.gamma, self.no_object_weight = num_classes, gamma, no_object_weight
        self.cls_weight, self.box_weight, self.vel_weight = cls_weight, box_weight, vel_weight
        self.matcher = matcher or AgentMatcher()
        self.proposal_heat_weight, self.proposal_ctr_weight = proposal_heat_weight, proposal_ctr_weight
        self.proposal_sigma, self.bev_box = proposal_sigma, BEVBox(tuple(x_range), tuple(y_range))

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        logits = outputs["agent_logits"]
        if logits.shape[-1] != self.num_classes + 1:
            raise ValueError(f"agent_logits has {logits.shape[-1]} classes, expected {self.num_classes} + 1")
        assign = agent_assignment(outputs, batch, self.matcher)
        terms = dict(
            zip(
                ("agent_cls", "agent_box", "agent_vel"),
                self.layer_loss(logits, outputs["agent_box"], outputs["agent_vel"], assign, batch),
                strict=True,
            )
        )
        if "agent_aux_logits" in outputs:  # deep supervision: each earlier decoder layer, matched anew
            aux = []
            for logits, box, vel in zip(
                *(outputs[f"agent_aux_{k}"].unbind(1) for k in ("logits", "box", "vel")), strict=True
            ):
                layer_assign = self.matcher({"agent_logits": logits, "agent_box": box}, batch)
                aux.append(self.layer_loss(logits, box, vel, layer_assign, batch))
            for i, name in enumerate(("agent_cls_aux", "agent_box_aux", "agent_vel_aux")):
                terms[name] = sum(a[i] for a in aux)
        if "agent_heatmap" in outputs:  # two-stage decoder: its dense proposals
            heat, ctr = agent_proposal_loss(outputs, batch, self.proposal_sigma, self.bev_box)
            terms["agent_prop_heat"] = self.proposal_heat_weight * heat
            terms["agent_prop_ctr"] = self.proposal_ctr_weight * ctr
        return terms

    def layer_loss(
        self, logits: Tensor, box: Tensor, vel: Tensor, assign: Tensor, batch: dict[str, Tensor]
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Weighted (classification, box, velocity) losses of one layer's logits (B, Q, C + 1),
        boxes (B, Q, 5) and velocities (B, Q, 2) under the assignment ``assign`` (B, Q)."""
        num_matched = max(int((assign >= 0).sum()), 1)
        target = class_targets(assign, batch["agent_class"], self.num_classes)
        weight = no_object_weights(self.num_classes, self.no_object_weight, logits.device)
        cls_loss = softmax_focal_loss(logits, target, self.gamma, weight).sum() / num_matched

        bq, gt_box = gather_matched(batch["agent_box"], assign)
        _, gt_vel = gather_matched(batch["agent_vel"], assign)
        pred_box = box_features(box[bq[:, 0], bq[:, 1]])
        pred_vel = vel[bq[:, 0], bq[:, 1]]
        box_loss = (pred_box - box_features(gt_box.to(pred_box))).abs().sum() / num_matched
        vel_loss = (pred_vel - gt_vel.to(pred_vel)).abs().sum() / num_matched
        return self.cls_weight * cls_loss, self.box_weight * box_loss, self.vel_weight * vel_loss
