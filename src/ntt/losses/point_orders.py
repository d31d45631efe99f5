"""Point-order equivalence of map elements: which orders of its P points describe the same element.

A GT element is equivalent under a class-dependent set of point orders (MapTR's permutation
equivalence):

``"line"``     the two directions (dividers, boundaries; by default also centerlines);
``"polygon"``  both directions x all P cyclic shifts (crossings: an unclosed ring of P points);
``"directed"`` only its own order (e.g. to make centerlines carry the driving direction).

A prediction is compared with a GT element in the best of its orders (:func:`min_order_l1`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import torch
from torch import Tensor

ORDER_KINDS = ("line", "polygon", "directed")


@functools.cache
def point_orders(kind: str, num_points: int) -> Tensor:
    """The distinct equivalent point orders (S, P) int64 of one element kind: S = 1 (directed),
    2 (line) or 2 P (polygon), the identity first (built once per kind and P; read-only)."""
    if kind not in ORDER_KINDS:
        raise ValueError(f"unknown point-order kind {kind!r}, expected one of {ORDER_KINDS}")
    idx = torch.arange(num_points)
    if kind == "polygon":
        shifts = [torch.roll(idx, -s) for s in range(num_points)]
        return torch.stack(shifts + [s.flip(0) for s in shifts])
    return torch.stack([idx, idx.flip(0)] if kind == "line" else [idx])


def min_order_l1(pred: Tensor, gt: Tensor, orders: Tensor) -> Tensor:
    """Mean point L1 (K, Q) of predictions (K, Q, P, 2) against GT (K, P, 2), each GT taken in
    the best of its equivalent orders (S, P)."""
    return (pred.unsqueeze(2) - gt[:, None, orders]).abs().mean(dim=(-1, -2)).amin(dim=-1)


def kind_groups(
    class_orders: Sequence[str], gt_class: Tensor, where: Tensor, num_points: int
) -> list[tuple[Tensor, Tensor]]:
    """[(orders (S, P), indices (K, gt_class.dim()) of the entries of ``where`` whose class has that
    order kind)] for each kind the classes use (``class_orders``: one kind per class): an
    element's cost depends on its kind (classes outside [0, C) must not be in ``where``)."""
    kinds = list(dict.fromkeys(class_orders))
    kind_of_class = torch.tensor([kinds.index(k) for k in class_orders], device=gt_class.device)
    kind = kind_of_class[gt_class.clamp(0, len(class_orders) - 1)]
    return [
        (point_orders(k, num_points).to(gt_class.device), (where & (kind == i)).nonzero())
        for i, k in enumerate(kinds)
    ]


__all__ = ["ORDER_KINDS", "point_orders", "min_order_l1", "kind_groups"]
