"""The training objective: L = w_m L_map + w_a L_agent + w_t L_target + w_p L_plan.

A *group* (map, agent, target, plan) is a set of loss terms (``ntt.losses.base.LossTerm``:
``forward(outputs, batch) -> dict[str, Tensor]`` of scalar sub-terms, already multiplied by the
term's own ``weight``; the term's value is the sum of its sub-terms). Group weights come from the
stage (``conf/stage``), term weights are the terms' ``weight`` arguments (``conf/loss``; e.g.
plan = 1.0 collision + 1.0 boundary + 0.5 direction + 1.0 regression).

A weight of 0 means the group / term is **not computed** at all (so it gives no gradient and,
in the perception stage, the planner need not run). Negative weights are rejected.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor, nn


def check_weights(weights: Mapping[str, float], what: str) -> dict[str, float]:
    """Plain ``{name: float}`` copy of ``weights``; ValueError naming ``what`` if one is negative."""
    out = {str(k): float(v) for k, v in weights.items()}
    bad = {k: v for k, v in out.items() if not v >= 0}
    if bad:
        raise ValueError(f"{what}: loss weights must be >= 0 (0 switches a term off), got {bad}")
    return out


class Objective(nn.Module):
    """Weighted sum of loss groups.

    groups:  ``{group: {term: LossTerm}}`` (``conf/loss``); a term's weight is its ``weight``
             attribute (1.0 if it has none)
    weights: ``{group: float}`` group weights (``conf/stage``); every group needs one.
    """

    def __init__(self, groups: Mapping[str, Mapping[str, nn.Module]], weights: Mapping[str, float]):
        super().__init__()
        self.weights = check_weights(weights, "stage.weights")
        if set(self.weights) != set(groups):
            raise ValueError(
                f"stage.weights names groups {sorted(self.weights)} but the loss config defines "
                f"{sorted(groups)}; they must match"
            )
        self.term_weights: dict[str, dict[str, float]] = {}
        self.terms = nn.ModuleDict()
        for g, terms in groups.items():
            self.term_weights[g] = check_weights(
                {t: getattr(term, "weight", 1.0) for t, term in terms.items()}, f"loss.{g}"
            )
            self.terms[g] = nn.ModuleDict(dict(terms))

    def active(self, group: str) -> bool:
        """Whether ``group`` contributes (its weight and at least one term weight are > 0)."""
        return self.weights[group] > 0 and any(w > 0 for w in self.term_weights[group].values())

    def forward(
        self, outputs: dict[str, Tensor], batch: dict[str, Tensor]
    ) -> tuple[Tensor, dict[str, Tensor]]:
        """(total loss (), logs) with logs ``loss/<sub-term>`` (as the term returns it, i.e. times
        its term weight), ``loss_group/<group>`` (their sum, before the group weight) and ``loss``."""
        logs: dict[str, Tensor] = {}
        total = None
        for g, terms in self.terms.items():
            if not self.active(g):
                continue
            group_total = None
            for t, term in terms.items():
                if self.term_weights[g][t] == 0:
                    continue
                parts = term(outputs, batch)
                for name, value in parts.items():
                    key = f"loss/{name}"
                    if key in logs:
                        raise ValueError(f"loss sub-term name {name!r} (group {g}, term {t}) is used twice")
                    logs[key] = value.detach()
                value = torch.stack(list(parts.values())).sum()
                group_total = value if group_total is None else group_total + value
            logs[f"loss_group/{g}"] = group_total.detach()
            weighted = self.weights[g] * group_total
            total = weighted if total is None else total + weighted
        if total is None:
            raise ValueError("every loss group has weight 0: nothing to train")
        logs["loss"] = total.detach()
        return total, logs
