"""CVTNet (Ma et al. 2023): range and polar-BEV views of the LiDAR scan, a cross transformer between them.

Facts from the original code (BIT-MJY/CVTNet; docs/baselines.md). Input `range_bev` (B, 10, 32, 1056): 5
multi-layer range images and 5 polar BEV height layers sharing the range image's yaw columns
(`einet.preprocess.baseline_inputs`). Each view has its own encoder (not shared): the 32-row OT convolutions,
1x1 conv to 128, one transformer layer (4 heads, feed-forward 1024), cat -> 256. Both token sentences go through
the cross transformer (2 stages in both directions, keys/values from the original views) -> fused tokens (2 x
1056, 512 ch) -> NetVLADLoupe (64 clusters) -> 256; each view also gets a NetVLADLoupe -> 256. Descriptor =
cat(range, fused, BEV), each part L2-normalised: 768-d of norm sqrt(3), as the original (not re-normalised). As
in the released code the two side branches share one NetVLADLoupe (its `net_vlad_bev` is built but never
called); `share_side_vlad =False` gives each view its own. Loss: OT's lazy triplet, margin 0.5. Adaptation: 1056
columns, nuScenes' +10/-30 degree field of view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from ..base import PlaceModel
from ..layers.cross import CrossTransformer
from ..layers.netvlad import NetVLADLoupe
from ..layers.overlap import OverlapModule, pool_columns
from ..losses import lazy_triplet_loss, split_tuples
from ..presets import preset_config
from ..recipe import Recipe
from ..registry import register_model


@dataclass(frozen=True)
class CVTNetConfig:
    lidar_height: int = 32
    column_pool: int = 1
    d_model: int = 128  # per-view encoder
    heads: int = 4
    feedforward: int = 1024
    features: int = 256  # per-view token width = the cross transformer's d_model
    cross_blocks: int = 2
    cross_heads: int = 4
    cross_feedforward: int = 1024
    clusters: int = 64
    part_dim: int = 256  # each of the three descriptor parts
    share_side_vlad: bool = True
    ot_bias: bool = False  # biases in the OT modules' 1x1 convs (CVTNet's, like OT's, have none)
    margin: float = 0.5


PRESETS = {"paper": CVTNetConfig(),
           "tiny": CVTNetConfig(column_pool=4, d_model=32, heads=2, feedforward=64, features=64, cross_heads=2,
                                cross_feedforward=128, clusters=8, part_dim=32)}


class CVTNet(PlaceModel):
    modality = "L"
    recipe = Recipe(lr=5e-6, lr_step=5, lr_gamma=0.9, epochs=49,
                    source="CVTNet train/train_cvtnet.py: Adam 5e-6, StepLR(5, 0.9), epochs 1-49, no mining")
    presets = tuple(PRESETS)
    required_inputs = ("range_bev",)
    descriptor_norm = math.sqrt(3)
    original = {"descriptor_dim": 768}

    def __init__(self, cfg: CVTNetConfig):
        super().__init__()
        self.cfg = cfg
        views = [OverlapModule(cfg.lidar_height, 5, cfg.d_model, cfg.heads, cfg.feedforward, cfg.features,
                               bias=cfg.ot_bias) for _ in range(2)]
        self.range_encoder, self.bev_encoder = views
        self.cross = CrossTransformer(cfg.features, cfg.cross_heads, cfg.cross_blocks, cfg.cross_feedforward)
        self.fused_vlad = NetVLADLoupe(2 * cfg.features, cfg.clusters, cfg.part_dim)
        self.range_vlad = NetVLADLoupe(cfg.features, cfg.clusters, cfg.part_dim)
        # Not an alias of range_vlad when shared: tied tensors would appear twice in a checkpoint.
        self.bev_vlad = None if cfg.share_side_vlad else NetVLADLoupe(cfg.features, cfg.clusters, cfg.part_dim)

    def forward(self, batch: dict) -> dict:
        x = pool_columns(batch["range_bev"], self.cfg.column_pool)
        # BEV first, as the original: fused = cat(BEV attending to range, range attending to BEV).
        fused, f_bev, f_range = self.cross(self.bev_encoder(x[:, 5:]), self.range_encoder(x[:, :5]))
        unit = nn.functional.normalize
        bev_vlad = self.bev_vlad or self.range_vlad
        parts = [self.range_vlad(f_range), self.fused_vlad(unit(fused, dim=-1)), bev_vlad(f_bev)]
        return {"descriptor": torch.cat([unit(p, dim=-1) for p in parts], dim=1)}

    def training_loss(self, outputs, batch, positives, negatives, generator=None) -> dict:
        q, p, n = split_tuples(outputs["descriptor"], positives, negatives)
        return {"total": lazy_triplet_loss(q, p, n, self.cfg.margin, "sum")}


@register_model
def cvtnet(preset: str = "paper", **overrides) -> CVTNet:
    return CVTNet(preset_config("CVTNet", PRESETS, preset, overrides))
