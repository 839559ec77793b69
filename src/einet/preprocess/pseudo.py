"""Pseudo depth -> range image, and reprojection: torch, batched, on any device, differentiable.

The camera branch predicts a depth map per camera; back-projecting every pixel with the intrinsics, moving
it to the LiDAR frame and projecting it spherically gives a 352 x 1056 range image (paper §III-B) that the
OT-C module reads like a LiDAR scan. Gradients flow from the range image to the depth values; the nearest
point wins each pixel by scatter (no Python loop over pixels or points). Inference on the CPU takes compiled
loops (`pseudo_compiled`) that give the same image faster (benchmarks/preprocess_speed.py compares them).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from ..geometry import range_image, transform_points
from ..geometry.projection import LIDAR_RANGE_SPEC, PSEUDO_RANGE_SPEC, RangeImageSpec, fit_odd_function
from .pseudo_compiled import scatter_nearest_ranges, squared_ranges

_NONE = torch.iinfo(torch.int32).max  # "no point yet": larger than the bit pattern of any finite float32 range
# The compiled path's polynomials (float32, 8 coefficients each) and its slacks: the measured error of each
# polynomial plus torch's own (SLEEF's 1 ulp) is below a quarter of its slack (tests/test_pseudo_compiled.py).
_ATAN = tuple(fit_odd_function(np.arctan, 1.0, 7).astype(np.float32))  # a tuple: constants in the loop
_ASIN_LIMIT = 0.6  # asin(0.6) = 36.9 degrees; beyond, a point is outside any field of view the path takes
_ASIN = tuple(fit_odd_function(np.arcsin, _ASIN_LIMIT * 1.02, 7).astype(np.float32))
_ATAN_SLACK, _ASIN_SLACK = 2.5e-6, 5e-7  # radians; ~0.1 % of the points fall within a slack of a pixel edge
_PAD = 64  # torch's SLEEF loops take whole vectors; a ragged tail would go to its scalar atan2 and asin
_COMPILED_FOV_DEG = 35.0  # the compiled path's field of view: inside +-asin(_ASIN_LIMIT), with a margin


def pseudo_depth_range_image(depth: torch.Tensor, intrinsics: torch.Tensor, cam_to_lidar: torch.Tensor,
                             spec: RangeImageSpec = PSEUDO_RANGE_SPEC, valid: torch.Tensor | None = None,
                             *, compiled: bool | None = None) -> torch.Tensor:
    """(B, C, H, W) depths (metres along z) -> (B, 1, spec.height, spec.width) range image, -1 where empty.

    intrinsics (B, C, 3, 3) at the depth maps' resolution; cam_to_lidar (B, C, 4, 4); valid an optional
    (B, C, H, W) mask of pixels to use. The same spherical projection as `einet.geometry.range_image`; the
    nearest range wins each pixel. With gradients on, one differentiable float scatter-min over all pixels
    (ties share the gradient); without, an int32 scatter-min over the ranges' bit patterns: in torch on a GPU,
    compiled on the CPU (`compiled`: by default on the CPU when the field of view lies within +-35 degrees;
    see `pseudo_compiled`). Every path gives the same image, bit for bit.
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
    possible = depth.device.type == "cpu" and max(abs(spec.fov_up_deg), abs(spec.fov_down_deg)) <= _COMPILED_FOV_DEG
    if compiled is None:
        compiled = possible
    elif compiled and not possible:
        raise ValueError(f"pseudo_depth_range_image: compiled=True needs CPU tensors and a field of view within "
                         f"+-{_COMPILED_FOV_DEG:g} degrees, got {depth.device} tensors and a field of view of "
                         f"{spec.fov_down_deg:g}..{spec.fov_up_deg:g} degrees")
    if compiled and not differentiable:
        with torch.no_grad():
            best = _compiled_nearest(depth, valid, col_term, row_term, t, spec)
        return _bits_to_image(best).reshape(b, 1, spec.height, spec.width)
    rays = col_term[..., None, :] + row_term[..., None]  # (B, C, 3, H, W)
    pixel, rng, drop = _project(depth, rays, t[..., None, None], spec)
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


def _compiled_nearest(depth, valid, col_term, row_term, t, spec: RangeImageSpec) -> torch.Tensor:
    """The int32 scatter-min image (B * H * W) of `pseudo_compiled`'s kernels, with the points they leave
    projected here by `_project` itself. The ranges' square roots are torch's (see `pseudo_compiled`)."""
    b, c, h, w = depth.shape
    hw = spec.height * spec.width
    best = _empty_bits(b * hw + 1, depth.device)  # + one bin for the points dropped
    k = np.array([*_angle_scales(spec), spec.max_range, torch.finfo(torch.float32).tiny, _ATAN_SLACK, _ASIN_SLACK,
                  _ASIN_LIMIT], np.float32)
    for i in range(b):
        d, ct, rt, ti = (a[i].detach().contiguous() for a in (depth, col_term, row_term, t))
        ok = torch.ones(c, h, w, dtype=torch.bool) if valid is None else valid[i].contiguous()
        lefts = []
        for j in range(c):  # camera by camera: its 0.9 MB of ranges stay in the caches between the passes
            dj, ctj, rtj, tj = d[j].numpy(), ct[j].numpy(), rt[j].numpy(), ti[j].numpy()
            ranges = squared_ranges(dj, ctj, rtj, tj)
            torch.from_numpy(ranges).sqrt_()  # in place, by torch: the bits of `_project`'s ranges
            left = scatter_nearest_ranges(dj, ranges, ok[j].numpy(), ctj, rtj, tj, k, _ATAN, _ASIN, spec.width,
                                          spec.height, best.numpy(), i * hw, b * hw)
            lefts.append(torch.from_numpy(left) + j * h * w)
        left = torch.cat(lefts)
        if left.numel():  # all cameras' at once: each torch call costs tens of microseconds
            _project_left(left, d, ok, ct, rt, ti, spec, best, i * hw)
    return best[:-1]


def _project_left(left: torch.Tensor, depth, valid, col_term, row_term, t, spec: RangeImageSpec,
                  best: torch.Tensor, offset: int) -> None:
    """Scatter the points at flat indices `left` of one frame's (C, H, W) maps through `_project`, padded to
    whole SLEEF vectors by repeating the last point (a repeat changes no minimum)."""
    c, h, w = depth.shape
    left = torch.cat([left, left[-1:].expand((-left.numel()) % _PAD)])
    camera, v, u = left // (h * w), left // w % h, left % w
    # Contiguous (3, 1, M) planes: torch's vector loops (its fma and SLEEF) take only unit or zero strides.
    rays = (col_term[camera, :, u] + row_term[camera, :, v]).T.contiguous()[:, None]  # as the full path's sum
    pixel, rng, drop = _project(depth.reshape(-1)[left][None], rays, t[camera].T.contiguous()[:, None], spec)
    drop |= ~valid.reshape(-1)[left][None]
    _nearest_by_bits((pixel + offset).reshape(-1), rng, drop, best)


def _angle_scales(spec: RangeImageSpec) -> tuple[float, float, float, float]:
    """col = floor(atan2(y, x) s0 + s1), row = floor(asin(z / range) s2 + s3): col = floor(0.5 (yaw / pi + 1)
    W) with yaw = -atan2(y, x), row = floor((1 - (pitch + fov_down) / fov) H), each folded into one multiply
    and one add (float32 constants in torch, as in the compiled path)."""
    fov_down = math.radians(abs(spec.fov_down_deg))
    fov = math.radians(spec.fov_up_deg - spec.fov_down_deg)
    return -0.5 * spec.width / math.pi, 0.5 * spec.width, -spec.height / fov, spec.height * (1.0 - fov_down / fov)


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
    """Depth maps (..., h, w) with their rays (..., 3, h, w) and camera centres broadcastable to the rays ->
    the pixel index in the range image, the range, and whether to drop the point (range not in (0, max)),
    each (..., h, w).

    Coordinates stay in separate planes (a K = 3 matrix product is slower on the CPU), and one operation
    order serves both callers, so that their ranges agree to the bit.
    """
    x, y, z = torch.addcmul(t, depth[..., None, :, :], rays).unbind(-3)
    rng = (x * x).addcmul_(y, y).addcmul_(z, z).sqrt_()
    with torch.no_grad():  # which pixel a point lands in carries no gradient
        drop = rng >= spec.max_range
        drop |= rng <= 0
        tiny = torch.finfo(rng.dtype).tiny
        col_scale, col_offset, row_scale, row_offset = _angle_scales(spec)
        col = torch.atan2(y, x).mul_(col_scale).add_(col_offset)
        sine = z.div_(rng.clamp(min=tiny)) if not rng.requires_grad else z / rng.clamp(min=tiny)  # z may be saved
        pitch = sine.clamp_(-1.0, 1.0).asin_()
        row = pitch.mul_(row_scale).add_(row_offset)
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
