"""An inference fast path for the target planners: the same forward as TorchScript instead of
~200 eager Python-dispatched ops.

At batch 1 on a CPU the planner is op-overhead bound (docs/benchmarks.md, "Planner latency").
Here the candidate sampler (:func:`ntt.model.planner.candidates.sample_candidates`, whose shapes
depend on the data) runs ``torch.jit.script``-ed, and everything after it
(:meth:`TargetPlanner.plan_from_candidates`: intent P, target head, argmax, completion) as a
``torch.jit.trace`` + ``torch.jit.freeze`` graph with the weights folded in as constants. The
outputs are those of the eager planner in eval mode (tests: float tolerance, several N_t, both
token-mask variants, batch sizes).

Limits: eval only (no teacher forcing, no gradient); a **snapshot** of the weights at the first
call (freeze again after loading other weights); one graph per input shape (batch size, token
mask present or not, ...) traced on first use (~0.1-0.5 s each); planners whose forward after the
sampler makes a data-dependent Python decision (``traceable = False``: ``TargetCmdPlanner``
checks its commands) are refused, since a trace would silently drop that decision.
``torch.jit`` is deprecated in recent PyTorch: this is an optional path, the eager planner is
the reference.
"""

from __future__ import annotations

import functools
import warnings
from typing import TYPE_CHECKING

import torch
from torch import Tensor, nn

from ntt.model.planner.base import scene_kv
from ntt.model.planner.candidates import sample_candidates

if TYPE_CHECKING:
    from ntt.model.planner.ntt import TargetPlanner


@functools.cache
def _scripted_sampler() -> torch.jit.ScriptFunction:
    """:func:`sample_candidates` compiled by ``torch.jit.script`` (once per process)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torch.jit is deprecated
        return torch.jit.script(sample_candidates)


class _AfterSampler(nn.Module):
    """plan_from_candidates as a module with tensor-only inputs (the token mask last, absent for
    the unmasked variant), so that it can be traced."""

    def __init__(self, planner: TargetPlanner):
        super().__init__()
        self.planner = planner

    def forward(
        self, batch: dict[str, Tensor], tokens: Tensor, cand: Tensor, cand_mask: Tensor, *token_mask: Tensor
    ) -> dict[str, Tensor]:
        return self.planner.plan_from_candidates(
            batch, tokens, token_mask[0] if token_mask else None, cand, cand_mask
        )


class _ReadKeys(dict):
    """A batch dict that records which keys are read."""

    def __init__(self, batch: dict[str, Tensor]):
        super().__init__(batch)
        self.read: list[str] = []

    def __getitem__(self, key: str) -> Tensor:
        self.read.append(key)
        return super().__getitem__(key)

    def get(self, key: str, default: Tensor | None = None) -> Tensor | None:
        if key in self:
            self.read.append(key)
        return super().get(key, default)


class FrozenTargetPlanner(nn.Module):
    """forward(scene, batch) -> the dict of ``planner(scene, batch)`` in eval mode (see the module
    docstring). Build it with :meth:`TargetPlanner.frozen`.

    Only the batch entries the planner reads after the sampler (found by one eager call on the
    first batch) are passed to the graph. A graph is traced per shape of the inputs other than
    N_t (those entries, E_s, token mask present or not), at N_t = 2 candidates (its ops then hold
    for every N_t >= 1).
    """

    def __init__(self, planner: TargetPlanner):
        super().__init__()
        if not planner.traceable:
            raise ValueError(
                f"{type(planner).__name__} cannot be frozen: its forward after the sampler makes a "
                "data-dependent Python decision, which a trace would silently drop"
            )
        self.planner = planner.eval()
        self.training = False
        self._batch_keys: tuple[str, ...] | None = None
        self._graphs: dict[tuple, torch.jit.ScriptModule] = {}

    def train(self, mode: bool = True) -> FrozenTargetPlanner:
        if mode:
            raise ValueError("FrozenTargetPlanner is for inference only; train the eager planner")
        return super().train(False)

    @torch.no_grad()
    def forward(self, scene: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        tokens, token_mask = scene_kv(scene)
        points, sampler = scene["map_points"], self.planner.sampler
        constants = sampler.constants(points.device, points.dtype, points.shape[0])
        cand, cand_mask = _scripted_sampler()(scene["map_logits"], points, constants, sampler.scalars)
        if self._batch_keys is None:
            read = _ReadKeys(batch)
            self.planner.plan_from_candidates(read, tokens, token_mask, cand, cand_mask)
            self._batch_keys = tuple(dict.fromkeys(read.read))
        inputs = {k: batch[k] for k in self._batch_keys}
        masks = () if token_mask is None else (token_mask,)
        key = (*((v.shape, v.dtype) for v in inputs.values()), tokens.shape, tokens.dtype, bool(masks))
        if key not in self._graphs:
            self._graphs[key] = self._trace(inputs, tokens, masks)
        return dict(self._graphs[key](inputs, tokens, cand, cand_mask, *masks))

    def _trace(
        self, inputs: dict[str, Tensor], tokens: Tensor, masks: tuple[Tensor, ...]
    ) -> torch.jit.ScriptModule:
        B = tokens.shape[0]
        cand = tokens.new_zeros(B, 2, 2)  # N_t = 2: the broadcasting choices of every N_t >= 1
        cand_mask = torch.ones(B, 2, dtype=torch.bool, device=tokens.device)
        with warnings.catch_warnings():
            # shape checks are traced as constants (fine: one graph per shape); torch.jit warns
            # that it is deprecated
            warnings.simplefilter("ignore")
            module = _AfterSampler(self.planner).eval()
            return torch.jit.freeze(
                torch.jit.trace(module, (inputs, tokens, cand, cand_mask, *masks), strict=False)
            )
