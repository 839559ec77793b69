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

from .compiled import (
    approximate_angles,
    gather_winners,
    scatter_nearest,
    spherical_coordinates,
    spherical_pixels,
)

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
    cols = xp.astype(xp.clip(u, 0, spec.width - 1), xp.int64)
    rows = xp.astype(xp.clip(v, 0, spec.height - 1), xp.int64)
    return rows, cols, rng, valid


def _yaw(x, y, degrees: float):
    """(x, y) rotated about z; quarter turns exactly (LCPR's −90° is x, y -> y, −x), in the input's dtype."""
    quarter = degrees / 90.0
    if quarter == round(quarter):
        c, s = ((1, 0), (0, 1), (-1, 0), (0, -1))[round(quarter) % 4]
        return (x if c == 1 else -x if c == -1 else -s * y), (y if c == 1 else -y if c == -1 else s * x)
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return c * x - s * y, s * x + c * y


def nearest_per_pixel(pixel, depth, n_pixels: int):
    """Index of the nearest point in each of `n_pixels` bins (ties: the lower index), −1 where empty.

    pixel: (N,) int64 bin of each point; depth: (N,) its non-negative distance. No Python loop over points:
    one minimum per bin over a packed key, the float32 bit pattern of the depth (which orders like the depth
    itself) in the high word and the point's index in the low word, so the nearest point wins and ties go to
    the lower index. torch: one scatter-min, on any device; NumPy: the same minimum in one compiled pass.
    """
    n = pixel.shape[0]
    if is_torch_array(pixel):
        import torch

        d = depth.detach().to(torch.float32).clamp(min=0).contiguous()
        key = (d.view(torch.int32).to(torch.int64) << 32) | torch.arange(n, device=pixel.device)
        best = torch.full((n_pixels,), torch.iinfo(torch.int64).max, dtype=torch.int64, device=pixel.device)
        best = best.scatter_reduce(0, pixel, key, reduce="amin", include_self=True)
        empty = best == torch.iinfo(torch.int64).max
        return torch.where(empty, torch.full_like(best, -1), best & 0xFFFFFFFF)
    pixel = np.asarray(pixel, dtype=np.int64)
    if n and (pixel.min() < 0 or pixel.max() >= n_pixels):  # the compiled loop does not check its bounds
        raise ValueError(f"nearest_per_pixel: bins must lie in [0, {n_pixels}), got {pixel.min()}..{pixel.max()}")
    bits = np.maximum(np.asarray(depth, dtype=np.float32), 0).view(np.uint32)
    return scatter_nearest(pixel, bits, n_pixels)


def range_image(points, spec: RangeImageSpec, features=None, valid=None):
    """Spherical range image of (B, N, 3) or (N, 3) points; the nearest point wins each pixel.

    features: optional (..., N, C) values carried by each point (intensity, RGB, visibility); the winner's
    values fill channels 1..C. valid: optional (..., N) mask of points to use (padding, removed points).
    Returns (..., 1 + C, H, W): channel 0 is the range in metres; every channel is −1 where no point fell.
    Gradients flow from the output to the ranges (hence to the points) and to the features.
    """
    winner, rng = range_image_winners(points, spec, valid)
    return image_of_winners(winner, rng, spec, features)


def range_image_winners(points, spec: RangeImageSpec, valid=None):
    """The nearest point of each pixel: winner (..., H*W) int64 (−1 where empty) and ranges (..., N).

    The first half of `range_image`, for callers that need only the winning points' values (appearance
    rendering samples colours for those alone).
    """
    xp = array_namespace(points)
    if not is_torch_array(points) and points.ndim == 2 and spec.yaw_offset_deg % 90 == 0:
        pixel, rng = _pixels_of_one_scan(points, spec, valid)  # the points dropped go to one extra bin
        return nearest_per_pixel(pixel, rng, spec.height * spec.width + 1)[:-1], rng
    batched = points.ndim == 3
    if not batched:
        points = points[None]
        valid = None if valid is None else valid[None]
    b, n = points.shape[0], points.shape[1]
    rows, cols, rng, ok = spherical_project(points, spec)
    if valid is not None:
        ok = ok & valid
    hw = spec.height * spec.width
    # One nearest-per-bin scatter for both array types (compiled for NumPy, scatter-min for torch).
    offset = xp.reshape(xp.arange(b, dtype=xp.int64, device=_device(points)) * hw, (b, 1))
    pixel = rows * spec.width + cols + offset
    trash = b * hw  # invalid points land in one extra bin that is dropped
    pixel = xp.where(ok, pixel, xp.full_like(pixel, trash))
    winner = nearest_per_pixel(xp.reshape(pixel, (b * n,)), xp.reshape(rng, (b * n,)), trash + 1)[:trash]
    winner = xp.reshape(winner, (b, hw))
    if b > 1:  # indices within each scan (the first scan's already are: a single scan skips three passes)
        first = xp.reshape(xp.arange(b, dtype=xp.int64, device=_device(points)) * n, (b, 1))
        winner = xp.where(winner >= 0, winner - first, winner)
    return (winner, rng) if batched else (winner[0], rng[0])


def _pixels_of_one_scan(points: np.ndarray, spec: RangeImageSpec, valid=None) -> tuple[np.ndarray, np.ndarray]:
    """The flat pixel (H * W for points dropped) and the range of each point of one NumPy scan, for the
    per-frame preprocessing: the values of `spherical_project` in a third of its time (0.7 instead of 2.1 ms
    for a nuScenes-sized scan here, of the frame geometry's 5 ms budget).

    Three compiled passes replace some thirty NumPy ones, and polynomial atan2 and asin replace NumPy's float32
    ones (scalar libm calls, two thirds of the time). An approximation, or any other library's functions,
    differs from NumPy's in the last bits, which would move points lying at a pixel edge; so each point whose
    pixel could change within a bound far above that difference (64 units in the last place of pi) is
    redone with NumPy's functions, about 220 of a nuScenes-sized scan's 34k. The pixels are bit for bit
    NumPy's (and LCPR's float32 range projection's). Only NumPy and numba run here, not torch's faster
    functions: its OpenMP thread pool hangs in preprocessing workers forked after it started.
    """
    points = np.ascontiguousarray(points)
    if points.dtype not in (np.float32, np.float64):
        points = points.astype(np.float64)
    x, y, rng, sine = spherical_coordinates(points, round(spec.yaw_offset_deg / 90))
    real = points.dtype.type
    valid = np.ones(len(points), bool) if valid is None else np.ascontiguousarray(valid, dtype=bool)
    image = (spec.height, spec.width, real(math.pi), real(0.5), real(math.radians(abs(spec.fov_down_deg))),
             real(math.radians(spec.fov_up_deg - spec.fov_down_deg)), real(spec.max_range))
    slack = real(max(64 * np.spacing(real(math.pi)), 1e-7))  # float64: still 50 x the polynomial's error
    pixel = spherical_pixels(x, y, *approximate_angles(x, y, sine, _ATAN_COEFFICIENTS), rng, valid, *image, slack)
    unsure = np.flatnonzero(pixel < 0)
    if unsure.size:
        ux, uy = x[unsure], y[unsure]
        pixel[unsure] = spherical_pixels(ux, uy, np.arctan2(uy, ux), np.arcsin(sine[unsure]), rng[unsure],
                                         valid[unsure], *image, real(0))
    return pixel, rng


def fit_odd_function(fn, upper: float, degree: int) -> np.ndarray:
    """Coefficients c of an odd function fn(a) ~ a (c0 + c1 a^2 + ...) on [0, upper]: least squares at
    Chebyshev nodes. atan on [0, 1] at degree 9 is about 2e-9 rad off (the tests measure each use)."""
    a = (np.cos(np.linspace(0, np.pi, 4001)) * 0.5 + 0.5) * upper
    ratio = np.ones_like(a)  # fn(a) / a -> fn'(0) = 1 at a = 0 for atan and asin
    ratio[a > 0] = fn(a[a > 0]) / a[a > 0]
    return np.polynomial.polynomial.polyfit(a * a, ratio, degree)


_ATAN_COEFFICIENTS = fit_odd_function(np.arctan, 1.0, 9)


def image_of_winners(winner, rng, spec: RangeImageSpec, features=None):
    """(..., 1 + C, H, W) image of the winners' ranges (..., N) and features (..., N, C), −1 where empty."""
    xp = array_namespace(rng)
    batched = rng.ndim == 2
    if not batched:
        winner, rng = winner[None], rng[None]
        features = None if features is None else features[None]
    b, n = rng.shape
    if not is_torch_array(rng):
        rest = np.zeros((b, n, 0), rng.dtype) if features is None else np.ascontiguousarray(features, dtype=rng.dtype)
        out = gather_winners(np.ascontiguousarray(winner), np.ascontiguousarray(rng), rest, EMPTY)
        out = out.reshape(b, -1, spec.height, spec.width)
        return out if batched else out[0]
    hit = winner >= 0
    flat_winner = xp.reshape(xp.where(hit, winner, xp.zeros_like(winner)) + xp.reshape(
        xp.arange(b, dtype=xp.int64, device=_device(rng)) * n, (b, 1)), (-1,))
    values = xp.reshape(rng, (b * n, 1))
    if features is not None:  # one row gather for every channel: the winner's range and its features
        values = xp.concat([values, xp.astype(xp.reshape(features, (b * n, features.shape[-1])), values.dtype)],
                           axis=1)
    taken = xp.where(xp.reshape(hit, (-1, 1)), xp.take(values, flat_winner, axis=0),
                     xp.asarray(EMPTY, dtype=values.dtype))
    out = xp.permute_dims(xp.reshape(taken, (b, spec.height, spec.width, values.shape[1])), (0, 3, 1, 2))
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
