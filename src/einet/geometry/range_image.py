"""The nearest-point-wins range image, NumPy or torch: one scatter-min idea behind every image of points.

`nearest_per_pixel` is the only place where points compete for a pixel; the LiDAR range image, the rendered
range image, the pseudo-depth range image, the sparse depth targets and the rendering's choice of camera all
go through it. Empty pixels are -1.
"""

from __future__ import annotations

import numpy as np
from array_api_compat import array_namespace, is_torch_array
from array_api_compat import device as _device

from .projection import RangeImageSpec, spherical_project

EMPTY = -1.0


def nearest_per_pixel(pixel, depth, n_pixels: int):
    """Index of the nearest point in each of `n_pixels` bins (ties: the lower index), -1 where empty.

    pixel: (N,) int64 bin of each point; depth: (N,) its distance (not NaN). Two scatter-mins, no loop over
    points: the smallest depth of each bin, then the lowest index among the points at that depth. torch on
    any device (no gradient: which point wins is not differentiable), NumPy through `np.minimum.at`.
    """
    xp = array_namespace(pixel, depth)
    n = pixel.shape[0]
    if not is_torch_array(pixel):
        pixel = np.asarray(pixel, dtype=np.int64)
        if n and (pixel.min() < 0 or pixel.max() >= n_pixels):  # NumPy would wrap a negative index
            raise ValueError(f"nearest_per_pixel: bins must lie in [0, {n_pixels}), got {pixel.min()}..{pixel.max()}")
    else:
        depth = depth.detach()
    dev = _device(depth)
    best = _scatter_min(xp.full(n_pixels, float("inf"), dtype=depth.dtype, device=dev), pixel, depth)
    index = xp.arange(n, dtype=xp.int64, device=dev)
    candidate = xp.where(depth == xp.take(best, pixel, axis=0), index, xp.full_like(index, n))
    winner = _scatter_min(xp.full(n_pixels, n, dtype=xp.int64, device=dev), pixel, candidate)
    return xp.where(winner < n, winner, xp.full_like(winner, -1))


def _scatter_min(target, index, values):
    """target[index[i]] = min(target[index[i]], values[i]) for every i, in place; returns target."""
    if is_torch_array(target):
        return target.scatter_reduce_(0, index, values, reduce="amin")
    np.minimum.at(target, index, values)
    return target


def range_image(points, spec: RangeImageSpec, features=None, valid=None):
    """Spherical range image of (B, N, 3) or (N, 3) points; the nearest point wins each pixel.

    features: optional (..., N, C) values carried by each point (intensity, RGB, visibility); the winner's
    values fill channels 1..C. valid: optional (..., N) mask of points to use (padding, removed points).
    Returns (..., 1 + C, H, W): channel 0 is the range in metres; every channel is -1 where no point fell.
    Gradients flow from the output to the winners' ranges (hence to the points) and features.
    """
    winner, rng = range_image_winners(points, spec, valid)
    return image_of_winners(winner, rng, spec, features)


def range_image_winners(points, spec: RangeImageSpec, valid=None):
    """The nearest point of each pixel: winner (..., H*W) int64 (-1 where empty) and ranges (..., N).

    The first half of `range_image`, for callers that need only the winning points' values (appearance
    rendering samples colours for those alone).
    """
    xp = array_namespace(points)
    batched = points.ndim == 3
    if not batched:
        points = points[None]
        valid = None if valid is None else valid[None]
    b, n = points.shape[0], points.shape[1]
    rows, cols, rng, ok = spherical_project(points, spec)
    if valid is not None:
        ok = ok & valid
    hw = spec.height * spec.width
    # The scans of a batch side by side in one scatter; points dropped go to one extra bin.
    offset = xp.reshape(xp.arange(b, dtype=xp.int64, device=_device(points)) * hw, (b, 1))
    pixel = xp.where(ok, rows * spec.width + cols + offset, xp.full_like(rows, b * hw))
    winner = nearest_per_pixel(xp.reshape(pixel, (b * n,)), xp.reshape(rng, (b * n,)), b * hw + 1)[:-1]
    first = xp.reshape(xp.arange(b, dtype=xp.int64, device=_device(points)) * n, (b, 1))
    winner = xp.reshape(winner, (b, hw))
    winner = xp.where(winner >= 0, winner - first, winner)  # indices within each scan
    return (winner, rng) if batched else (winner[0], rng[0])


def image_of_winners(winner, rng, spec: RangeImageSpec, features=None):
    """(..., 1 + C, H, W) image of the winners' ranges (..., N) and features (..., N, C), -1 where empty."""
    xp = array_namespace(rng)
    batched = rng.ndim == 2
    if not batched:
        winner, rng = winner[None], rng[None]
        features = None if features is None else features[None]
    b, n = rng.shape
    hit = winner >= 0
    offset = xp.reshape(xp.arange(b, dtype=xp.int64, device=_device(rng)) * n, (b, 1))
    flat_winner = xp.reshape(xp.where(hit, winner, xp.zeros_like(winner)) + offset, (-1,))
    values = xp.reshape(rng, (b * n, 1))
    if features is not None:  # one row gather for every channel: the winner's range and its features
        values = xp.concat([values, xp.astype(xp.reshape(features, (b * n, features.shape[-1])), values.dtype)],
                           axis=1)
    taken = xp.where(xp.reshape(hit, (-1, 1)), xp.take(values, flat_winner, axis=0),
                     xp.asarray(EMPTY, dtype=values.dtype))
    out = xp.permute_dims(xp.reshape(taken, (b, spec.height, spec.width, values.shape[1])), (0, 3, 1, 2))
    return out if batched else out[0]
