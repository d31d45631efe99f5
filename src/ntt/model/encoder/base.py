"""The scene-encoder interface: what any BEV encoder (raster CNN today, cameras later) returns."""

from __future__ import annotations

from torch import Tensor, nn


class SceneEncoder(nn.Module):
    """Base class of scene encoders.

    ``forward(batch) -> dict`` with
        ``bev_tokens`` (B, N, D)  BEV feature tokens
        ``bev_pos``    (B, N, D)  their positional encoding (added to keys in cross-attention)
        ``bev_map``    (B, D, h, w) the tokens as a raster-ordered map (N = h * w), which
                                  deformable attention samples (:mod:`ntt.model.bev_attention`)
        ``bev_xy``     (N, 2)     each token's cell centre in the ego frame (m), tokens in
                                  raster order (row-major from the front-left cell)
    and the attribute ``dim`` (D). The decoders depend on nothing else, so a camera encoder
    that fills these keys from ``batch["images"]`` can replace the raster encoder.
    """

    dim: int

    def forward(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        raise NotImplementedError
