"""NetVLAD (Arandjelović et al. 2016) and MultiRes-NetVLAD (Khaliq et al. 2022) over six cameras.

Facts from Nanne/pytorch-NetVlad and Ahmedest61/MultiRes-NetVLAD (docs/baselines.md). Encoder: VGG16 up to
conv5_3 (512 channels, no final ReLU and pool), shared over the six images; with ImageNet weights only the last
layers train (conv5 for NetVLAD, conv4_1 onwards for MultiRes-NetVLAD), as the originals. Adaptation to six
cameras (docs/baselines.md): the local features of all six views form one set, pooled by one NetVLAD (64
clusters) -> 64 x 512 = 32768-d, unit norm. MultiRes-NetVLAD runs the same encoder on strided subsamplings of
each image (scales 1, 2, 4: its L = 3 setting) and pools the features of all scales together. Centroids come
from k-means (faiss) on 100 local descriptors per training frame, as the originals' cluster step (`initialise`).
Loss: the originals' triplet margin loss, plain L2, margin sqrt(0.1), the feature-closest positive, averaged
over negatives. Images: the cameras resized to 256 x 704 (LCPR's input) instead of Pittsburgh's 640 x 480; no
WPCA.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from ..base import PlaceModel
from ..layers.backbones import vgg_features
from ..layers.netvlad import NetVLAD
from ..losses import split_tuples, triplet_margin_loss
from ..presets import preset_config
from ..recipe import Recipe
from ..registry import register_model


@dataclass(frozen=True)
class NetVLADConfig:
    image_height: int = 256
    image_width: int = 704
    encoder: tuple | str = "vgg16"  # "vgg16", or a small VGG layout: channels and "M" (2x max pool)
    pretrained: bool | str = False
    trainable_layers: int = 5  # with pretrained weights, the encoder's last layers that train (conv5_1-5_3)
    clusters: int = 64
    scales: tuple[int, ...] = (1,)  # MultiRes-NetVLAD: (1, 2, 4)
    margin: float = math.sqrt(0.1)
    kmeans_frames: int = 500
    descriptors_per_frame: int = 100


_TINY = dict(image_height=64, image_width=176, encoder=(16, "M", 32, "M", 64, "M", 64), clusters=8,
             kmeans_frames=40)
# The paper presets start from ImageNet's VGG16, as both originals.
PRESETS = {"paper": NetVLADConfig(pretrained=True), "tiny": NetVLADConfig(**_TINY)}
MR_PRESETS = {"paper": NetVLADConfig(scales=(1, 2, 4), trainable_layers=12, pretrained=True),
              "tiny": NetVLADConfig(scales=(1, 2, 4), **_TINY)}


class CameraNetVLAD(PlaceModel):
    modality = "C"
    pretrainable = True  # `pretrained`: an ImageNet encoder (the paper preset's default)
    recipe = Recipe(optimizer="sgd", lr=1e-4, momentum=0.9, weight_decay=1e-3, lr_step=5, lr_gamma=0.5,
                    epochs=30, negatives="mined",
                    source="Nanne/pytorch-NetVlad main.py (MultiRes-NetVLAD follows it): SGD 1e-4, momentum 0.9, "
                           "wd 1e-3, StepLR(5, 0.5), 30 epochs, hard negatives mined")
    presets = tuple(PRESETS)
    required_inputs = ("images",)
    original = {"descriptor_dim": 64 * 512}

    def __init__(self, cfg: NetVLADConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = vgg_features(cfg.encoder, cfg.pretrained)
        if cfg.pretrained:
            trainable = list(self.encoder.children())[-cfg.trainable_layers:]
            for layer in self.encoder.children():
                layer.requires_grad_(any(layer is t for t in trainable))
        dim = [m for m in self.encoder.modules() if isinstance(m, nn.Conv2d)][-1].out_channels
        self.vlad = NetVLAD(dim, cfg.clusters)
        self.init_frames = cfg.kmeans_frames

    def local_features(self, images: torch.Tensor) -> torch.Tensor:
        """(B, V, 3, H, W) -> (B, N, D): every view's and every scale's feature map cells, one set per frame."""
        b = images.shape[0]
        x = images.flatten(0, 1)
        sets = []
        for s in self.cfg.scales:
            f = self.encoder(x[:, :, ::s, ::s])  # strided subsampling, no blur (MultiRes-NetVLAD)
            sets.append(f.reshape(b, -1, f.shape[1], f.shape[2] * f.shape[3]).permute(0, 1, 3, 2).flatten(1, 2))
        return torch.cat(sets, dim=1)

    def forward(self, batch: dict) -> dict:
        return {"descriptor": self.vlad(self.local_features(batch["images"]))}

    def training_loss(self, outputs, batch, positives, negatives, generator=None) -> dict:
        q, p, n = split_tuples(outputs["descriptor"], positives, negatives)
        return {"total": triplet_margin_loss(q, p, n, self.cfg.margin)}

    @torch.no_grad()
    def initialise(self, batches: Iterable[dict]) -> None:
        rng = np.random.default_rng(0)
        picked = []
        was_training = self.training
        self.eval()
        for batch in batches:
            for frame in self.local_features(batch["images"]).float().cpu().numpy():
                picked.append(frame[rng.choice(len(frame), min(self.cfg.descriptors_per_frame, len(frame)),
                                               replace=False)])
        self.train(was_training)
        self.vlad.init_from_features(np.concatenate(picked))


@register_model
def netvlad(preset: str = "paper", **overrides) -> CameraNetVLAD:
    return CameraNetVLAD(preset_config("NetVLAD", PRESETS, preset, overrides))


@register_model
def mrnetvlad(preset: str = "paper", **overrides) -> CameraNetVLAD:
    return CameraNetVLAD(preset_config("MultiRes-NetVLAD", MR_PRESETS, preset, overrides))
