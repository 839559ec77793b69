"""torchvision backbones with ImageNet weights from torch's cache or a local file (nothing downloaded here).

`pretrained`: False = random init; True = torchvision's ImageNet weights, read from torch's cache
($TORCH_HOME/hub/checkpoints, where torchvision puts them) and an EINetError saying how to get them when they
are not there; a path = a saved state dict (.pth read with weights_only=True, or .safetensors) of the same
architecture.
"""

from __future__ import annotations

from pathlib import Path

import torch
import torchvision
from torch import nn

from ...errors import EINetError

_WEIGHTS = {"resnet18": "ResNet18_Weights", "resnet34": "ResNet34_Weights", "vgg16": "VGG16_Weights"}
# The CPU presets' lighter encoders: torchvision's basic blocks, one per stage instead of ResNet-18's two, at
# ResNet-18's widths or at half of them. torchvision has no ImageNet weights for them.
LIGHT = {"resnet10": (64, 128, 256, 512), "resnet10_half": (32, 64, 128, 256)}


def resnet_channels(net: nn.Module) -> list[int]:
    """Output channels of the stem and of layer1..4 of a ResNet (torchvision's or a light one)."""
    return [net.bn1.num_features] + [layer[-1].bn2.num_features for layer in
                                     (net.layer1, net.layer2, net.layer3, net.layer4)]


class LightResNet(nn.Module):
    """A ResNet of one torchvision basic block per stage at the given widths, with torchvision's attribute
    names (conv1, bn1, relu, maxpool, layer1..4), so that it stands in for resnet18 wherever one is used."""

    def __init__(self, widths: tuple[int, int, int, int]):
        super().__init__()
        block = torchvision.models.resnet.BasicBlock
        self.conv1 = nn.Conv2d(3, widths[0], 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(widths[0])
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        c_in = widths[0]
        for i, width in enumerate(widths):
            stride = 1 if i == 0 else 2
            down = None if stride == 1 and c_in == width else nn.Sequential(
                nn.Conv2d(c_in, width, 1, stride=stride, bias=False), nn.BatchNorm2d(width))
            setattr(self, f"layer{i + 1}", nn.Sequential(block(c_in, width, stride, down)))
            c_in = width


def torchvision_backbone(name: str, pretrained: bool | str = False) -> nn.Module:
    if name in LIGHT:
        if pretrained:
            raise EINetError(f"backbone {name!r} has no ImageNet weights; use resnet18 or resnet34 to pretrain")
        return LightResNet(LIGHT[name])
    if name not in _WEIGHTS:
        raise EINetError(f"unknown backbone {name!r}; choose one of {sorted([*_WEIGHTS, *LIGHT])}")
    net = getattr(torchvision.models, name)(weights=None)
    if pretrained:
        path = imagenet_weights_file(name) if pretrained is True else Path(pretrained)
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


def imagenet_weights_file(name: str) -> Path:
    """The file torchvision keeps `name`'s ImageNet weights in (torch's hub cache); EINetError when absent."""
    weights = getattr(torchvision.models, _WEIGHTS[name]).DEFAULT
    path = Path(torch.hub.get_dir()) / "checkpoints" / Path(weights.url).name
    if not path.is_file():
        raise EINetError(
            f"{name}'s ImageNet weights are not in torch's cache ({path}) and nothing is downloaded at run time. "
            f"On a machine with internet run: python -c \"import torchvision; torchvision.models.{name}(weights="
            f"'{weights}')\" and copy {path.name} to {path.parent} (or set TORCH_HOME); or pass "
            f"--pretrained PATH to a saved state dict, or --pretrained none for a random initialisation")
    return path


def vgg_features(channels: tuple, pretrained: bool | str = False) -> nn.Sequential:
    """VGG16's conv layers up to conv5_3 without its ReLU and pool (NetVLAD's cut, as Nanne/pytorch-NetVlad) for the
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
