"""Pinhole and spherical projections, and the nearest-point-wins range image, NumPy or torch.

The same spherical projection serves the LiDAR range image, the appearance-rendered range image and the
pseudo-depth range image of the camera branch (the paper's point: one geometry for every interaction).
Conventions (shared/DESIGN.md §2, facts from LCPR `tools/utils.py::range_projection`):
points are first rotated −90° about z so that column W/2 looks forward (LIDAR_TOP has y forward);
yaw = −atan2(y, x), pitch = asin(z / r); col = ⌊½(yaw/π + 1)·W⌋, row = ⌊(1 − (pitch + |fov_down|)/fov)·H⌋,
both clamped to the image as the released code does; only 0 < r < max_range is kept; empty pixels are −1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from array_api_compat import array_namespace, is_torch_array
from array_api_compat import device as _device

EMPTY = -1.0


@dataclass(frozen=True)
class RangeImageSpec:
    """Size and field of view of a spherical range image."""

    height: int = 32
    width: int = 1056
    fov_up_deg: float = 10.0
    fov_down_deg: float = -30.0
    max_range: float = 80.0
    yaw_offset_deg: float = -90.0  # rotation about z applied before projecting (LCPR's −90°)

    def __post_init__(self):
        if self.height < 1 or self.width < 1:
            raise ValueError(f"range image size must be positive, got {self.height}x{self.width}")
        if not self.fov_up_deg > self.fov_down_deg:
            raise ValueError(f"fov_up_deg ({self.fov_up_deg}) must exceed fov_down_deg ({self.fov_down_deg})")


LIDAR_RANGE_SPEC = RangeImageSpec()  # 32 x 1056, the LiDAR and the rendered range images
PSEUDO_RANGE_SPEC = RangeImageSpec(height=352)  # 352 x 1056, the camera branch's pseudo-depth image


def pinhole_project(points_cam, intrinsics, eps: float = 1e-6):
    """(..., N, 3) points in a camera frame (x right, y down, z forward) -> (uv (..., N, 2), depth (..., N)).

    uv are continuous pixel coordinates: pixel (row, col) covers [col, col+1) x [row, row+1).
    Points at or behind the camera get finite but meaningless uv; callers mask with depth > 0.
    """
    xp = array_namespace(points_cam, intrinsics)
    depth = points_cam[..., 2]
    uvw = points_cam @ xp.matrix_transpose(intrinsics)
    safe = xp.where(xp.abs(depth) > eps, depth, xp.full_like(depth, eps))
    uv = uvw[..., :2] / safe[..., None]
    return uv, depth


def spherical_project(points, spec: RangeImageSpec):
    """(..., N, 3) points in the LiDAR frame -> rows, cols (int64), ranges and a validity mask, each (..., N)."""
    xp = array_namespace(points)
    c, s = math.cos(math.radians(spec.yaw_offset_deg)), math.sin(math.radians(spec.yaw_offset_deg))
    x = c * points[..., 0] - s * points[..., 1]
    y = s * points[..., 0] + c * points[..., 1]
    z = points[..., 2]
    rng = xp.sqrt(x * x + y * y + z * z)
    valid = (rng > 0) & (rng < spec.max_range)
    safe = xp.where(rng > 0, rng, xp.ones_like(rng))
    yaw = -xp.atan2(y, x)
    pitch = xp.asin(xp.clip(z / safe, -1.0, 1.0))
    fov_down = math.radians(abs(spec.fov_down_deg))
    fov = math.radians(spec.fov_up_deg - spec.fov_down_deg)
    u = xp.floor(0.5 * (yaw / math.pi + 1.0) * spec.width)
    v = xp.floor((1.0 - (pitch + fov_down) / fov) * spec.height)
    cols = xp.astype(xp.clip(u, 0, spec.width - 1), xp.int64)
    rows = xp.astype(xp.clip(v, 0, spec.height - 1), xp.int64)
    return rows, cols, rng, valid


def nearest_per_pixel(pixel, depth, n_pixels: int):
    """Index of the nearest point in each of `n_pixels` bins (ties: the lower index), −1 where empty.

    pixel: (N,) int64 bin of each point; depth: (N,) its distance. No Python loop over points:
    NumPy sorts once; torch uses one scatter-min over packed (depth, index) keys, on any device.
    """
    n = pixel.shape[0]
    if is_torch_array(pixel):
        import torch

        # One scatter-min over a packed key: the float32 bit pattern of a non-negative depth orders like
        # the depth itself, so (bits << 32) | index picks the nearest point, ties to the lower index.
        d = depth.detach().to(torch.float32).clamp(min=0).contiguous()
        key = (d.view(torch.int32).to(torch.int64) << 32) | torch.arange(n, device=pixel.device)
        best = torch.full((n_pixels,), torch.iinfo(torch.int64).max, dtype=torch.int64, device=pixel.device)
        best = best.scatter_reduce(0, pixel, key, reduce="amin", include_self=True)
        empty = best == torch.iinfo(torch.int64).max
        return torch.where(empty, torch.full_like(best, -1), best & 0xFFFFFFFF)
    pixels, points = nearest_per_pixel_sparse(pixel, depth)
    winner = np.full(n_pixels, -1, dtype=np.int64)
    winner[pixels] = points
    return winner


def nearest_per_pixel_sparse(pixel: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """NumPy: the occupied bins (ascending) and the index of the nearest point in each (ties: lower index)."""
    n = len(pixel)
    if n and depth.min() >= 0 and pixel.max() < 2**31:
        # One stable sort of a packed key: pixel in the high word, the float32 bits of the depth (which order
        # like the depth for non-negative values) in the low word; equal keys keep the lower index first.
        key = (pixel.astype(np.uint64) << np.uint64(32)) | depth.astype(np.float32).view(np.uint32).astype(np.uint64)
        order = np.argsort(key, kind="stable")
    else:
        order = np.lexsort((np.arange(n), depth, pixel))
    sorted_pix = pixel[order]
    first = np.ones(n, dtype=bool)
    first[1:] = sorted_pix[1:] != sorted_pix[:-1]
    return sorted_pix[first], order[first]


def range_image(points, spec: RangeImageSpec, features=None, valid=None):
    """Spherical range image of (B, N, 3) or (N, 3) points; the nearest point wins each pixel.

    features: optional (..., N, C) values carried by each point (intensity, RGB, visibility); the winner's
    values fill channels 1..C. valid: optional (..., N) mask of points to use (padding, removed points).
    Returns (..., 1 + C, H, W): channel 0 is the range in metres; every channel is −1 where no point fell.
    Gradients flow from the output to the ranges (hence to the points) and to the features.
    """
    xp = array_namespace(points)
    batched = points.ndim == 3
    if not batched:
        points = points[None]
        features = None if features is None else features[None]
        valid = None if valid is None else valid[None]
    b, n = points.shape[0], points.shape[1]
    rows, cols, rng, ok = spherical_project(points, spec)
    if valid is not None:
        ok = ok & valid
    hw = spec.height * spec.width
    offset = xp.reshape(xp.arange(b, dtype=xp.int64, device=_device(points)) * hw, (b, 1))
    pixel = rows * spec.width + cols + offset
    trash = b * hw  # invalid points land in one extra bin that is dropped
    pixel = xp.where(ok, pixel, xp.full_like(pixel, trash))
    flat_rng = xp.reshape(rng, (b * n,))
    winner = nearest_per_pixel(xp.reshape(pixel, (b * n,)), flat_rng, trash + 1)[:trash]
    hit = winner >= 0
    safe = xp.where(hit, winner, xp.zeros_like(winner))
    channels = [flat_rng]
    if features is not None:
        flat_feat = xp.reshape(features, (b * n, features.shape[-1]))
        channels += [flat_feat[:, k] for k in range(features.shape[-1])]
    empty = xp.full((trash,), EMPTY, dtype=flat_rng.dtype, device=_device(points))
    images = [xp.where(hit, xp.take(ch, safe, axis=0), empty) for ch in channels]
    out = xp.reshape(xp.stack(images, axis=0), (len(images), b, spec.height, spec.width))
    out = xp.permute_dims(out, (1, 0, 2, 3))
    return out if batched else out[0]


def range_image_to_points(image, spec: RangeImageSpec):
    """(..., H, W) range image -> (..., H*W, 3) points at the pixel centres' directions, and a validity mask.

    The inverse of the spherical projection up to the pixel grid: how a scan is recovered from its range
    image (used by the reprojection loss). Returns points in the LiDAR frame (the yaw offset undone).
    """
    xp = array_namespace(image)
    h, w = spec.height, spec.width
    dev = _device(image)
    cols = (xp.astype(xp.arange(w, device=dev), image.dtype) + 0.5) / w
    rows = (xp.astype(xp.arange(h, device=dev), image.dtype) + 0.5) / h
    yaw = -(cols * 2.0 - 1.0) * math.pi  # yaw = -atan2(y, x) in the rotated frame
    fov_down = math.radians(abs(spec.fov_down_deg))
    pitch = (1.0 - rows) * math.radians(spec.fov_up_deg - spec.fov_down_deg) - fov_down
    cos_p = xp.reshape(xp.cos(pitch), (h, 1))
    xr = cos_p * xp.reshape(xp.cos(yaw), (1, w))
    yr = cos_p * xp.reshape(xp.sin(yaw), (1, w))
    zr = xp.reshape(xp.sin(pitch), (h, 1)) * xp.ones((1, w), dtype=image.dtype, device=dev)
    c, s = math.cos(math.radians(spec.yaw_offset_deg)), math.sin(math.radians(spec.yaw_offset_deg))
    x, y = c * xr + s * yr, -s * xr + c * yr  # undo the yaw offset applied before projecting
    directions = xp.reshape(xp.stack([x, y, zr], axis=-1), (h * w, 3))
    flat = xp.reshape(image, (*image.shape[:-2], h * w))
    return flat[..., None] * directions, flat > 0
