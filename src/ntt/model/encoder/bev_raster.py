"""The raster scene encoder: the sensor BEV raster (B, C, 120, 60) -> BEV tokens.

A small ResNet (BasicBlocks) strides the raster down by ``stem_stride * prod(strides)`` (8 by
default: 120 x 60 cells -> 15 x 8 tokens). Token ``n = i * W + j`` is feature-map cell
``(i, j)``; its centre in the ego frame follows the raster convention of :mod:`ntt.frames`
(row 0 = front edge, column 0 = left edge), with the BEV range split evenly over the token grid:
``x = x_max - (i + 0.5) * (x_max - x_min) / H``, ``y = y_max - (j + 0.5) * (y_max - y_min) / W``.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE
from ntt.model.encoder.base import SceneEncoder
from ntt.model.layers import sine_embedding, token_centres


class BasicBlock(nn.Module):
    """ResNet BasicBlock: two 3x3 conv + BN, identity (or 1x1 conv) shortcut.

    (B, C_in, H, W) -> (B, C_out, ceil(H / stride), ceil(W / stride)).
    """

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_ch)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or in_ch != out_ch:
            self.shortcut = nn.Sequential(
                nn.Conv2d(in_ch, out_ch, 1, stride, bias=False), nn.BatchNorm2d(out_ch)
            )

    def forward(self, x: Tensor) -> Tensor:
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return self.relu(y + self.shortcut(x))


class BEVRasterEncoder(SceneEncoder):
    """ResNet-style CNN over ``batch["raster"]`` (B, in_channels, H, W) float in [0, 1].

    Args:
        in_channels: raster channels (8: drivable, dividers, boundaries, crossings, 4 occupancy frames).
        dim: token width D.
        widths: channels of each ResNet stage.
        strides: stride of the first block of each stage (same length as ``widths``).
        blocks_per_stage: BasicBlocks per stage.
        stem_stride: stride of the 3x3 stem convolution (total stride = stem_stride * prod(strides)).
        pos_scale: ``scale`` (m) of the sine positional encoding (see :func:`sine_embedding`).
        x_range, y_range: the BEV range (m) the raster covers.
        channels_last: run the CNN in the channels-last memory layout (NHWC; its weights too):
            the same function, ~1.2x faster forward + backward on CPU (oneDNN) and the layout
            tensor cores prefer; the tokens come out contiguous without a copy.
        map_stride: stride of ``bev_map`` (the map deformable attention samples). None: the token
            stride (``bev_map`` is the tokens as a map). A finer stride taps the last block whose
            output has it and adds the upsampled tokens (a one-level FPN: ``bev_map = W_l tap +
            upsample(tokens)``), so decoders read finer detail without more tokens.
    """

    def __init__(
        self,
        in_channels: int = 8,
        dim: int = 64,
        widths: tuple[int, ...] = (32, 64, 64),
        strides: tuple[int, ...] = (2, 2, 1),
        blocks_per_stage: int = 1,
        stem_stride: int = 2,
        pos_scale: float = 1.0,
        x_range: tuple[float, float] = BEV_X_RANGE,
        y_range: tuple[float, float] = BEV_Y_RANGE,
        channels_last: bool = True,
        map_stride: int | None = None,
    ):
        super().__init__()
        if len(widths) != len(strides) or not widths:
            raise ValueError(f"widths {widths} and strides {strides} must be non-empty and of equal length")
        if blocks_per_stage < 1:
            raise ValueError(f"blocks_per_stage must be >= 1, got {blocks_per_stage}")
        self.dim, self.in_channels, self.pos_scale = dim, in_channels, pos_scale
        self.x_range, self.y_range = tuple(x_range), tuple(y_range)
        self.stem = nn.Sequential(
            nn.Conv2d(in_channels, widths[0], 3, stem_stride, 1, bias=False),
            nn.BatchNorm2d(widths[0]),
            nn.ReLU(inplace=True),
        )
        blocks: list[nn.Module] = []
        c = widths[0]
        for width, stride in zip(widths, strides, strict=True):
            for k in range(blocks_per_stage):
                blocks.append(BasicBlock(c, width, stride if k == 0 else 1))
                c = width
        self.stages = nn.Sequential(*blocks)
        self.proj = nn.Conv2d(c, dim, 1)
        block_strides = [
            stem_stride * math.prod(strides[: i // blocks_per_stage + 1]) for i in range(len(blocks))
        ]
        token_stride = block_strides[-1]
        self.map_stride = token_stride if map_stride is None else map_stride
        self.tap: int | None = None  # index of the block whose output feeds bev_map (None: the tokens)
        if self.map_stride != token_stride:
            if self.map_stride not in block_strides:
                raise ValueError(
                    f"map_stride {map_stride} is none of the blocks' strides {sorted(set(block_strides))}"
                )
            self.tap = max(i for i, st in enumerate(block_strides) if st == self.map_stride)
            self.lateral = nn.Conv2d(blocks[self.tap].conv2.out_channels, dim, 1)
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        self.to(memory_format=self.memory_format)  # conv weights; loading a state dict keeps the layout

    def forward(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        raster = batch["raster"]
        if raster.ndim != 4 or raster.shape[1] != self.in_channels:
            raise ValueError(f"raster must be (B, {self.in_channels}, H, W), got {tuple(raster.shape)}")
        raster = raster.contiguous(memory_format=self.memory_format)
        x = self.stem(raster)
        tap = None
        for i, block in enumerate(self.stages):
            x = block(x)
            if i == self.tap:
                tap = x
        f = self.proj(x)  # (B, D, h, w)
        b, d, h, w = f.shape
        xy = token_centres(h, w, self.x_range, self.y_range).to(f.device)  # (N, 2)
        pos = sine_embedding(xy, d, self.pos_scale).to(f.dtype)
        return {
            "bev_tokens": f.flatten(2).transpose(1, 2),  # (B, N, D), N = h * w in raster order
            # (B, D, h', w'): the map deformable attention samples (the tokens, or finer: map_stride)
            "bev_map": f if tap is None else self.lateral(tap) + F.interpolate(f, size=tap.shape[-2:]),
            "bev_pos": pos.unsqueeze(0).expand(b, -1, -1),
            "bev_xy": xy,
        }
