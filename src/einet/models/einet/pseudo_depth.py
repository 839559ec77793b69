"""Pseudo depth -> range image: torch, batched, on any device, differentiable.

The camera branch predicts a depth map per camera; back-projecting every pixel with the intrinsics, moving
it to the LiDAR frame and projecting it spherically gives a 352 x 1056 range image (paper Sec. III-B) that
the OT-C module reads like a LiDAR scan. It is `einet.geometry.range_image` of those points: the nearest
point wins each pixel by scatter, and gradients flow from each pixel to its winner's depth.
"""

from __future__ import annotations

import torch
from torch import nn

from ...geometry import (
    PSEUDO_RANGE_SPEC,
    RangeImageSpec,
    back_project,
    float32_geometry,
    range_image,
    transform_points,
)


def pseudo_depth_range_image(depth: torch.Tensor, intrinsics: torch.Tensor, cam_to_lidar: torch.Tensor,
                             spec: RangeImageSpec = PSEUDO_RANGE_SPEC, valid: torch.Tensor | None = None
                             ) -> torch.Tensor:
    """(B, C, H, W) depths (metres along z) -> (B, 1, spec.height, spec.width) range image, -1 where empty.

    intrinsics (B, C, 3, 3) at the depth maps' resolution; cam_to_lidar (B, C, 4, 4); valid an optional
    (B, C, H, W) mask of pixels to use.
    """
    b, c, h, w = depth.shape
    dtype = torch.float64 if depth.dtype == torch.float64 else torch.float32  # never bf16: see float32_geometry
    with float32_geometry(depth):
        depth = depth.to(dtype)
        in_cams = back_project(depth, intrinsics.to(dtype))  # (B, C, H*W, 3)
        points = transform_points(cam_to_lidar.to(dtype), in_cams).reshape(b, c * h * w, 3)
        return range_image(points, spec, valid=None if valid is None else valid.reshape(b, c * h * w))


class PseudoDepthProjection(nn.Module):
    """`pseudo_depth_range_image` as a module of EINet (no weights), so that hooks can time it (Table IV)."""

    def __init__(self, spec: RangeImageSpec = PSEUDO_RANGE_SPEC):
        super().__init__()
        self.spec = spec

    def forward(self, depth: torch.Tensor, intrinsics: torch.Tensor, cam_to_lidar: torch.Tensor) -> torch.Tensor:
        return pseudo_depth_range_image(depth, intrinsics, cam_to_lidar, self.spec)
