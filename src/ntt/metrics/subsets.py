"""Evaluation subsets of a batch: which samples each reported metric group averages over.

**LEAK: ``turning`` and ``command`` are derived from the ground-truth future** (see
:mod:`ntt.sample.labels`); here they only SELECT samples for evaluation, never feed a model.
``decision`` is not: it reads the route, the lane graph and the ego's past (see
:mod:`ntt.sample.decision`).

:class:`SubsetMetric` is the base of the metrics that match once per batch and keep their states
per subset (MapAP, DetectionAP, MotionMetrics), so :class:`~ntt.metrics.suite.EvalSuite` holds
one of each for all its subsets.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import torch
from torch import Tensor
from torchmetrics import Metric

from ntt.vocabulary import LEFT, RIGHT, STRAIGHT

SUBSETS = ("all", "turning", "decision", "straight", "cmd_right", "cmd_left", "cmd_straight")


def check_subsets(names: Iterable[str]) -> tuple[str, ...]:
    """``names`` as a tuple; ValueError unless it is a non-empty selection from :data:`SUBSETS`."""
    names = tuple(names)
    unknown = sorted(set(names) - set(SUBSETS))
    if unknown or not names:
        raise ValueError(f"subsets must be a non-empty selection from {list(SUBSETS)}, got unknown {unknown}")
    return names


def subset_masks(batch: Mapping[str, Tensor], names: Iterable[str] = SUBSETS) -> dict[str, Tensor]:
    """(B,) bool mask per subset name: ``all``; ``turning`` / ``straight`` (= not turning) from
    ``batch['turning']``; ``cmd_right`` / ``cmd_left`` / ``cmd_straight`` from ``batch['command']``
    (LEAK, selection only); ``decision`` from ``batch['decision']``. Only the keys the named
    subsets need are read."""
    names = check_subsets(names)
    masks = {
        "all": lambda: torch.ones_like(batch["ego_future_mask"][:, 0], dtype=torch.bool),
        "turning": lambda: batch["turning"].bool(),  # LEAK (from GT future): selects the subset only
        "straight": lambda: ~batch["turning"].bool(),  # LEAK (from GT future)
        "decision": lambda: batch["decision"].bool(),  # route + lane graph + ego past (no GT future)
        "cmd_right": lambda: batch["command"] == RIGHT,  # LEAK (from GT future)
        "cmd_left": lambda: batch["command"] == LEFT,  # LEAK (from GT future)
        "cmd_straight": lambda: batch["command"] == STRAIGHT,  # LEAK (from GT future)
    }
    return {name: masks[name]() for name in names}


class SubsetMetric(Metric):
    """Base of the metrics whose matching runs once per batch for every evaluation subset.

    The matching of one sample does not depend on the other samples, so a subset only decides
    which samples' matched items enter its values: each subclass matches the whole batch once and
    keeps, per item, the subsets of its sample (a ``cat`` state) or per-subset ``sum`` states.

    Args:
        subset_names: None (default) = one unnamed subset: ``update(..., where=(B,) | None)``
            selects its samples and ``compute()`` gives the plain keys. A tuple of S distinct
            names (no ``/``) = ``update`` also takes ``subsets`` (B, S) bool (sample b is in
            subset s) and ``compute()`` gives ``<name>/<key>`` for every name.
    """

    full_state_update = False

    def __init__(self, subset_names: Iterable[str] | None = None, **kwargs) -> None:
        super().__init__(**kwargs)
        if subset_names is not None:
            subset_names = tuple(subset_names)
            if not subset_names or len(set(subset_names)) != len(subset_names):
                raise ValueError(f"subset_names must be distinct and non-empty, got {subset_names}")
            if any(not isinstance(n, str) or not n or "/" in n for n in subset_names):
                raise ValueError(f"subset_names must be non-empty strings without '/', got {subset_names}")
        self.subset_names = subset_names
        self.num_subsets = 1 if subset_names is None else len(subset_names)

    def membership(
        self, batch_size: int, where: Tensor | None, subsets: Tensor | None, device: torch.device
    ) -> tuple[Tensor, Tensor | None]:
        """(membership (B', S) bool of the B' samples in at least one subset, their mask (B,)
        bool or None when that is every sample) from ``where`` (B,) bool | None (applies to every
        subset) and ``subsets`` (B, S) bool (required iff the metric has ``subset_names``)."""
        name = type(self).__name__
        if (subsets is None) != (self.subset_names is None):
            raise ValueError(
                f"{name}.update takes `subsets` (B, S) bool exactly when built with subset_names"
            )
        if subsets is None:
            member = torch.ones(batch_size, 1, dtype=torch.bool, device=device)
        elif subsets.shape != (batch_size, self.num_subsets):
            raise ValueError(
                f"{name}.update expects subsets ({batch_size}, {self.num_subsets}) bool for "
                f"{self.subset_names}, got {tuple(subsets.shape)}"
            )
        else:
            member = subsets.bool().to(device)
        if where is not None:
            if where.shape != (batch_size,):
                raise ValueError(
                    f"{name}.update expects where ({batch_size},) bool, got {tuple(where.shape)}"
                )
            member = member & where.bool().to(device)[:, None]
        used = member.any(dim=1)
        if bool(used.all()):
            return member, None
        return member[used], used

    def subset_values(self) -> list[dict[str, float]]:
        """The metric's values, one dict per subset (in ``subset_names`` order)."""
        raise NotImplementedError

    def compute(self) -> dict[str, float]:
        values = self.subset_values()
        if self.subset_names is None:
            return values[0]
        return {
            f"{n}/{k}": v for n, vals in zip(self.subset_names, values, strict=True) for k, v in vals.items()
        }


def select_samples(used: Tensor | None, *tensors: Tensor) -> tuple[Tensor, ...]:
    """The samples (leading dim) of every tensor selected by ``used`` (B,) bool (all if None)."""
    if used is None:
        return tensors
    return tuple(x[used] for x in tensors)
