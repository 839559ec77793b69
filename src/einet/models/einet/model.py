"""EINet (paper §III): explicit interaction between a camera branch and a LiDAR branch.

forward(batch) reads `images` (B, 6, 3, H, W), `lidar_range` (B, 5, 32, 1056) rendered range image (range,
R, G, B, visible; EINet-rC reads channel 0 only) and `calib` {"intrinsics" (B, 6, 3, 3) at the working
resolution, "cam_to_lidar" (B, 6, 4, 4)}; it returns the unit-norm descriptor, the pseudo depth maps, the
pseudo range image and the deepest encoder features (for PoseNet).
"""

from __future__ import annotations

import torch
from torch import nn

from ...geometry.projection import RangeImageSpec
from ...preprocess.pseudo import pseudo_depth_range_image
from ..layers.overlap import OverlapModule
from .camera import CameraBranch
from .config import EINetConfig
from .fusion import CrossModalTransformer
from .posenet import PoseNet


class EINet(nn.Module):
    required_inputs = ("images", "lidar_range", "calib")

    def __init__(self, cfg: EINetConfig):
        super().__init__()
        self.cfg = cfg
        self.camera = CameraBranch(cfg)
        self.pseudo_spec = RangeImageSpec(height=cfg.pseudo_range_height, width=cfg.range_width)
        lidar_channels = 5 if cfg.appearance else 1
        self.ot_camera = OverlapModule(cfg.pseudo_range_height, 1, cfg.d_model, cfg.ot_heads, cfg.ot_feedforward)
        self.ot_lidar = OverlapModule(cfg.lidar_height, lidar_channels, cfg.d_model, cfg.ot_heads,
                                      cfg.ot_feedforward)
        self.fusion = CrossModalTransformer(cfg.d_model, cfg.cross_heads, cfg.cross_blocks, cfg.clusters,
                                            cfg.descriptor_dim)
        self.posenet = PoseNet()

    def _columns(self, image: torch.Tensor) -> torch.Tensor:
        """Pool columns (tiny preset) with the maximum, which keeps the image's yaw structure."""
        p = self.cfg.column_pool
        return image if p == 1 else nn.functional.max_pool2d(image, (1, p))

    def forward(self, batch: dict) -> dict:
        camera = self.camera(batch["images"])
        calib = batch["calib"]
        pseudo = pseudo_depth_range_image(camera["depth"], calib["intrinsics"], calib["cam_to_lidar"],
                                          self.pseudo_spec)
        lidar = batch["lidar_range"] if self.cfg.appearance else batch["lidar_range"][:, :1]
        tokens_c = self.ot_camera(self._columns(pseudo))
        tokens_l = self.ot_lidar(self._columns(lidar))
        return {"descriptor": self.fusion(tokens_c, tokens_l), "depth": camera["depth"], "pseudo_range": pseudo,
                "encoder_features": camera["encoder_features"]}
