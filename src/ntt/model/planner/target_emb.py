"""tgt+emb (Table 3): the target planner with a learnt embedding instead of the navigation
feature P - the same P for every sample, i.e. no intent input at all."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn

from ntt.model.planner.base import expand_query
from ntt.model.planner.ntt import TargetPlanner


class TargetEmbPlanner(TargetPlanner):
    """P = a learnt vector (D,) broadcast to the batch. Args as :class:`TargetPlanner`."""

    def __init__(self, dim: int = 64, **kwargs: Any):
        super().__init__(dim, **kwargs)
        self.embedding = nn.Parameter(0.02 * torch.randn(dim))

    def intent(self, batch: dict[str, Tensor]) -> Tensor:
        return expand_query(self.embedding, batch["nav_path"].shape[0])
