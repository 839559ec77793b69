"""Pseudo depth -> range image, and reprojection: torch, batched, on any device, differentiable.

The camera branch predicts a depth map per camera; back-projecting every pixel with the intrinsics, moving
it to the LiDAR frame and projecting it spherically gives a 352 x 1056 range image (paper §III-B) that the
OT-C module reads like a LiDAR scan. Gradients flow from the range image to the depth values; the nearest
point wins each pixel by scatter (no Python loop over pixels or points).
"""

from __future__ import annotations

import math
from dataclasses import replace

import torch

from ..geometry import range_image, transform_points
from ..geometry.projection import LIDAR_RANGE_SPEC, PSEUDO_RANGE_SPEC, RangeImageSpec


def _pixel_grid(height: int, width: int, like: torch.Tensor) -> torch.Tensor:
    """(H*W, 3) homogeneous pixel centres [u + 0.5, v + 0.5, 1]."""
    v, u = torch.meshgrid(torch.arange(height, device=like.device, dtype=like.dtype) + 0.5,
                          torch.arange(width, device=like.device, dtype=like.dtype) + 0.5, indexing="ij")
    return torch.stack([u, v, torch.ones_like(u)], -1).reshape(-1, 3)


def pseudo_depth_range_image(depth: torch.Tensor, intrinsics: torch.Tensor, cam_to_lidar: torch.Tensor,
                             spec: RangeImageSpec = PSEUDO_RANGE_SPEC, valid: torch.Tensor | None = None
                             ) -> torch.Tensor:
    """(B, C, H, W) depths (metres along z) -> (B, 1, spec.height, spec.width) range image, -1 where empty.

    intrinsics (B, C, 3, 3) at the depth maps' resolution; cam_to_lidar (B, C, 4, 4); valid an optional
    (B, C, H, W) mask of pixels to use.
    """
    b, c, h, w = depth.shape
    # Fold K^-1, the camera rotation and the range image's yaw offset into one 3 x 3 per camera, so each
    # pixel costs one small matrix product and one multiply-add: point = depth * (M pixel) + t.
    yaw = math.radians(spec.yaw_offset_deg)
    turn = torch.tensor([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]],
                        dtype=depth.dtype, device=depth.device)
    m = turn @ cam_to_lidar[..., :3, :3].to(depth.dtype) @ torch.linalg.inv(intrinsics.to(depth.dtype))
    t = cam_to_lidar[..., :3, 3].to(depth.dtype) @ turn.T  # (B, C, 3)
    directions = _pixel_grid(h, w, depth) @ m.transpose(-1, -2)  # (B, C, HW, 3)
    points = torch.addcmul(t[:, :, None, :], directions, depth.reshape(b, c, h * w, 1)).reshape(b, c * h * w, 3)
    mask = None if valid is None else valid.reshape(b, c * h * w)
    return range_image(points, replace(spec, yaw_offset_deg=0.0), valid=mask)


def reproject_range_image(points: torch.Tensor, relative_pose: torch.Tensor,
                          spec: RangeImageSpec = LIDAR_RANGE_SPEC, valid: torch.Tensor | None = None
                          ) -> torch.Tensor:
    """Points (B, N, 3) of one scan moved into another frame by (B, 4, 4) poses, as a range image.

    The range values are differentiable in the pose (the pixel a point lands in is not), which is what the
    reprojection loss L_r needs to train PoseNet.
    """
    return range_image(transform_points(relative_pose, points), spec, valid=valid)
