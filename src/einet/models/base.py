"""What every registered model declares, so that one loader, one training loop and one evaluation serve all.

- `required_inputs`: the batch keys forward reads (docs/architecture.md, and `einet.spec.BATCH_KEYS`):
  images, lidar_range, sparse_depth, calib, points, range_bev, occupancy; forward refuses a batch without
  one of them, naming it; `training_inputs`: the keys the training loss reads besides (EINet's sparse depth);
- `input_spec`: the sizes it reads (`einet.spec.InputSpec`): the camera images' working resolution (None for
  LiDAR-only models), the LiDAR range image and, for EINet, its pseudo range image; the loader checks the
  cache against it;
- forward's outputs: "descriptor" always; "query_descriptor" where a frame is described otherwise as a query
  than as a database frame (EINet+'s `dark_query_luminance`); `einet.runs.describe(..., role="query")` reads
  it, and falls back to "descriptor"; `query_descriptors` says whether forward makes one;
- `descriptor_norm`: the L2 norm of every descriptor (1 for most; CVTNet's 768-d is three unit vectors,
  √3), or None where the original leaves it free (AdaFusion);
- `training_loss(outputs, batch, positives, negatives, generator)`: the model's own objective on a batch of
  tuples [query, positives..., negatives...], a dict with "total";
- `initialise(batches)`: data-dependent initialisation before training (NetVLAD's k-means), optional;
- `original`: facts about the original code's model (descriptor size, parameters) for `einet model summary`;
- `modality`: the sensors the descriptor uses, "L", "C" or "L+C" (the tables' Modality column);
- `presets`: the size presets its factory takes (`paper`, `tiny`; none for training-free descriptors);
- `training_free()`: True for descriptors without a training loss;
- `lidar_channels`: how many channels of `lidar_range` it reads (1: the range alone, so live inputs need
  neither the JPEGs nor the rendering for it);
- `pretrainable`: its config's `pretrained` picks the image encoder's initialisation (ImageNet, a file, none);
- `recipe`: how its authors trained it (recipe.py), the default of `einet train`;
- `parameter_groups()`: the optimiser's groups, each with its learning-rate scale (one group by default);
- `warmup`: what its warm-up stage trains, "" where it has none; `einet train --warmup-steps N` takes N steps
  of `warmup_loss(batch)` (one training frame with `warmup_inputs` a step, an optimiser of its own over
  `warmup_parameters()`) before the first epoch;
- `intermediates`: name -> submodule of the inner results `einet evaluate --swap NAME` may replace by a far
  frame's (EINet's `pseudo_range`, EINet+'s `appearance`), {} for most.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

import torch
from torch import nn

from ..errors import EINetError
from ..geometry import LIDAR_RANGE_SPEC
from ..spec import ImageSize, InputSpec
from .recipe import PAPER_COMMON, Recipe


class PlaceModel(nn.Module):
    required_inputs: tuple[str, ...] = ()
    training_inputs: tuple[str, ...] = ()
    descriptor_norm: float | None = 1.0
    init_frames: int = 0  # frames `initialise` wants (0: no data-dependent initialisation)
    original: dict = {}
    modality: str = ""
    presets: tuple[str, ...] = ("paper", "tiny")
    recipe: Recipe = PAPER_COMMON
    pretrainable: bool = False  # its config has `pretrained` (an ImageNet-initialisable image encoder)
    lidar_channels: int = 5  # channels of `lidar_range` forward reads: 5 (range, R, G, B, visible) or 1 (range)
    warmup: str = ""
    warmup_inputs: tuple[str, ...] = ()
    intermediates: dict[str, str] = {}  # swappable inner results: name -> submodule (evaluate/swap.py)
    query_descriptors: bool = False  # forward (eval mode) also returns "query_descriptor": queries described apart

    def __init__(self):
        super().__init__()
        self.register_forward_pre_hook(_check_inputs)

    @classmethod
    def training_free(cls) -> bool:
        return cls.training_loss is PlaceModel.training_loss

    @property
    def initialisation(self) -> str:
        """How the image encoder started: "imagenet", "random" or the weights file (recorded in run.json)."""
        pretrained = getattr(getattr(self, "cfg", None), "pretrained", False) if self.pretrainable else False
        return "imagenet" if pretrained is True else str(pretrained) if pretrained else "random"

    @property
    def input_spec(self) -> InputSpec:
        """The images' working size (from the config's image_width/height) and the LiDAR range image its
        config reads (lidar_height and range_width where the config has them: an override changes both)."""
        cfg = getattr(self, "cfg", None)
        if cfg is None:
            return InputSpec()
        lidar = replace(LIDAR_RANGE_SPEC, height=getattr(cfg, "lidar_height", LIDAR_RANGE_SPEC.height),
                        width=getattr(cfg, "range_width", LIDAR_RANGE_SPEC.width))
        image = ImageSize(cfg.image_width, cfg.image_height) if "images" in self.required_inputs else None
        return InputSpec(image=image, lidar_range=lidar)

    def training_loss(self, outputs: dict, batch: dict, positives: int, negatives: int,
                      generator: torch.Generator | None = None) -> dict:
        raise NotImplementedError(f"{type(self).__name__} has no training loss (a training-free descriptor)")

    def parameter_groups(self) -> list[dict]:
        """The optimiser's parameter groups, {"params", "lr_scale"} each (one group by default; EINet+'s
        `lr_scale` gives submodules their own learning rate)."""
        return [{"params": [p for p in self.parameters() if p.requires_grad], "lr_scale": 1.0}]

    def warmup_loss(self, batch: dict) -> torch.Tensor:
        raise NotImplementedError(f"{type(self).__name__} has no warm-up stage")

    def warmup_parameters(self) -> list[nn.Parameter]:
        return []

    def initialise(self, batches: Iterable[dict]) -> None:
        """Data-dependent initialisation from batches of training frames (no-op by default)."""


def _check_inputs(model: PlaceModel, args: tuple) -> None:
    """Before forward: the batch is a dict holding every key the model reads."""
    batch = args[0] if args else None
    if not isinstance(batch, dict):
        raise EINetError(f"{type(model).__name__}.forward takes a batch dict, got {type(batch).__name__}")
    missing = [k for k in model.required_inputs if k not in batch]
    if missing:
        raise EINetError(f"{type(model).__name__} needs batch key(s) {missing}; the batch has {sorted(batch)}")
