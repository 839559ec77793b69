"""Pseudo depth -> range image, and reprojection: torch, batched, on any device, differentiable.

The camera branch predicts a depth map per camera; back-projecting every pixel with the intrinsics, moving
it to the LiDAR frame and projecting it spherically gives a 352 x 1056 range image (paper §III-B) that the
OT-C module reads like a LiDAR scan. Gradients flow from the range image to the depth values; the nearest
point wins each pixel by scatter (no Python loop over pixels or points).
"""

from __future__ import annotations

import math

import torch

from ..geometry import range_image, transform_points
from ..geometry.projection import LIDAR_RANGE_SPEC, PSEUDO_RANGE_SPEC, RangeImageSpec

_NONE = torch.iinfo(torch.int32).max  # "no point yet": larger than the bit pattern of any finite float32 range
_ROWS_PER_BAND = 176  # half a 352-row depth map: fewer, larger bands beat smaller ones on the CPU
_BANDED_FROM_PIXELS = 65536  # per map; below, one pass over the whole batch is faster (measured here)


def pseudo_depth_range_image(depth: torch.Tensor, intrinsics: torch.Tensor, cam_to_lidar: torch.Tensor,
                             spec: RangeImageSpec = PSEUDO_RANGE_SPEC, valid: torch.Tensor | None = None,
                             *, banded: bool | None = None) -> torch.Tensor:
    """(B, C, H, W) depths (metres along z) -> (B, 1, spec.height, spec.width) range image, -1 where empty.

    intrinsics (B, C, 3, 3) at the depth maps' resolution; cam_to_lidar (B, C, 4, 4); valid an optional
    (B, C, H, W) mask of pixels to use. The same spherical projection as `einet.geometry.range_image`; the
    nearest range wins each pixel. With gradients on, one differentiable float scatter-min over all pixels
    (ties share the gradient); without, an int32 scatter-min over the ranges' bit patterns, in bands of rows
    (`banded`; by default on the CPU for maps of 64k pixels or more). Every path gives the same image.
    """
    b, c, h, w = depth.shape
    dtype = depth.dtype
    # Fold K^-1, the camera rotation and the range image's yaw offset into one 3 x 3 per camera: the ray of
    # pixel (u, v) is m[:, 0] u + m[:, 1] v + m[:, 2] (a column term plus a row term), its point t + depth ray.
    yaw = math.radians(spec.yaw_offset_deg)
    turn = torch.tensor([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]],
                        dtype=dtype, device=depth.device)
    m = turn @ cam_to_lidar[..., :3, :3].to(dtype) @ torch.linalg.inv(intrinsics.to(dtype))
    t = cam_to_lidar[..., :3, 3].to(dtype) @ turn.T  # (B, C, 3)
    u = torch.arange(w, device=depth.device, dtype=dtype) + 0.5
    v = torch.arange(h, device=depth.device, dtype=dtype) + 0.5
    col_term = m[..., :, 0, None] * u + m[..., :, 2, None]  # (B, C, 3, W)
    row_term = m[..., :, 1, None] * v  # (B, C, 3, H)
    hw = spec.height * spec.width

    differentiable = (torch.is_grad_enabled() and depth.requires_grad) or dtype != torch.float32
    if banded is None:  # on a GPU few large kernels beat many small ones, and so they do for small maps
        banded = depth.device.type == "cpu" and h * w >= _BANDED_FROM_PIXELS
    if differentiable or not banded:
        rays = col_term[..., None, :] + row_term[..., None]  # (B, C, 3, H, W)
        pixel, rng, drop = _project(depth, rays, t, spec)
        if valid is not None:
            drop |= ~valid
        pixel = (pixel + torch.arange(b, device=depth.device).view(b, 1, 1, 1) * hw).reshape(-1)
        if not differentiable:
            best = _nearest_by_bits(pixel, rng, drop, _empty_bits(b * hw, depth.device))
            return _bits_to_image(best).reshape(b, 1, spec.height, spec.width)
        ranges = rng.masked_fill(drop, float("inf")).reshape(-1)  # dropped points never win
        out = torch.full((b * hw,), float("inf"), dtype=dtype, device=depth.device)
        out = out.scatter_reduce(0, pixel, ranges, reduce="amin", include_self=True)
        return out.masked_fill(torch.isinf(out), -1.0).reshape(b, 1, spec.height, spec.width)

    # CPU inference: bands of rows keep each pass's planes in the cache.
    best = _empty_bits(b * hw, depth.device)
    with torch.no_grad():
        for i in range(b):
            for j in range(c):
                for r0 in range(0, h, _ROWS_PER_BAND):
                    rows = slice(r0, r0 + _ROWS_PER_BAND)
                    rays = col_term[i, j, :, None, :] + row_term[i, j, :, rows, None]  # (3, rows, W)
                    pixel, rng, drop = _project(depth[i, j, rows], rays, t[i, j], spec)
                    if valid is not None:
                        drop |= ~valid[i, j, rows]
                    if i:
                        pixel += i * hw
                    _nearest_by_bits(pixel.reshape(-1), rng, drop, best)
    return _bits_to_image(best).reshape(b, 1, spec.height, spec.width)


def _empty_bits(n_pixels: int, device) -> torch.Tensor:
    return torch.full((n_pixels,), _NONE, dtype=torch.int32, device=device)


def _nearest_by_bits(pixel: torch.Tensor, rng: torch.Tensor, drop: torch.Tensor, best: torch.Tensor
                     ) -> torch.Tensor:
    """Scatter-min of float32 ranges into `best` as int32 bit patterns (non-negative floats order like them,
    and an int32 scatter-min is several times faster than a float one on the CPU); returns `best`."""
    bits = rng.view(torch.int32).masked_fill_(drop, _NONE).reshape(-1)
    return best.scatter_reduce_(0, pixel, bits, reduce="amin")


def _bits_to_image(best: torch.Tensor) -> torch.Tensor:
    """The ranges in `best`'s own memory (no fresh 1.5 MB image whose pages the kernel must fault in)."""
    return best.view(torch.float32).masked_fill_(best == _NONE, -1.0)


def _project(depth: torch.Tensor, rays: torch.Tensor, t: torch.Tensor, spec: RangeImageSpec
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Depth maps (..., h, w) with their rays (..., 3, h, w) and camera centres (..., 3) -> the pixel index
    in the range image, the range, and whether to drop the point (range not in (0, max)), each (..., h, w).

    Coordinates stay in separate planes (a K = 3 matrix product is slower on the CPU), and one operation
    order serves both callers, so that their ranges agree to the bit.
    """
    x, y, z = torch.addcmul(t[..., None, None], depth[..., None, :, :], rays).unbind(-3)
    rng = (x * x).addcmul_(y, y).addcmul_(z, z).sqrt_()
    with torch.no_grad():  # which pixel a point lands in carries no gradient
        drop = rng >= spec.max_range
        drop |= rng <= 0
        fov_down = math.radians(abs(spec.fov_down_deg))
        fov = math.radians(spec.fov_up_deg - spec.fov_down_deg)
        tiny = torch.finfo(rng.dtype).tiny
        # col = floor(0.5 (yaw / pi + 1) W), yaw = -atan2(y, x); row = floor((1 - (pitch + fov_down) / fov) H),
        # each affine map folded into one multiply and one add.
        col = torch.atan2(y, x).mul_(-0.5 * spec.width / math.pi).add_(0.5 * spec.width)
        sine = z.div_(rng.clamp(min=tiny)) if not rng.requires_grad else z / rng.clamp(min=tiny)  # z may be saved
        pitch = sine.clamp_(-1.0, 1.0).asin_()
        row = pitch.mul_(-spec.height / fov).add_(spec.height * (1.0 - fov_down / fov))
        col = col.floor_().clamp_(0, spec.width - 1)
        row = row.floor_().clamp_(0, spec.height - 1)
        pixel = row.mul_(spec.width).add_(col).to(torch.int64)
    return pixel, rng, drop


def reproject_range_image(points: torch.Tensor, relative_pose: torch.Tensor,
                          spec: RangeImageSpec = LIDAR_RANGE_SPEC, valid: torch.Tensor | None = None
                          ) -> torch.Tensor:
    """Points (B, N, 3) of one scan moved into another frame by (B, 4, 4) poses, as a range image.

    The range values are differentiable in the pose (the pixel a point lands in is not), which is what the
    reprojection loss L_r needs to train PoseNet.
    """
    return range_image(transform_points(relative_pose, points), spec, valid=valid)
