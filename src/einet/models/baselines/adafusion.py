"""AdaFusion (Lai et al. 2022): image and voxel CNNs fused late with learned modality weights.

Facts from the original code (MetaSLAM/AdaFusion; docs/baselines.md). Image branch: a VGG-like CNN (3x3 convs
64-64-64-128-128, four 2x max pools, BatchNorm on the last), in three stages; LiDAR branch: a 3-D CNN on the 72
x 72 x 48 binary occupancy grid (`occupancy`; 3x3x3 convs 32-64-128 with BatchNorm, 2x average pools), in three
stages. At each stage an attention branch reads the detached features: a single-head position self-attention (dk
4, dv 16, on a stride 2/2/1 map) and a channel self-attention (1x1 bottleneck to 16); the six maps are resized
to the last stage, concatenated (96 ch), 1x1 conv to 128 + BN + ReLU + global average pool -> one attention code
per modality; both codes -> MLP 256-64-32-2 -> sigmoid -> weights (w_img, w_pc). Descriptor = cat(w_img *
GAP(image features), w_pc * GAP(voxel features)), 256-d, not normalised (as the original). Loss: AdaFusion's
pairwise margin loss on L1 distances, m = 25, alpha = 1. Adaptations: six cameras share the image CNN and are
averaged into one image code and one image feature (the original reads one camera); each camera is resized to
300 x 400 (the original's input); the voxel grid spans +-36 m x +-36 m x -2..8 m (nuScenes streets; NCLT's is
+-20 m x 0-5 m). The released forward pools detached features, so no gradient reaches the two CNNs; we pool the
live features (the CNNs train) and keep the attention branch on detached ones; `detach_features=True` reproduces
the original.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from ..base import PlaceModel
from ..losses import pairwise_margin_loss, split_tuples
from ..presets import preset_config
from ..recipe import Recipe
from ..registry import register_model


@dataclass(frozen=True)
class AdaFusionConfig:
    image_height: int = 300
    image_width: int = 400
    image_channels: tuple[int, ...] = (64, 64, 64, 128, 128)
    voxel_pool: int = 1  # >1 max-pools the 72 x 72 x 48 grid first (tiny preset)
    voxel_channels: tuple[int, ...] = (32, 64, 128)
    key_dim: int = 4
    value_dim: int = 16
    code_dim: int = 128
    weight_mlp: tuple[int, ...] = (64, 32)
    margin: float = 25.0
    alpha: float = 1.0
    detach_features: bool = False


PRESETS = {"paper": AdaFusionConfig(),
           "tiny": AdaFusionConfig(image_height=75, image_width=100, image_channels=(8, 8, 16, 32, 32), voxel_pool=2,
                                   voxel_channels=(8, 16, 32), code_dim=32, weight_mlp=(16, 8), margin=6.0)}


def _image_stages(c: tuple[int, ...]) -> nn.ModuleList:
    def conv(i, o):
        return [nn.Conv2d(i, o, 3, padding=1), nn.ReLU(inplace=True)]

    pool = nn.MaxPool2d(2)
    return nn.ModuleList([
        nn.Sequential(*conv(3, c[0]), *conv(c[0], c[1]), pool, *conv(c[1], c[2]), nn.MaxPool2d(2)),
        nn.Sequential(*conv(c[2], c[3]), nn.MaxPool2d(2)),
        nn.Sequential(nn.Conv2d(c[3], c[4], 3, padding=1), nn.BatchNorm2d(c[4]), nn.ReLU(inplace=True),
                      nn.MaxPool2d(2))])


def _voxel_stages(c: tuple[int, ...]) -> nn.ModuleList:
    ins = (1,) + tuple(c[:-1])
    return nn.ModuleList([nn.Sequential(nn.Conv3d(i, o, 3, padding=1), nn.BatchNorm3d(o), nn.ReLU(inplace=True),
                                        nn.AvgPool3d(2)) for i, o in zip(ins, c)])


class StageAttention(nn.Module):
    """Position and channel self-attention maps of one stage's features (2-D or 3-D)."""

    def __init__(self, channels: int, dims: int, stride: int, key_dim: int, value_dim: int):
        super().__init__()
        conv = nn.Conv2d if dims == 2 else nn.Conv3d
        self.qkv = conv(channels, 2 * key_dim + value_dim, 1, stride=stride)
        self.bottleneck = conv(channels, value_dim, 1)
        self.key_dim = key_dim

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        qkv = self.qkv(x)
        shape = qkv.shape[2:]
        q, k, v = qkv.flatten(2).split([self.key_dim, self.key_dim, qkv.shape[1] - 2 * self.key_dim], dim=1)
        weights = torch.softmax(q.transpose(1, 2) @ k / self.key_dim ** 0.5, dim=-1)  # (B, N, N)
        position = (v @ weights.transpose(1, 2)).reshape(v.shape[0], v.shape[1], *shape)
        f = self.bottleneck(x).flatten(2)  # (B, C', N)
        channel = torch.softmax(f @ f.transpose(1, 2), dim=-1) @ f + f  # DANet: channels attend to channels
        return position, channel.reshape(f.shape[0], f.shape[1], *x.shape[2:])


class Branch(nn.Module):
    """Three CNN stages and their attention maps -> (pooled features (B', C), attention code (B', code))."""

    def __init__(self, stages: nn.ModuleList, channels: list[int], dims: int, cfg: AdaFusionConfig):
        super().__init__()
        self.stages, self.dims = stages, dims
        self.attention = nn.ModuleList([StageAttention(c, dims, s, cfg.key_dim, cfg.value_dim)
                                        for c, s in zip(channels, (2, 2, 1))])
        conv, bn = (nn.Conv2d, nn.BatchNorm2d) if dims == 2 else (nn.Conv3d, nn.BatchNorm3d)
        self.code = nn.Sequential(conv(6 * cfg.value_dim, cfg.code_dim, 1), bn(cfg.code_dim), nn.ReLU(inplace=True))
        self.detach = cfg.detach_features

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        maps = []
        for stage, attention in zip(self.stages, self.attention):
            x = stage(x)
            maps += attention(x.detach())
        size = x.shape[2:]
        mode = "bilinear" if self.dims == 2 else "trilinear"
        maps = [nn.functional.interpolate(m, size=size, mode=mode, align_corners=False) for m in maps]
        code = self.code(torch.cat(maps, dim=1)).flatten(2).mean(-1)
        pooled = (x.detach() if self.detach else x).flatten(2).mean(-1)
        return pooled, code


class AdaFusion(PlaceModel):
    modality = "L+C"
    recipe = Recipe(optimizer="amsgrad", lr=1e-3, weight_decay=1e-3, lr_gamma=1.0,
                    source="AdaFusion train: Adam (AMSGrad) 1e-3, wd 1e-3, ReduceLROnPlateau (here: constant), "
                           "epochs not stated (here: 20)")
    presets = tuple(PRESETS)
    required_inputs = ("images", "occupancy")
    descriptor_norm = None
    original = {"descriptor_dim": 256}

    def __init__(self, cfg: AdaFusionConfig, views: int = 6):
        super().__init__()
        self.cfg, self.views = cfg, views
        ic, vc = cfg.image_channels, cfg.voxel_channels
        self.image = Branch(_image_stages(ic), [ic[2], ic[3], ic[4]], 2, cfg)
        self.voxel = Branch(_voxel_stages(vc), list(vc), 3, cfg)
        layers, width = [], 2 * cfg.code_dim
        for hidden in cfg.weight_mlp:
            layers += [nn.Linear(width, hidden), nn.ReLU(inplace=True)]
            width = hidden
        self.weights = nn.Sequential(*layers, nn.Linear(width, 2), nn.Sigmoid())

    def forward(self, batch: dict) -> dict:
        images = batch["images"]
        b = images.shape[0]
        image_feat, image_code = self.image(images.flatten(0, 1))
        image_feat = image_feat.reshape(b, self.views, -1).mean(1)  # six cameras: one image descriptor
        image_code = image_code.reshape(b, self.views, -1).mean(1)
        grid = batch["occupancy"][:, None].float()
        if self.cfg.voxel_pool > 1:
            grid = nn.functional.max_pool3d(grid, self.cfg.voxel_pool)
        voxel_feat, voxel_code = self.voxel(grid)
        w = self.weights(torch.cat([image_code, voxel_code], dim=1))
        return {"descriptor": torch.cat([w[:, :1] * image_feat, w[:, 1:] * voxel_feat], dim=1),
                "modality_weights": w}

    def training_loss(self, outputs, batch, positives, negatives, generator=None) -> dict:
        q, p, n = split_tuples(outputs["descriptor"], positives, negatives)
        return {"total": pairwise_margin_loss(q, p, n, self.cfg.margin, self.cfg.alpha)}


@register_model
def adafusion(preset: str = "paper", **overrides) -> AdaFusion:
    return AdaFusion(preset_config("AdaFusion", PRESETS, preset, overrides))
