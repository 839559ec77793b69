"""torchvision backbones with ImageNet weights from torch's cache or a local file (nothing downloaded here).

`pretrained`: False = random init; True = torchvision's ImageNet weights (its cache, else a download); a path =
a saved state dict (.pth read with weights_only=True, or .safetensors) of the same architecture.
"""

from __future__ import annotations

from pathlib import Path

import torch
import torchvision
from torch import nn

from ...errors import EINetError

_WEIGHTS = {"resnet18": "ResNet18_Weights", "resnet34": "ResNet34_Weights", "vgg16": "VGG16_Weights"}


def torchvision_backbone(name: str, pretrained: bool | str = False) -> nn.Module:
    if name not in _WEIGHTS:
        raise EINetError(f"unknown backbone {name!r}; choose one of {sorted(_WEIGHTS)}")
    if pretrained is True:
        return getattr(torchvision.models, name)(weights=getattr(torchvision.models, _WEIGHTS[name]).DEFAULT)
    net = getattr(torchvision.models, name)(weights=None)
    if pretrained:
        path = Path(pretrained)
        if not path.is_file():
            raise EINetError(f"{path}: backbone weights not found")
        if path.suffix == ".safetensors":
            from safetensors.torch import load_file

            state = load_file(path)
        else:
            state = torch.load(path, map_location="cpu", weights_only=True)
        missing, _ = net.load_state_dict(state, strict=False)
        if missing:
            raise EINetError(f"{path}: not a {name} state dict (missing {missing[:3]}...)")
    return net


def vgg_features(channels: tuple, pretrained: bool | str = False) -> nn.Sequential:
    """VGG16's conv layers up to conv5_3 without its ReLU and pool (NetVLAD's cut, baselines.md §6a) for the
    paper's layout; any other `channels` (ints and "M" for a 2x max pool) builds a small VGG of that layout."""
    if channels == "vgg16":
        return nn.Sequential(*list(torchvision_backbone("vgg16", pretrained).features.children())[:-2])
    layers, c = [], 3
    for item in channels:
        if item == "M":
            layers.append(nn.MaxPool2d(2))
        else:
            layers += [nn.Conv2d(c, item, 3, padding=1), nn.ReLU(inplace=True)]
            c = item
    return nn.Sequential(*layers[:-1] if isinstance(layers[-1], nn.ReLU) else layers)
