"""EINet's camera branch (paper §III-A): ResNet encoder, cross-view transformer blocks, depth decoder.

Shapes for the paper preset, B frames of 6 images at 352 x 640:
encoder features per view 64 @ 176x320, 64 @ 88x160, 128 @ 44x80, 256 @ 22x40, 512 @ 11x20; at each of the
four deepest scales the 6 views are pooled to 11 x 20, their 6 x 220 tokens attend jointly (pre-norm blocks,
learned position embeddings: our choice, the paper is silent), and the result is upsampled and added back
(SurroundDepth's idea, with 4 blocks per scale); a Monodepth2-style decoder (16/32/64/128/256 channels)
gives a sigmoid disparity at the input resolution, mapped to depth in [0.1, 80] m.
"""

from __future__ import annotations

import torch
from torch import nn

from ..layers.backbones import resnet_channels, torchvision_backbone
from .config import EINetConfig


class CrossViewBlocks(nn.Module):
    """Joint self-attention over all views' tokens at one scale; residual, so it starts near identity."""

    def __init__(self, channels: int, views: int, grid: tuple[int, int], blocks: int, heads: int):
        super().__init__()
        self.grid = grid
        self.position = nn.Parameter(torch.zeros(1, views * grid[0] * grid[1], channels))
        layer = nn.TransformerEncoderLayer(channels, heads, 4 * channels, dropout=0.0, batch_first=True,
                                           norm_first=True)
        self.blocks = nn.TransformerEncoder(layer, blocks, enable_nested_tensor=False)

    def forward(self, x: torch.Tensor, views: int) -> torch.Tensor:
        bv, c, h, w = x.shape
        pooled = nn.functional.adaptive_avg_pool2d(x, self.grid)  # (B*V, C, gh, gw)
        tokens = pooled.reshape(bv // views, views, c, -1).permute(0, 1, 3, 2).reshape(bv // views, -1, c)
        mixed = self.blocks(tokens + self.position) - tokens  # what the attention adds
        mixed = mixed.reshape(bv // views, views, -1, c).permute(0, 1, 3, 2).reshape(bv, c, *self.grid)
        return x + nn.functional.interpolate(mixed, size=(h, w), mode="bilinear", align_corners=False)


class DepthDecoder(nn.Module):
    """Monodepth2-style: upconv, x2 upsample, skip concat, conv; sigmoid disparity at scale 0."""

    def __init__(self, encoder_channels: list[int], channels: tuple[int, ...]):
        super().__init__()
        self.up0, self.up1 = nn.ModuleList(), nn.ModuleList()
        for i in range(4, -1, -1):
            c_in = encoder_channels[-1] if i == 4 else channels[i + 1]
            self.up0.append(nn.Sequential(nn.Conv2d(c_in, channels[i], 3, padding=1), nn.ELU(inplace=True)))
            c_skip = encoder_channels[i - 1] if i > 0 else 0
            self.up1.append(nn.Sequential(nn.Conv2d(channels[i] + c_skip, channels[i], 3, padding=1),
                                          nn.ELU(inplace=True)))
        self.disparity = nn.Conv2d(channels[0], 1, 3, padding=1)

    def forward(self, features: list[torch.Tensor]) -> torch.Tensor:
        x = features[-1]
        for step, i in enumerate(range(4, -1, -1)):
            x = nn.functional.interpolate(self.up0[step](x), scale_factor=2, mode="nearest")
            if i > 0:
                x = torch.cat([x, features[i - 1]], dim=1)
            x = self.up1[step](x)
        return torch.sigmoid(self.disparity(x))


class CameraBranch(nn.Module):
    def __init__(self, cfg: EINetConfig, views: int = 6):
        super().__init__()
        resnet = torchvision_backbone(cfg.encoder, cfg.pretrained)
        self.stem = nn.Sequential(resnet.conv1, resnet.bn1, resnet.relu)
        self.pool = resnet.maxpool
        self.layers = nn.ModuleList([resnet.layer1, resnet.layer2, resnet.layer3, resnet.layer4])
        channels = resnet_channels(resnet)
        self.channels = channels
        self.cross_view = nn.ModuleList([CrossViewBlocks(c, views, cfg.cvt_grid, cfg.cvt_blocks, cfg.cvt_heads)
                                         for c in channels[1:]])
        self.decoder = DepthDecoder(channels, cfg.decoder_channels)
        self.min_disp, self.max_disp = 1 / cfg.max_depth, 1 / cfg.min_depth
        self.views = views

    def encode(self, images: torch.Tensor) -> list[torch.Tensor]:
        """(B, V, 3, H, W) normalised images -> five feature maps of the B*V views (before cross-view)."""
        x = self.stem(images.flatten(0, 1))
        features = [x]
        x = self.pool(x)
        for layer in self.layers:
            x = layer(x)
            features.append(x)
        return features

    def decode(self, features: list[torch.Tensor], views: int) -> torch.Tensor:
        """Cross-view blocks, then the depth decoder: -> (B, V, H, W) depth in [min_depth, max_depth]."""
        features = features[:1] + [cvt(f, views) for cvt, f in zip(self.cross_view, features[1:])]
        disparity = self.decoder(features)
        disparity = disparity.reshape(-1, views, *disparity.shape[-2:]).float()
        return 1 / (self.min_disp + (self.max_disp - self.min_disp) * disparity)

    def forward(self, images: torch.Tensor) -> dict:
        b, v = images.shape[:2]
        features = self.encode(images)
        deepest = features[-1]
        return {"depth": self.decode(features, v), "encoder_features": deepest.reshape(b, v, *deepest.shape[1:]),
                "levels": features}  # the five encoder outputs of the B*V views (EINet+'s appearance path)
