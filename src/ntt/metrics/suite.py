"""EvalSuite: every evaluation metric, per evaluation subset, in one ``nn.Module``.

``update(outputs, batch, reference_nav)`` feeds one batch to every metric of every subset
(:mod:`ntt.metrics.subsets`; a subset is a ``where`` mask, so each metric sees only its samples);
the perception metrics are ONE instance each for all subsets (built with ``subset_names``: their
per-sample matching runs once per batch, each subset keeps the matches of its samples, with the
same values as one instance per subset fed ``where``). ``compute()`` gives python floats keyed
``<subset>/<metric>``:

* ``l2_stp3_{1,2,3}s`` / ``l2_stp3_avg`` (average up to t, ST-P3 / VAD) and ``l2_uniad_{1,2,3}s`` /
  ``l2_uniad_avg`` (at t, UniAD) from :class:`~ntt.metrics.planning.PlanL2`;
* ``col_<mode>_{1,2,3}s`` / ``col_<mode>_avg`` per collision mode (``box``: exact oriented boxes,
  ``vad``: VAD's ``plan_obj_box_col`` exactly) from :class:`~ntt.metrics.planning.PlanCollision`;
* ``offroad_*`` and ``boundary_cross_*`` (:class:`~ntt.metrics.offroad.OffRoad`),
  ``heading_err_deg`` / ``heading_err_gt_deg`` (:class:`~ntt.metrics.heading.HeadingError`, judged
  against ``reference_nav``: the CLEAN navigation path);
* ``target_err`` / ``target_miss`` (:class:`~ntt.metrics.target.TargetError`) when the outputs
  have ``target_point``;
* ``exit_match`` / ``exit_none`` / ``exit_match_decided`` (:class:`~ntt.metrics.exits.ExitMatch`,
  over the subset's decision samples) when the batch has the exit keys (``exit_lanes``), and
  ``exit_swap_follow`` where a navigation path was swapped for another exit's (``batch['nav_exit']``);
* with ``perception=True``: the already-named keys of MapAP, DetectionAP and MotionMetrics;
* ``n``: the subset's samples counted by the planning metrics (those with a full 3 s future).

Every metric is a torchmetrics ``Metric`` with sum / cat states, so it syncs across devices.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import torch
from torch import Tensor, nn

from ntt.metrics.collision_grid import VADGrid
from ntt.metrics.detection_ap import DetectionAP
from ntt.metrics.exits import ExitMatch
from ntt.metrics.heading import HeadingError
from ntt.metrics.map_ap import MapAP
from ntt.metrics.motion import MotionMetrics
from ntt.metrics.offroad import OffRoad
from ntt.metrics.planning import HEADING_MIN_STEP, HORIZONS_S, PlanCollision, PlanL2
from ntt.metrics.subsets import SUBSETS, check_subsets, subset_masks
from ntt.metrics.target import TargetError
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH

PERCEPTION_OUTPUTS = (
    "map_points",
    "map_logits",
    "agent_box",
    "agent_logits",
    "motion_modes",
    "motion_scores",
)


def _l2_keys(l2: Mapping[str, Tensor]) -> dict[str, Tensor]:
    """PlanL2's keys under the names of their definitions, plus ``l2_uniad_avg``."""
    out = {f"l2_stp3_{h}s": l2[f"l2_{h}s"] for h in HORIZONS_S}
    out["l2_stp3_avg"] = l2["l2_avg"]
    out.update({f"l2_uniad_{h}s": l2[f"l2_at_{h}s"] for h in HORIZONS_S})
    out["l2_uniad_avg"] = torch.stack([l2[f"l2_at_{h}s"] for h in HORIZONS_S]).mean()
    return out


class EvalSuite(nn.Module):
    """All evaluation metrics for each subset in ``subsets``.

    Args:
        ego_length, ego_width: the ego box (m) of the collision metrics.
        collision_modes: any of ``"box"``, ``"vad"`` (see :class:`PlanCollision`).
        perception: also hold MapAP, DetectionAP and MotionMetrics, one instance each for all
            subsets, in ``perception_metrics`` (the outputs must then carry their predictions,
            see ``PERCEPTION_OUTPUTS``).
        subsets: names from :data:`ntt.metrics.subsets.SUBSETS`.
        target: score ``target_point`` when the outputs have one.
        target_miss_m: miss threshold (m) of ``target_miss``.
        exit_radius_m, exit_separation_m: a plan ending farther than this from every exit lane,
            or less than this nearer one exit than another, ends in no exit (m; ExitMatch).
        vad_grid: geometry of the ``vad`` collision grid (default :class:`VADGrid`).
        min_step: move (m) below which a waypoint keeps the previous heading (``box`` collision
            and heading error; default :data:`~ntt.metrics.planning.HEADING_MIN_STEP`).
        map_thresholds, map_score_threshold: MapAP's Chamfer thresholds (m) and score cut.
        det_thresholds: DetectionAP's centre-distance thresholds (m).
        motion_match_radius, motion_miss_threshold, motion_score_threshold: MotionMetrics' settings.
    """

    def __init__(
        self,
        ego_length: float = EGO_LENGTH,
        ego_width: float = EGO_WIDTH,
        collision_modes: Iterable[str] = ("box", "vad"),
        perception: bool = True,
        subsets: Iterable[str] = SUBSETS,
        target: bool = True,
        target_miss_m: float = 2.0,
        exit_radius_m: float = 2.5,
        exit_separation_m: float = 1.0,
        vad_grid: VADGrid | None = None,
        min_step: float = HEADING_MIN_STEP,
        map_thresholds: tuple[float, ...] = (0.5, 1.0, 1.5),
        map_score_threshold: float = 0.0,
        det_thresholds: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0),
        motion_match_radius: float = 2.0,
        motion_miss_threshold: float = 2.0,
        motion_score_threshold: float = 0.5,
    ) -> None:
        super().__init__()
        self.config = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        self.collision_modes, self.subsets = tuple(collision_modes), check_subsets(subsets)
        self.perception, self.target = perception, target
        bad = sorted(set(self.collision_modes) - set(PlanCollision.MODES))
        if bad or not self.collision_modes:
            raise ValueError(
                f"collision_modes must be a non-empty subset of {PlanCollision.MODES}, got {bad}"
            )

        def group() -> nn.ModuleDict:
            g: dict[str, nn.Module] = {"l2": PlanL2()}
            for mode in self.collision_modes:
                g[f"col_{mode}"] = PlanCollision(ego_length, ego_width, min_step, mode=mode, grid=vad_grid)
            g["offroad"], g["heading"] = OffRoad(), HeadingError(min_step)
            if target:
                g["target"] = TargetError(target_miss_m)
            g["exit"] = ExitMatch(exit_radius_m, exit_separation_m)
            return nn.ModuleDict(g)

        self.groups = nn.ModuleDict({name: group() for name in self.subsets})
        perception_metrics: dict[str, nn.Module] = {}
        if perception:  # one instance each for every subset: the matching runs once per batch
            names = self.subsets
            perception_metrics = {
                "map": MapAP(
                    thresholds=tuple(map_thresholds), score_threshold=map_score_threshold, subset_names=names
                ),
                "det": DetectionAP(thresholds=tuple(det_thresholds), subset_names=names),
                "motion": MotionMetrics(
                    match_radius=motion_match_radius,
                    miss_threshold=motion_miss_threshold,
                    score_threshold=motion_score_threshold,
                    subset_names=names,
                ),
            }
        self.perception_metrics = nn.ModuleDict(perception_metrics)

    def planning_only(self) -> EvalSuite:
        """A fresh suite with the same settings but no perception or target metrics."""
        return EvalSuite(**{**self.config, "perception": False, "target": False})

    def update(
        self, outputs: Mapping[str, Tensor], batch: Mapping[str, Tensor], reference_nav: Tensor | None = None
    ) -> None:
        """One batch: ``outputs`` of the model (``plan`` (B, 6, 2); without one, as in the
        perception stage, only the perception metrics are updated), the collated ``batch``,
        ``reference_nav`` (B, P, 2) the path the heading error is judged against (default
        ``batch['nav_path']``; pass the CLEAN path when the model saw a perturbed one).
        ``batch['nav_exit']`` (B,) int64, where present, is the exit whose path the model saw
        (0: the route's; :func:`ntt.planning.nav_perturb.swap_exit`)."""
        if self.perception:
            missing = [k for k in PERCEPTION_OUTPUTS if k not in outputs]
            if missing:
                raise ValueError(
                    f"perception metrics need outputs {missing}; use perception=False / planning_only()"
                )
        masks = subset_masks(batch, self.subsets)
        if "plan" in outputs:
            self._update_planning(outputs, batch, masks, reference_nav)
        elif not self.perception:
            raise ValueError("a planning-only suite needs outputs['plan']")
        if self.perception:
            self._update_perception(outputs, batch, torch.stack(list(masks.values()), dim=1))

    def _update_planning(
        self,
        outputs: Mapping[str, Tensor],
        batch: Mapping[str, Tensor],
        masks: dict[str, Tensor],
        reference_nav: Tensor | None,
    ) -> None:
        plan, gt, gt_mask = outputs["plan"], batch["ego_future"], batch["ego_future_mask"]
        reference_nav = batch["nav_path"] if reference_nav is None else reference_nav
        agents = (batch["agent_box"], batch["agent_future"], batch["agent_future_mask"], batch["agent_mask"])
        road = (batch["raster"][:, 0], batch["map_points"], batch["map_class"], batch["map_mask"])
        exits = None
        if "exit_lanes" in batch:
            exits = (batch["decision"], batch["exit_lanes"], batch["exit_lane_exit"], batch["exit_lane_mask"])
        for name, where in masks.items():
            g = self.groups[name]
            g["l2"].update(plan, gt, gt_mask, where)
            for mode in self.collision_modes:
                g[f"col_{mode}"].update(plan, gt, gt_mask, *agents, where, agent_class=batch["agent_class"])
            g["offroad"].update(plan, gt, gt_mask, *road, where)
            g["heading"].update(plan, gt, gt_mask, reference_nav, where)
            if self.target and "target_point" in outputs:
                g["target"].update(outputs["target_point"], gt, gt_mask, where)
            if exits is not None:
                g["exit"].update(plan, gt_mask, *exits, batch.get("nav_exit"), where, gt)

    def _update_perception(
        self, outputs: Mapping[str, Tensor], batch: Mapping[str, Tensor], subsets: Tensor
    ) -> None:
        """The perception metrics on one batch; ``subsets`` (B, S) bool: sample b in subset s."""
        g = self.perception_metrics
        gt_agents = (batch["agent_box"], batch["agent_class"])
        g["map"].update(
            outputs["map_points"],
            outputs["map_logits"],
            batch["map_points"],
            batch["map_class"],
            batch["map_mask"],
            subsets=subsets,
        )
        g["det"].update(
            outputs["agent_box"], outputs["agent_logits"], *gt_agents, batch["agent_mask"], subsets=subsets
        )
        g["motion"].update(
            outputs["agent_box"],
            outputs["agent_logits"],
            outputs["motion_modes"],
            outputs["motion_scores"],
            *gt_agents,
            batch["agent_future"],
            batch["agent_future_mask"],
            batch["agent_mask"],
            subsets=subsets,
        )

    def compute(self) -> dict[str, float]:
        """``<subset>/<metric>`` -> python float (NaN where nothing was counted); target and
        perception keys appear only for metrics that received a batch."""
        perception: dict[str, float] = {}
        for metric in self.perception_metrics.values():
            if metric.update_count > 0:
                perception.update(metric.compute())  # keys "<subset>/<metric>"
        out: dict[str, float] = {}
        for name, g in self.groups.items():
            subset_perception = {
                k.split("/", 1)[1]: v for k, v in perception.items() if k.startswith(f"{name}/")
            }
            if g["l2"].update_count == 0:  # no plans (the perception stage): perception keys only
                out.update({f"{name}/{k}": float(v) for k, v in subset_perception.items()})
                continue
            l2 = g["l2"].compute()
            values: dict[str, Tensor | float] = dict(_l2_keys(l2))
            for mode in self.collision_modes:
                values.update(
                    {k.replace("col_", f"col_{mode}_", 1): v for k, v in g[f"col_{mode}"].compute().items()}
                )
            values.update(g["offroad"].compute())
            values.update(g["heading"].compute())
            if "target" in g and g["target"].update_count > 0:
                values.update(g["target"].compute())
            if g["exit"].update_count > 0:
                values.update(g["exit"].compute())
            values.update(subset_perception)
            values["n"] = l2["samples"]  # from compute(): summed over processes
            out.update({f"{name}/{k}": float(v) for k, v in values.items()})
        return out

    def reset(self) -> None:
        """Clear every metric's state."""
        for g in [*self.groups.values(), self.perception_metrics]:
            for metric in g.values():
                metric.reset()
