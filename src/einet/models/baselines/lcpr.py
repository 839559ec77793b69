"""LCPR (Zhou et al. 2024): multi-scale attention fusion of six camera images and a LiDAR range image.

Facts from the original code (ZhouZijie77/LCPR, `modules/LCPR.py`; docs/baselines.md). Image branch: ResNet-18
shared over the six cameras (256 x 704 each, clockwise from CAM_FRONT); LiDAR branch: a 1x1 conv 1 -> 64 on the
range image (32 x 1056) and its own copy of ResNet-18's layer2-4. After the stem + layer1 / the 1x1 conv and
after layers 2, 3 and 4, a fusion block joins both: the six image maps as one panorama, each modality collapsed
over height by a VertConv, the image and LiDAR column sequences concatenated and mixed by one multi-head
self-attention (4 heads, residual, no FFN, no norm, no positional encoding), the result broadcast over height
and added back to each branch. Head: a VertConv 512 -> 256 per modality, a NetVLADLoupe each (32 clusters ->
128, gated, BatchNorm), concatenated, ECA channel attention, L2 -> 256-d. Loss: LCPR's triplet margin loss
(plain L2, the feature-closest positive, mean over negatives, margin 0.5). Its online hard-negative mining is
its recipe's `negatives="mined"` (einet.train.mining); the paper-common recipe trains on the split's
pre-sampled tuples instead.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from torch import nn

from ..base import PlaceModel
from ..layers.backbones import resnet_channels, torchvision_backbone
from ..layers.netvlad import NetVLADLoupe
from ..layers.overlap import pool_columns
from ..losses import split_tuples, triplet_margin_loss
from ..presets import preset_config
from ..recipe import Recipe
from ..registry import register_model


@dataclass(frozen=True)
class LCPRConfig:
    image_height: int = 256
    image_width: int = 704
    pretrained: bool | str = False  # True / a path: ImageNet ResNet-18 (the original's initialisation)
    encoder: str = "resnet18"  # the CPU preset: resnet10_half (one block per stage, half the widths)
    column_pool: int = 1
    heads: int = 4
    head_dim: int = 256
    clusters: int = 32
    branch_dim: int = 128
    margin: float = 0.5


PRESETS = {"paper": LCPRConfig(pretrained=True),  # ImageNet ResNet-18, as the original
           "tiny": LCPRConfig(image_height=64, image_width=176, column_pool=4, head_dim=64, clusters=8,
                              branch_dim=32),
           # Sized to train on a CPU (the learning study; step costs in docs/learning.md): 96 x 32 images,
           # ResNet-10 at half ResNet-18's widths, 132 range-image columns.
           "cpu": LCPRConfig(image_height=32, image_width=96, encoder="resnet10_half", column_pool=8, head_dim=64,
                             clusters=8, branch_dim=32)}


def _conv1d_bn(c_in: int, c_out: int, k: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv1d(c_in, c_out, k, padding=k // 2), nn.BatchNorm1d(c_out), nn.ReLU(inplace=True))


class VertConv(nn.Module):
    """(B, C, H, W) -> (B, C_out, W): gated 1x1 convs, max over height, 1-D convs with a residual pair."""

    def __init__(self, c_in: int, c_out: int, mid: int):
        super().__init__()
        self.gate = nn.Sequential(nn.Conv2d(c_in, c_in, 1), nn.Sigmoid(), nn.Conv2d(c_in, c_in, 1))
        self.squeeze = _conv1d_bn(c_in, mid)
        self.residual = nn.Sequential(_conv1d_bn(mid, mid, 3), _conv1d_bn(mid, mid, 3))
        self.expand = _conv1d_bn(mid, c_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.squeeze(self.gate(x).amax(dim=2))
        return self.expand(x + self.residual(x))


def panorama(x: torch.Tensor, views: int) -> torch.Tensor:
    """(B*V, C, H, W) -> (B, C, H, V*W), the views side by side."""
    bv, c, h, w = x.shape
    return x.reshape(bv // views, views, c, h, w).permute(0, 2, 3, 1, 4).reshape(bv // views, c, h, views * w)


class FusionBlock(nn.Module):
    def __init__(self, channels: int, heads: int):
        super().__init__()
        self.image_vert = VertConv(channels, channels, channels // 2)
        self.lidar_vert = VertConv(channels, channels, channels // 2)
        self.attention = nn.MultiheadAttention(channels, heads, batch_first=True)

    def forward(self, image: torch.Tensor, lidar: torch.Tensor, views: int):
        """image (B*V, C, H, W), lidar (B, C, h, w) -> both with the joint attention's result added."""
        bv, c, h, w = image.shape
        seq_i = self.image_vert(panorama(image, views)).transpose(1, 2)  # (B, V*W, C)
        seq_l = self.lidar_vert(lidar).transpose(1, 2)
        x = torch.cat([seq_i, seq_l], dim=1)
        x = x + self.attention(x, x, x, need_weights=False)[0]
        add_i, add_l = x[:, :seq_i.shape[1]], x[:, seq_i.shape[1]:]
        add_i = add_i.reshape(-1, views, w, c).permute(0, 1, 3, 2).reshape(bv, c, 1, w)
        return image + add_i, lidar + add_l.transpose(1, 2)[:, :, None]


class ECA(nn.Module):
    """Efficient channel attention: a 3-tap conv across channels, sigmoid, rescale."""

    def __init__(self):
        super().__init__()
        self.conv = nn.Conv1d(1, 1, 3, padding=1, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.sigmoid(self.conv(x[:, None]))[:, 0]


class LCPR(PlaceModel):
    modality = "L+C"
    pretrainable = True  # `pretrained`: an ImageNet encoder (the paper preset's default)
    recipe = Recipe(lr=1e-5, lr_step=6, lr_gamma=0.5, epochs=119, negatives="mined",
                    source="LCPR train.py: Adam 1e-5, StepLR(6, 0.5), epochs 1-119, negatives mined in "
                           "feature space (the closest far frames)")
    presets = tuple(PRESETS)
    required_inputs = ("images", "lidar_range")
    lidar_channels = 1  # the range only
    original = {"descriptor_dim": 256}

    def __init__(self, cfg: LCPRConfig, views: int = 6):
        super().__init__()
        self.cfg, self.views = cfg, views
        resnet = torchvision_backbone(cfg.encoder, cfg.pretrained)
        self.image_stem = nn.Sequential(resnet.conv1, resnet.bn1, resnet.relu, resnet.maxpool, resnet.layer1)
        self.image_layers = nn.ModuleList([resnet.layer2, resnet.layer3, resnet.layer4])
        channels = resnet_channels(resnet)  # 64, 64, 128, 256, 512 for ResNet-18
        self.lidar_stem = nn.Conv2d(1, channels[1], 1)
        self.lidar_layers = copy.deepcopy(self.image_layers)  # starts from the same weights, not shared
        self.fusions = nn.ModuleList([FusionBlock(c, cfg.heads) for c in channels[1:]])
        self.image_head = VertConv(channels[-1], cfg.head_dim, cfg.head_dim)
        self.lidar_head = VertConv(channels[-1], cfg.head_dim, cfg.head_dim)
        self.image_vlad = NetVLADLoupe(cfg.head_dim, cfg.clusters, cfg.branch_dim, add_batch_norm=True)
        self.lidar_vlad = NetVLADLoupe(cfg.head_dim, cfg.clusters, cfg.branch_dim, add_batch_norm=True)
        self.eca = ECA()

    def forward(self, batch: dict) -> dict:
        image = self.image_stem(batch["images"].flatten(0, 1))
        lidar = self.lidar_stem(pool_columns(batch["lidar_range"][:, :1], self.cfg.column_pool))
        image, lidar = self.fusions[0](image, lidar, self.views)
        for fusion, image_layer, lidar_layer in zip(self.fusions[1:], self.image_layers, self.lidar_layers):
            image, lidar = fusion(image_layer(image), lidar_layer(lidar), self.views)
        seq_i = self.image_head(panorama(image, self.views)).transpose(1, 2)
        seq_l = self.lidar_head(lidar).transpose(1, 2)
        desc = torch.cat([self.image_vlad(seq_i), self.lidar_vlad(seq_l)], dim=1)
        return {"descriptor": nn.functional.normalize(self.eca(desc), dim=-1)}

    def training_loss(self, outputs, batch, positives, negatives, generator=None) -> dict:
        q, p, n = split_tuples(outputs["descriptor"], positives, negatives)
        return {"total": triplet_margin_loss(q, p, n, self.cfg.margin)}


@register_model
def lcpr(preset: str = "paper", **overrides) -> LCPR:
    return LCPR(preset_config("LCPR", PRESETS, preset, overrides))
