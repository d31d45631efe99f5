"""The loss interface: every loss is a named module returning its named scalar sub-terms."""

from __future__ import annotations

from torch import Tensor, nn


class LossTerm(nn.Module):
    """Base of every loss.

    ``forward(outputs, batch) -> dict[str, Tensor]``: named scalar sub-terms (e.g. ``map_cls``,
    ``map_pts``), each already multiplied by its own weight, so the loss is their sum; the
    stage weights (w_m, w_a, w_t, w_p of NTT_METHOD.md section 6) are applied by the caller.
    ``outputs`` is the model's output dict (see docs/architecture.md); a loss may cache derived
    tensors in it under documented keys (see :data:`ntt.losses.matching.AGENT_MATCH_KEY`).
    """

    name: str = "loss"

    def forward(self, outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        raise NotImplementedError
