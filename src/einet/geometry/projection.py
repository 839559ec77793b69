"""Pinhole and spherical projections and their inverses, NumPy or torch.

The same spherical projection serves the LiDAR range image, the appearance-rendered range image, the
pseudo-depth range image of the camera branch and the reprojection loss (the paper's point: one geometry for
every interaction). The range-image convention is LCPR's (`tools/utils.py::range_projection`):
points are first rotated -90 degrees about z so that column W/2 looks forward (LIDAR_TOP has y forward);
yaw = -atan2(y, x), pitch = asin(z / r); col = floor((yaw / pi + 1) W / 2), row = floor((1 - (pitch +
|fov_down|) / fov) H), both clamped to the image as the released code does; only 0 < r < max_range is kept.
A spec with `outside="drop"` instead marks points above or below its vertical field of view invalid (the
pseudo-depth image: camera pixels above +10 degrees would otherwise pile into the top row).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from array_api_compat import array_namespace
from array_api_compat import device as _device


@dataclass(frozen=True)
class RangeImageSpec:
    """Size and field of view of a spherical range image."""

    height: int = 32
    width: int = 1056
    fov_up_deg: float = 10.0
    fov_down_deg: float = -30.0
    max_range: float = 80.0
    yaw_offset_deg: float = -90.0  # rotation about z applied before projecting (LCPR's -90 degrees)
    outside: str = "clamp"  # points outside the vertical field of view: "clamp" into the edge rows, or "drop"

    def __post_init__(self):
        if self.outside not in ("clamp", "drop"):
            raise ValueError(f"range image 'outside' must be clamp or drop, got {self.outside!r}")
        if self.height < 1 or self.width < 1:
            raise ValueError(f"range image size must be positive, got {self.height}x{self.width}")
        if not self.fov_up_deg > self.fov_down_deg:
            raise ValueError(f"fov_up_deg ({self.fov_up_deg}) must exceed fov_down_deg ({self.fov_down_deg})")


LIDAR_RANGE_SPEC = RangeImageSpec()  # 32 x 1056, the LiDAR and the rendered range images
# 352 x 1056, the camera branch's pseudo-depth image; camera points above or below its field of view dropped
PSEUDO_RANGE_SPEC = RangeImageSpec(height=352, outside="drop")


def pinhole_project(points, intrinsics, transform=None, eps: float = 1e-6):
    """(..., N, 3) points -> (uv (..., N, 2), depth (..., N)) in cameras with (..., 3, 3) intrinsics.

    Points are in the camera frame (x right, y down, z forward), or, with `transform` (..., 4, 4), in the
    frame it maps into the camera's: K and the transform are then composed first, in the transform's
    precision, so that one matrix product in the points' dtype does both. uv are continuous pixel
    coordinates: pixel (row, col) covers [col, col+1) x [row, row+1). Points at or behind the camera get
    finite but meaningless uv; callers mask with depth > 0.
    """
    xp = array_namespace(points, intrinsics)
    if transform is None:
        uvw = points @ xp.matrix_transpose(intrinsics)
    else:
        matrix = xp.astype(intrinsics @ transform[..., :3, :], points.dtype)  # (..., 3, 4)
        # Homogeneous points: NumPy adds a translation over a last axis of 3 an element at a time.
        ones = xp.ones((*points.shape[:-1], 1), dtype=points.dtype, device=_device(points))
        uvw = xp.concat([points, ones], axis=-1) @ xp.matrix_transpose(matrix)
    depth = uvw[..., 2]  # K's last row is (0, 0, 1)
    safe = xp.where(xp.abs(depth) > eps, depth, xp.full_like(depth, eps))
    return xp.stack([uvw[..., 0] / safe, uvw[..., 1] / safe], axis=-1), depth  # long loops, as above


def back_project(depth, intrinsics):
    """(..., H, W) depth along z at pixel centres with (..., 3, 3) intrinsics -> (..., H*W, 3) camera-frame
    points, row by row: the inverse of `pinhole_project` for a depth map."""
    xp = array_namespace(depth, intrinsics)
    h, w = depth.shape[-2:]
    dev = _device(depth)
    u = xp.astype(xp.arange(w, device=dev), depth.dtype) + 0.5
    v = xp.astype(xp.arange(h, device=dev), depth.dtype) + 0.5
    u = xp.reshape(xp.broadcast_to(u[None, :], (h, w)), (-1,))
    v = xp.reshape(xp.broadcast_to(v[:, None], (h, w)), (-1,))
    # K is upper triangular (fx, skew, cx / fy, cy / 1): its inverse in closed form, which ONNX can export
    # (it has no general matrix inverse).
    fx, skew, cx = (intrinsics[..., 0, i][..., None] for i in range(3))
    fy, cy = intrinsics[..., 1, 1][..., None], intrinsics[..., 1, 2][..., None]
    y = (v - cy) / fy
    x = (u - cx - skew * y) / fx
    rays = xp.stack([x, y, xp.ones_like(x)], axis=-1)  # (..., H*W, 3), z = 1
    return rays * xp.reshape(depth, (*depth.shape[:-2], h * w, 1))


def spherical_project(points, spec: RangeImageSpec):
    """(..., N, 3) points in the LiDAR frame -> rows, cols (int64), ranges and a validity mask, each (..., N)."""
    xp = array_namespace(points)
    x, y = _yaw(points[..., 0], points[..., 1], spec.yaw_offset_deg)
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
    if spec.outside == "drop":
        valid = valid & (v >= 0) & (v < spec.height)
    cols = xp.astype(xp.clip(u, 0, spec.width - 1), xp.int64)
    rows = xp.astype(xp.clip(v, 0, spec.height - 1), xp.int64)
    return rows, cols, rng, valid


def _yaw(x, y, degrees: float):
    """(x, y) rotated about z. Quarter turns are exact (LCPR's -90 degrees is x, y -> y, -x), so that the
    pixels of a float32 scan are those of LCPR's float32 code."""
    quarter = degrees / 90.0
    if quarter == round(quarter):
        c, s = ((1, 0), (0, 1), (-1, 0), (0, -1))[round(quarter) % 4]
        return (x if c == 1 else -x if c == -1 else -s * y), (y if c == 1 else -y if c == -1 else s * x)
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return c * x - s * y, s * x + c * y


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
