"""A small 2D U-Net (Ronneberger et al. 2015), used twice: depth-image segmentation and the occupancy planes.

Encoder: ``depth`` levels of (conv 3x3, GroupNorm, ReLU) x 2 with channel widths ``base * 2**level``, each level
after the first preceded by 2x2 max pooling; decoder: bilinear upsampling, concatenation with the skip, the same
double convolution; a 1x1 convolution to ``out_channels``. Any input size works (inputs are padded to a multiple of
``2**(depth - 1)`` and the output cropped back).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn import functional as F

__all__ = ["UNet2d"]


def _groups(channels: int) -> int:
    for g in (8, 4, 2):
        if channels % g == 0:
            return g
    return 1


class _DoubleConv(nn.Sequential):
    def __init__(self, cin: int, cout: int) -> None:
        super().__init__(
            nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.GroupNorm(_groups(cout), cout), nn.ReLU(inplace=True),
            nn.Conv2d(cout, cout, 3, padding=1, bias=False), nn.GroupNorm(_groups(cout), cout), nn.ReLU(inplace=True),
        )


class UNet2d(nn.Module):
    """U-Net mapping (B, in_channels, H, W) -> (B, out_channels, H, W).

    Args:
        in_channels: input channels.
        out_channels: output channels.
        base: channels of the first level.
        depth: number of levels (>= 1).
    """

    def __init__(self, in_channels: int, out_channels: int, base: int = 16, depth: int = 3) -> None:
        super().__init__()
        if depth < 1:
            raise ValueError("depth must be >= 1")
        widths = [base * 2**i for i in range(depth)]
        self.down = nn.ModuleList()
        cin = in_channels
        for w in widths:
            self.down.append(_DoubleConv(cin, w))
            cin = w
        self.up = nn.ModuleList(_DoubleConv(widths[i + 1] + widths[i], widths[i]) for i in reversed(range(depth - 1)))
        self.head = nn.Conv2d(widths[0], out_channels, 1)
        self.depth = depth

    def forward(self, x: Tensor) -> Tensor:
        h, w = x.shape[-2:]
        m = 2 ** (self.depth - 1)
        pad_h, pad_w = (-h) % m, (-w) % m
        if pad_h or pad_w:
            x = F.pad(x, (0, pad_w, 0, pad_h))
        skips = []
        for i, block in enumerate(self.down):
            if i > 0:
                x = F.max_pool2d(x, 2)
            x = block(x)
            skips.append(x)
        for block, skip in zip(self.up, reversed(skips[:-1])):
            x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = block(torch.cat([x, skip], dim=1))
        return self.head(x)[..., :h, :w]
