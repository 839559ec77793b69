"""EINet (paper §III): explicit interaction between a camera branch and a LiDAR branch.

forward(batch) reads `images` (B, 6, 3, H, W), `lidar_range` (B, 5, 32, 1056) rendered range image (range,
R, G, B, visible; EINet-rC reads channel 0 only) and `calib` {"intrinsics" (B, 6, 3, 3) at the working
resolution, "cam_to_lidar" (B, 6, 4, 4)}; it returns the unit-norm descriptor, the pseudo depth maps, the
pseudo range image and the deepest encoder features (for PoseNet). Training also reads `sparse_depth`.

The warm-up stage (`einet train --warmup-steps N`, our addition, not the paper's): the camera branch alone
learns depth from the LiDAR (L_d), one frame a step, before the joint training, so that the pseudo range
image shows the scene from the first joint step. On the learning study's short CPU schedule it makes
place recognition worse (docs/learning.md). EINet-rL (no L_d) has no warm-up stage.

EINet+ (`appearance_path=True`, our addition) adds a learned appearance descriptor from the camera encoder
(appearance.py), combined with the range descriptor by a projection; `rgb_gain` and `rgb_relative` change how
the LiDAR branch reads the rendered colours (both off by default, as the paper). Its fusion options (all off
by default): late fusion of the branch descriptors, a triplet loss per branch, branch dropout, a learning
rate per submodule, a brightness gate (late_fusion.py) and a polar height branch (bev.py); forward's
"branches" holds each branch's descriptor.
"""

from __future__ import annotations

from dataclasses import replace

import torch
from torch import nn

from ...errors import EINetError
from ...geometry import LIDAR_RANGE_SPEC, RangeImageSpec
from ...spec import InputSpec
from ..base import PlaceModel
from ..layers.overlap import OverlapModule, pool_columns
from ..losses import depth_loss
from .appearance import AppearancePath, sum_of_two
from .bev import PolarHeightBranch
from .camera import CameraBranch
from .config import PRESETS, EINetConfig
from .fusion import CrossModalTransformer
from .late_fusion import BrightnessGate, concatenate, dark_query, drop_one_branch, frame_luminance
from .loss import einet_loss
from .posenet import PoseNet
from .pseudo_depth import PseudoDepthProjection


def coloured(lidar: torch.Tensor, cfg: EINetConfig) -> torch.Tensor:
    """(B, 5, H, W) range, R, G, B, visible -> the same with R, G, B as the config has them read (empty
    pixels keep their -1)."""
    if cfg.rgb_gain == 1 and not cfg.rgb_relative:
        return lidar
    rgb, seen, empty = lidar[:, 1:4], lidar[:, 4:5] > 0, lidar[:, 4:5] < 0
    if cfg.rgb_relative:
        mean = (rgb * seen).sum((2, 3), keepdim=True) / seen.sum((2, 3), keepdim=True).clamp(min=1)
        rgb = torch.where(seen, rgb / mean.clamp(min=1e-3) - 1, rgb)
    return torch.cat([lidar[:, :1], torch.where(empty, rgb, cfg.rgb_gain * rgb), lidar[:, 4:]], 1)


class EINet(PlaceModel):
    modality = "L+C"
    pretrainable = True  # `pretrained`: an ImageNet encoder (the paper preset's default)
    presets = tuple(PRESETS)
    required_inputs = ("images", "lidar_range", "calib")
    training_inputs = ("sparse_depth",)  # L_d's targets
    warmup_inputs = ("images", "sparse_depth")
    original = {"note": "not released by its authors; sizes from the paper (docs/architecture.md)",
                "descriptor_dim": 256}

    def __init__(self, cfg: EINetConfig):
        super().__init__()
        self.cfg = cfg
        self.camera = CameraBranch(cfg)
        up, down = cfg.pseudo_fov_deg
        self.pseudo_spec = RangeImageSpec(height=cfg.pseudo_range_height, width=cfg.range_width, fov_up_deg=up,
                                          fov_down_deg=down, outside=cfg.pseudo_outside)
        self.pseudo_depth = PseudoDepthProjection(self.pseudo_spec)
        lidar_channels = 5 if cfg.appearance else 1
        self.ot_camera = OverlapModule(cfg.pseudo_range_height, 1, cfg.d_model, cfg.ot_heads, cfg.ot_feedforward,
                                       bias=cfg.ot_bias)
        self.ot_lidar = OverlapModule(cfg.lidar_height, lidar_channels, cfg.d_model, cfg.ot_heads,
                                      cfg.ot_feedforward, bias=cfg.ot_bias)
        self.fusion = CrossModalTransformer(cfg.d_model, cfg.cross_heads, cfg.cross_blocks, cfg.clusters,
                                            cfg.descriptor_dim)
        self.posenet = PoseNet(self.camera.channels[-1])
        # EINet+'s appearance path, created last: without it every parameter draws the same numbers as EINet's.
        self.appearance_path, self.appearance_combine = None, None
        if cfg.appearance_path:
            channels = self.camera.channels[cfg.appearance_level]
            self.appearance_path = AppearancePath(channels, self.camera.views, cfg.appearance_grid,
                                                  cfg.descriptor_dim)
            self.appearance_combine = sum_of_two(cfg.descriptor_dim) if cfg.fusion == "project" else None
        # The fusion levers' modules (late_fusion.py), after those: EINet+'s parameters draw the same numbers.
        self.polar = None
        if cfg.polar_branch:
            spec = replace(LIDAR_RANGE_SPEC, height=cfg.lidar_height, width=cfg.range_width)
            self.polar = PolarHeightBranch(spec, cfg.polar_grid, cfg.polar_harmonics, cfg.polar_channels,
                                           cfg.descriptor_dim, fixed_channels=tuple(cfg.polar_fixed_channels))
        self.gate = BrightnessGate(self.camera.views, len(cfg.branches)) if cfg.fusion_gate else None
        unknown = sorted(set(cfg.lr_scale) - {name for name, module in self.named_children() if module is not None})
        if unknown:
            raise EINetError(f"EINet config: 'lr_scale' names {unknown}; submodules: "
                             f"{', '.join(name for name, _ in self.named_children())}")

    @property
    def warmup(self) -> str:
        return "the camera branch learns depth from the LiDAR (L_d alone)" if self.cfg.depth_supervision else ""

    def warmup_loss(self, batch: dict) -> torch.Tensor:
        return depth_loss(self.camera(batch["images"])["depth"], batch["sparse_depth"], self.cfg.depth_reduction)

    def warmup_parameters(self) -> list:
        return list(self.camera.parameters())

    @property
    def input_spec(self) -> InputSpec:
        return replace(super().input_spec, pseudo_range=self.pseudo_spec)

    @property
    def intermediates(self) -> dict[str, str]:
        """What `einet evaluate --swap` can replace besides the inputs: name -> the submodule whose output it is."""
        names = {"pseudo_range": "pseudo_depth"}
        if self.appearance_path is not None:
            names["appearance"] = "appearance_path"
        if self.polar is not None:
            names["polar"] = "polar"
        return names

    @property
    def query_descriptors(self) -> bool:
        """Whether forward returns a "query_descriptor" in eval mode (the dark-query rule, late_fusion.py)."""
        return bool(self.cfg.dark_query_luminance) and not self.cfg.output_branch

    def parameter_groups(self) -> list[dict]:
        """The optimiser's groups: one per submodule the config's `lr_scale` names (its factor), one for the rest."""
        scaled = {name: module for name, module in self.named_children() if name in self.cfg.lr_scale}
        groups = [{"params": [p for p in m.parameters() if p.requires_grad], "lr_scale": self.cfg.lr_scale[n]}
                  for n, m in scaled.items()]
        taken = {id(p) for g in groups for p in g["params"]}
        rest = [p for p in self.parameters() if p.requires_grad and id(p) not in taken]
        return [{"params": rest, "lr_scale": 1.0}, *groups]

    @property
    def lidar_channels(self) -> int:
        return 5 if self.cfg.appearance else 1  # EINet-rC reads the range alone

    def lidar_input(self, batch: dict) -> torch.Tensor:
        """What the LiDAR branch reads of `lidar_range`: the range and the rendered colours as the config has
        them read (coloured), or the range alone (EINet-rC)."""
        return coloured(batch["lidar_range"], self.cfg) if self.cfg.appearance else batch["lidar_range"][:, :1]

    def branch_tokens(self, pseudo: torch.Tensor, lidar: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The two OT modules' tokens: of the pseudo range image and of the LiDAR branch's input."""
        return (self.ot_camera(pool_columns(pseudo, self.cfg.column_pool)),
                self.ot_lidar(pool_columns(lidar, self.cfg.column_pool)))

    def forward(self, batch: dict) -> dict:
        camera = self.camera(batch["images"])
        calib = batch["calib"]
        pseudo = self.pseudo_depth(camera["depth"], calib["intrinsics"], calib["cam_to_lidar"])
        tokens_c, tokens_l = self.branch_tokens(pseudo, self.lidar_input(batch))
        branches = {"range": self.fusion(tokens_c, tokens_l)}
        if self.appearance_path is not None:
            branches["appearance"] = self.appearance_path(camera["levels"][self.cfg.appearance_level])
        if self.polar is not None:
            branches["polar"] = self.polar(batch["lidar_range"][:, 0])
        gate = self.gate(batch["images"]) if self.gate is not None and not self.cfg.output_branch else None
        out = {"descriptor": self.join(branches, gate), "branches": branches, "gate": gate,
               "depth": camera["depth"], "pseudo_range": pseudo, "encoder_features": camera["encoder_features"]}
        if self.query_descriptors and not self.training:  # a rule of retrieval: training never reads it
            dark = frame_luminance(batch["images"]) < self.cfg.dark_query_luminance
            out["query_descriptor"] = dark_query(out["descriptor"], branches, dark)
        return out

    def join(self, branches: dict[str, torch.Tensor], gate: torch.Tensor | None = None) -> torch.Tensor:
        """The descriptor from the branch descriptors: one branch's alone (`output_branch`), the range
        descriptor (EINet), or the fusion the config names (late_fusion.py; `gate`: the frames' branch
        weights, where the config has a gate)."""
        cfg = self.cfg
        if cfg.output_branch:
            return branches[cfg.output_branch]
        if len(branches) == 1:
            return branches["range"]
        if self.training and cfg.branch_dropout:
            branches = drop_one_branch(branches, cfg.branch_dropout)
        if cfg.fusion == "concat":
            return concatenate(branches, gate)
        joined = torch.cat([branches["range"], branches["appearance"]], 1)
        return nn.functional.normalize(self.appearance_combine(joined), dim=-1)

    def training_loss(self, outputs: dict, batch: dict, positives: int, negatives: int,
                      generator: torch.Generator | None = None) -> dict:
        return einet_loss(self, outputs, batch, positives, negatives, generator)
