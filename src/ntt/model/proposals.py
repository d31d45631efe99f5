"""Dense proposals: the first stage of the two-stage map and agent decoders (CenterNet-style).

A small convolutional head on the BEV feature map ``bev_map`` (B, D, h, w) predicts, for every
cell and class c,

* a **centre heatmap** logit: does the anchor of an instance of class c lie in this cell (a map
  element's anchor is the arc-length midpoint of a line or the centroid of a polygon,
  :func:`ntt.losses.proposal_loss.element_anchors`; an agent's is its box centre);
* that instance's **P points** (m), predicted as offsets from the cell centre in normalized BEV
  coordinates (:class:`ntt.model.layers.BEVBox`): a map element's P = 20 points, an agent's
  centre (P = 1).

The proposal grid can be finer than ``bev_map``: with ``upsample`` r > 1 each feature cell
predicts the heatmaps and points of its r x r sub-cells (the 1 x 1 convolutions output r^2 times
the channels, rearranged by ``pixel_shuffle``), so the grid is (r h, r w) at a fraction of the
cost of a convolution at that resolution. Parallel lanes 3.5 m apart fall into neighbouring 2 m
cells, where the 3 x 3 suppression below keeps one of them; on 1 m cells, with the suppression
still +-2 m wide, they stay apart.

:func:`select_proposals` keeps the local maxima of the heatmaps (a max-pool over 3 x 3 cells of
``bev_map``, i.e. 2 r + 1 proposal cells: CenterNet's non-maximum suppression) and takes the Q
highest over cells and classes; their points are the decoder queries' initial reference points
(two-stage Deformable DETR, DINO's query selection: the positions come from the proposals, the
content queries stay learnt). Every cell is supervised
densely (:mod:`ntt.losses.proposal_loss`), so the proposals learn in far fewer steps than
Hungarian-matched queries; the decoder then refines them. The selection is detached: the
proposal head learns from its dense loss only.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE
from ntt.model.layers import BEVBox

HEATMAP_PRIOR = 0.01  # initial heatmap probability (CenterNet / focal-loss bias initialisation)


class CentreProposalHead(nn.Module):
    """``bev_map`` (B, D, h, w) -> (heatmap logits (B, C, H, W), points (B, C, H, W, P, 2) m: the
    cell centre + predicted offsets, in normalized BEV coordinates), on the proposal grid
    (H, W) = (r h, r w).

    Args:
        dim: channels D of ``bev_map``.
        num_classes: classes C.
        num_points: P points per instance.
        x_range, y_range: the BEV range (m) ``bev_map`` covers.
        upsample: r, proposal cells per ``bev_map`` cell and axis (1: the map's own cells).
    """

    def __init__(
        self,
        dim: int,
        num_classes: int,
        num_points: int,
        x_range: tuple[float, float] = BEV_X_RANGE,
        y_range: tuple[float, float] = BEV_Y_RANGE,
        upsample: int = 1,
    ):
        super().__init__()
        if upsample < 1:
            raise ValueError(f"CentreProposalHead upsample must be >= 1, got {upsample}")
        self.num_classes, self.num_points, self.upsample = num_classes, num_points, upsample
        self.bev_box = BEVBox(tuple(x_range), tuple(y_range))
        self.trunk = nn.Sequential(nn.Conv2d(dim, dim, 3, padding=1), nn.ReLU(inplace=True))
        sub = upsample * upsample  # output channels (c, i, j) for sub-cell (i, j), pixel_shuffle's order
        self.heatmap = nn.Conv2d(dim, num_classes * sub, 1)
        self.offsets = nn.Conv2d(dim, num_classes * num_points * 2 * sub, 1)
        nn.init.constant_(self.heatmap.bias, -math.log((1.0 - HEATMAP_PRIOR) / HEATMAP_PRIOR))
        nn.init.zeros_(self.offsets.weight)  # the first proposals are points at their cell centre
        nn.init.zeros_(self.offsets.bias)

    @property
    def window(self) -> int:
        """The suppression window of :func:`select_proposals` on this head's grid, in its cells:
        3 x 3 cells of ``bev_map`` (2 r + 1 proposal cells)."""
        return 2 * self.upsample + 1

    def cell_centres(self, h: int, w: int, device: torch.device) -> Tensor:
        """Normalized centres (h, w, 2) of the map's cells (raster order)."""
        return self.bev_box.normalize(self.bev_box.cell_centres(h, w).to(device)).view(h, w, 2)

    def forward(self, bev_map: Tensor) -> tuple[Tensor, Tensor]:
        b, _, h, w = bev_map.shape
        f = self.trunk(bev_map)
        h, w = h * self.upsample, w * self.upsample
        heatmap = F.pixel_shuffle(self.heatmap(f), self.upsample)  # (B, C, H, W)
        offsets = F.pixel_shuffle(self.offsets(f), self.upsample)
        offsets = offsets.view(b, self.num_classes, self.num_points, 2, h, w)
        centres = self.cell_centres(h, w, bev_map.device)  # (H, W, 2)
        points = centres[None, None, :, :, None] + offsets.permute(0, 1, 4, 5, 2, 3)  # normalized
        return heatmap, self.bev_box.to_meters(points)


def select_proposals(
    heatmap: Tensor, points: Tensor, k: int, window: int = 3
) -> tuple[Tensor, Tensor, Tensor]:
    """The k best proposals: local maxima (``window`` x ``window`` cells, odd) of the sigmoid
    heatmaps, highest first.

    heatmap (B, C, h, w) logits; points (B, C, h, w, P, 2) (any unit). Returns points (B, k, P, 2), class
    (B, k) int64 and score (B, k) in [0, 1]; detached. ValueError when k exceeds C * h * w.
    """
    b, c, h, w = heatmap.shape
    if k > c * h * w:
        raise ValueError(f"{k} map queries but only {c * h * w} proposal cells x classes")
    if window < 1 or window % 2 == 0:
        raise ValueError(f"select_proposals window must be odd and >= 1, got {window}")
    with torch.no_grad():
        prob = heatmap.sigmoid()
        peak = prob == F.max_pool2d(prob, window, stride=1, padding=window // 2)
        score, idx = (prob * peak).flatten(1).topk(k, dim=1)  # suppressed cells score 0
        chosen = (
            points.detach().flatten(1, 3).gather(1, idx[..., None, None].expand(-1, -1, *points.shape[-2:]))
        )
    return chosen, idx // (h * w), score


__all__ = ["CentreProposalHead", "select_proposals", "HEATMAP_PRIOR"]
