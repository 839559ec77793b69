"""OverlapTransformer (OT, Ma et al. 2022) with the CVTNet encoder for 32-beam input, as the paper ran it.

Facts from the original code (haomo-ai/OverlapTransformer; docs/baselines.md). The range image (channel 0 of
`lidar_range`, 32 x 1056, -1 where empty, raw metres as LCPR feeds nuScenes) goes through the 32-row
height-collapsing convolutions of OT's Haomo variant, a 1x1 conv to 256, one transformer encoder layer (4 heads,
feed-forward 1024, no positional encoding), cat(conv, transformer) widened to 1024 and L2-normalised, then
NetVLADLoupe (64 clusters, gated, no BatchNorm) -> 256-d, L2-normalised. Loss: OT's lazy triplet (squared L2,
hardest positive, summed over negatives, margin 0.5). Adaptations to nuScenes: 1056 columns instead of 900 (our
range image), and the unused layers of the released code (BN, a 29.5 M-parameter Linear) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

from torch import nn

from ..base import PlaceModel
from ..layers.netvlad import NetVLADLoupe
from ..layers.overlap import OverlapModule, pool_columns
from ..losses import lazy_triplet_loss, split_tuples
from ..presets import preset_config
from ..recipe import Recipe
from ..registry import register_model


@dataclass(frozen=True)
class OTConfig:
    lidar_height: int = 32
    column_pool: int = 1
    d_model: int = 256
    heads: int = 4
    feedforward: int = 1024
    features: int = 1024
    clusters: int = 64
    descriptor_dim: int = 256
    margin: float = 0.5
    ot_bias: bool = False  # biases in the 1x1 convs to d_model and the merge (OT's convLast1/2 have none)


PRESETS = {"paper": OTConfig(),
           "tiny": OTConfig(column_pool=4, d_model=64, heads=2, feedforward=128, features=128, clusters=8,
                            descriptor_dim=64)}


class OverlapTransformer(PlaceModel):
    modality = "L"
    recipe = Recipe(lr=5e-6, lr_step=5, lr_gamma=0.9, epochs=99,
                    source="OverlapTransformer train/training_overlap_transformer_kitti.py: Adam 5e-6, "
                           "StepLR(5, 0.9), epochs 1-99; overlap positives, no mining")
    presets = tuple(PRESETS)
    required_inputs = ("lidar_range",)
    lidar_channels = 1  # the range only
    original = {"descriptor_dim": 256, "note": "released code also holds ~29.5 M unused Linear parameters"}

    def __init__(self, cfg: OTConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = OverlapModule(cfg.lidar_height, 1, cfg.d_model, cfg.heads, cfg.feedforward, cfg.features,
                                     bias=cfg.ot_bias)
        self.vlad = NetVLADLoupe(cfg.features, cfg.clusters, cfg.descriptor_dim, gating=True)

    def forward(self, batch: dict) -> dict:
        tokens = self.encoder(pool_columns(batch["lidar_range"][:, :1], self.cfg.column_pool))
        tokens = nn.functional.normalize(tokens, dim=-1)
        return {"descriptor": nn.functional.normalize(self.vlad(tokens), dim=-1)}

    def training_loss(self, outputs, batch, positives, negatives, generator=None) -> dict:
        q, p, n = split_tuples(outputs["descriptor"], positives, negatives)
        return {"total": lazy_triplet_loss(q, p, n, self.cfg.margin, "sum")}


@register_model
def ot(preset: str = "paper", **overrides) -> OverlapTransformer:
    return OverlapTransformer(preset_config("OverlapTransformer", PRESETS, preset, overrides))

