"""The OverlapTransformer module without its NetVLAD head ("OT module" in EINet, paper §III).

Convolutions with kernels (k, 1) and strides (s, 1) collapse the height of a range image to 1 while every
column stays its own feature, then a 1x1 conv to d_model and one transformer encoder layer without
positional encoding turn the W columns into a sentence of W tokens (facts from haomo-ai/OverlapTransformer).
For 32 rows the stack is OT's 32-beam (Haomo) variant, the CVTNet encoder; for other heights (the
352-row pseudo range image) we stack (3, 1) convolutions of stride 2 until one row is left (our choice).
BatchNorm is left out as in OT, whose BN layers are never called. The 1x1 convolutions to d_model and the merge
have no bias, as OT's convLast1 and convLast2: with a bias a token can be that bias rather than a function of
its column, and at initialisation the descriptors of different places collapse (`bias=True` keeps the variant
that docs/baselines.md measured against this one).
"""

from __future__ import annotations

import torch
from torch import nn

_HAOMO_32 = [(2, 2, 16), (5, 1, 16), (3, 1, 32), (3, 1, 64), (3, 1, 64), (3, 1, 128), (3, 1, 128), (1, 2, 128)]


def pool_columns(image: torch.Tensor, factor: int) -> torch.Tensor:
    """Max-pool range-image columns by `factor` (the tiny presets): fewer tokens, yaw structure kept."""
    return image if factor == 1 else nn.functional.max_pool2d(image, (1, factor))


def height_collapse_layers(height: int, in_channels: int, width: int = 128) -> nn.Sequential:
    """(k, stride, out channels) convs that map `height` rows to exactly one row."""
    if height == 32:
        plan = _HAOMO_32
    else:
        plan, h, ch = [], height, 16
        while h > 1:
            k = 3 if h >= 3 else h
            s = 2 if h > 3 else 1
            plan.append((k, s, ch))
            h = (h - k) // s + 1
            ch = min(width, ch * 2)
    layers, c = [], in_channels
    for k, s, out in plan:
        layers += [nn.Conv2d(c, out, (k, 1), (s, 1), bias=False), nn.ReLU(inplace=True)]
        c = out
    if c != width:
        layers += [nn.Conv2d(c, width, 1, bias=False), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class OverlapModule(nn.Module):
    """(B, C, H, W) range image -> (B, W, out_channels) column tokens (out_channels: d_model by default;
    OverlapTransformer itself widens cat(conv, transformer) to 1024, CVTNet to 2 * d_model)."""

    def __init__(self, height: int, in_channels: int, d_model: int = 256, heads: int = 4, feedforward: int = 1024,
                 out_channels: int | None = None, bias: bool = False):
        super().__init__()
        self.collapse = height_collapse_layers(height, in_channels)
        self.to_model = nn.Sequential(nn.Conv2d(128, d_model, 1, bias=bias), nn.ReLU(inplace=True))
        self.transformer = nn.TransformerEncoderLayer(d_model, heads, feedforward, dropout=0.0, batch_first=True)
        self.merge = nn.Sequential(nn.Conv1d(2 * d_model, out_channels or d_model, 1, bias=bias), nn.ReLU(inplace=True))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        x = self.collapse(image)
        assert x.shape[2] == 1, f"height collapse left {x.shape[2]} rows"
        tokens = self.to_model(x)[:, :, 0].transpose(1, 2)  # (B, W, d)
        out = torch.cat([tokens, self.transformer(tokens)], dim=2)  # OT: cat(conv, transformer)
        return self.merge(out.transpose(1, 2)).transpose(1, 2)
