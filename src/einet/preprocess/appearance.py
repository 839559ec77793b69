"""Camera -> LiDAR: appearance rendering. Each LiDAR point takes the colour of the pixel it projects to.

A point seen by two cameras takes its colour from the one where it lies nearest the image centre (least
lens distortion, most context); points no camera sees are flagged. The rendered range image carries range,
R, G, B and the visibility flag (EINet-rC keeps only the range).
"""

from __future__ import annotations

import numpy as np

from ..geometry import range_image
from ..geometry.projection import LIDAR_RANGE_SPEC, RangeImageSpec
from .cameras import CameraProjection, project_to_cameras
from .lidar import remove_close

_NONE = np.iinfo(np.uint32).max


def bilinear(image: np.ndarray, u: np.ndarray, v: np.ndarray, base: np.ndarray | int = 0) -> np.ndarray:
    """Sample (..., H, W, C) uint8 images at continuous pixel coordinates (pixel centres at +0.5), edges
    clamped. With a stack of images, `base` gives each sample's image as a flat offset (image index * H * W).
    Returns (N, C) float32 in 0..255.
    """
    h, w, channels = image.shape[-3:]
    x = np.clip(u - 0.5, 0, w - 1)
    y = np.clip(v - 0.5, 0, h - 1)
    # The corner to the top left, kept one pixel inside the far edges so that its right and lower
    # neighbours exist; at the edge the weight goes to 1 instead (the same value as clamping the neighbour).
    x0, y0 = np.minimum(x.astype(np.int64), max(w - 2, 0)), np.minimum(y.astype(np.int64), max(h - 2, 0))
    fx = (x - x0).astype(np.float32)[:, None]
    fy = (y - y0).astype(np.float32)[:, None]
    top = base + y0 * w + x0
    dx, dy = int(w > 1), w if h > 1 else 0
    # NumPy, not torch: this runs in forked worker processes, where torch's thread pool can deadlock.
    flat = np.ascontiguousarray(image).reshape(-1, channels)
    a, b, c, d = (np.take(flat, top + offset, axis=0).astype(np.float32) for offset in (0, dx, dy, dy + dx))
    upper = a + (b - a) * fx
    return upper + (c + (d - c) * fx - upper) * fy


def render_appearance(points: np.ndarray, images: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                      min_depth: float = 1.0, projection: CameraProjection | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) RGB in 0..1 and (N,) visibility for LiDAR-frame points, from (C, H, W, 3) uint8 images.

    `projection` may pass the points' projection into these cameras (at the images' resolution) when the
    caller has it already.
    """
    n_cams, h, w = images.shape[:3]
    if n_cams > 8:
        raise ValueError(f"render_appearance: {n_cams} cameras; the camera index is packed into 3 bits (at most 8)")
    if projection is None:
        projection = project_to_cameras(points, intrinsics, lidar_to_cams, (w, h), min_depth)
    p = projection
    # The camera nearest the image centre, for every point at once: a minimum per point over a key whose
    # high bits are the squared distance to the centre (non-negative float32 bits order like the values) and
    # whose low 3 bits name the camera, so each point has one winner and near-ties go to the lower camera.
    centre = ((p.u / w - 0.5) ** 2 + (p.v / h - 0.5) ** 2).astype(np.float32)
    key = (centre.view(np.uint32) & ~np.uint32(7)) | p.camera.astype(np.uint32)
    key[p.depth <= min_depth] = _NONE  # too near this camera: never its colour
    best = np.full(len(points), _NONE, dtype=np.uint32)
    np.minimum.at(best, p.point, key)
    chosen = np.flatnonzero((key == best[p.point]) & (key != _NONE))
    visible = best != _NONE
    rgb = np.zeros((len(points), 3), np.float32)
    rgb[p.point[chosen]] = bilinear(images, p.u[chosen], p.v[chosen], p.camera[chosen] * (h * w)) * np.float32(1 / 255)
    return rgb, visible


def rendered_range_image(points: np.ndarray, images: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                         spec: RangeImageSpec = LIDAR_RANGE_SPEC, projection: CameraProjection | None = None
                         ) -> np.ndarray:
    """(5, H, W) float32: range, R, G, B, visible (1 seen by a camera, 0 not), all -1 where no point.

    Points within 2 m are removed first; a given `projection` must be of the points that remain.
    """
    kept = remove_close(points)
    rgb, visible = render_appearance(kept, images, intrinsics, lidar_to_cams, projection=projection)
    features = np.concatenate([rgb, visible[:, None].astype(np.float32)], 1)
    # float32 as LCPR's range projection of float32 scans (and nuScenes' .pcd.bin): the same pixels as it.
    return range_image(kept[:, :3].astype(np.float32), spec, features=features).astype(np.float32)
