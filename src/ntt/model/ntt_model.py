"""The whole model: scene encoder -> map decoder -> agent decoder -> (optional) planner.

``NTTModel.forward(batch)`` returns one dict with the keys of docs/architecture.md "Model
outputs" plus ``bev_xy`` (N_bev, 2, token centres in meters), ``scene_tokens``
(B, Q_m + Q_a, D) = concat(E_M, E_A) and ``scene_mask`` (B, Q_m + Q_a) bool (all True: every
decoded query is a token; planners weigh them by their class scores themselves). The planner is
called as ``planner(scene, batch) -> dict`` with ``scene`` = everything above; its outputs
(``plan``, ``target_*``) are merged into the result.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ntt.model.agent_decoder import AgentDecoder
from ntt.model.encoder.base import SceneEncoder
from ntt.model.map_decoder import MapDecoder


class NTTModel(nn.Module):
    """Scene encoder + map decoder + agent decoder (+ planner, None for perception-only stage 1).

    ``dim``: the token width D every part must have (``model.dim`` of ``conf/model``, which each
    part's config reads; None: the encoder's). A planner without a ``dim`` (the rule-based ones)
    has no tokens to match.
    """

    def __init__(
        self,
        encoder: SceneEncoder,
        map_decoder: MapDecoder,
        agent_decoder: AgentDecoder,
        planner: nn.Module | None = None,
        dim: int | None = None,
    ):
        super().__init__()
        dim = encoder.dim if dim is None else dim
        widths = {"encoder": encoder.dim, "map decoder": map_decoder.dim, "agent decoder": agent_decoder.dim}
        if getattr(planner, "dim", None) is not None:
            widths["planner"] = planner.dim
        if any(w != dim for w in widths.values()):
            raise ValueError(f"token widths differ from model.dim={dim}: {widths}")
        self.encoder, self.map_decoder, self.agent_decoder, self.planner = (
            encoder,
            map_decoder,
            agent_decoder,
            planner,
        )

    def forward(self, batch: dict[str, Tensor], run_planner: bool = True) -> dict[str, Tensor]:
        out = dict(self.encoder(batch))
        out.update(self.map_decoder(out))
        out.update(self.agent_decoder(out))
        tokens = torch.cat([out["map_tokens"], out["agent_tokens"]], dim=1)
        out["scene_tokens"] = tokens
        out["scene_mask"] = torch.ones(tokens.shape[:2], dtype=torch.bool, device=tokens.device)
        if run_planner and self.planner is not None:
            out.update(self.planner(dict(out), batch))
        return out


__all__ = ["NTTModel"]
