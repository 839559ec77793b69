"""Camera -> LiDAR: appearance rendering. Each LiDAR point takes the colour of the pixel it projects to.

A point seen by two cameras takes its colour from the one where it lies nearest the image centre (least
lens distortion, most context; exact ties go to the lower camera); points no camera sees are flagged. The
rendered range image carries range, R, G, B and the visibility flag (EINet-rC keeps only the range).
"""

from __future__ import annotations

import numpy as np

from ..geometry import LIDAR_RANGE_SPEC, RangeImageSpec, image_of_winners, nearest_per_pixel, range_image_winners
from .cameras import CameraProjection, project_to_cameras
from .lidar import remove_close


def bilinear(images: np.ndarray, camera: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sample (C, H, W, 3) uint8 images: sample i in image camera[i] at continuous pixel coordinates
    (u[i], v[i]) (pixel centres at +0.5), edges clamped. Returns (N, 3) float32 in 0..255."""
    n_images, h, w, channels = images.shape
    if len(camera) and (camera.min() < 0 or camera.max() >= n_images):
        raise ValueError(f"bilinear: image indices must lie in [0, {n_images}), got {camera.min()}..{camera.max()}")
    x = np.clip(np.asarray(u, np.float32) - 0.5, 0, w - 1)
    y = np.clip(np.asarray(v, np.float32) - 0.5, 0, h - 1)
    # The corner stays one pixel inside the far edges so that its neighbours exist; at the edge the weight
    # goes to 1 instead (the same value as clamping the neighbour).
    x0 = np.minimum(x.astype(np.int64), max(w - 2, 0))
    y0 = np.minimum(y.astype(np.int64), max(h - 2, 0))
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    flat = images.reshape(-1, channels)
    top = (camera * h + y0) * w + x0
    dx, dy = (1 if w > 1 else 0), (w if h > 1 else 0)
    a, b, c, d = (flat[top + k].astype(np.float32) for k in (0, dx, dy, dy + dx))
    upper = a + (b - a) * fx
    return upper + (c + (d - c) * fx - upper) * fy


def render_appearance(points: np.ndarray, images: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                      min_depth: float = 1.0, projection: CameraProjection | None = None,
                      needed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) RGB in 0..1 and (N,) visibility for LiDAR-frame points, from (C, H, W, 3) uint8 images.

    `projection` may pass the points' projection into these cameras (at the images' resolution) when the
    caller has it already. `needed`, an (N,) mask, limits the work to those points (the others get colour
    0 and visibility False): a range image keeps one point per pixel, and sampling is the costly part.
    """
    h, w = images.shape[1:3]
    if projection is None:
        projection = project_to_cameras(points, intrinsics, lidar_to_cams, (w, h), min_depth)
    p = projection
    candidate = p.depth > min_depth
    if needed is not None:
        candidate &= np.asarray(needed, bool)[p.point]
    pairs = np.flatnonzero(candidate)  # camera-major, so a tie goes to the lower camera
    off_centre = (p.u[pairs] / w - 0.5) ** 2 + (p.v[pairs] / h - 0.5) ** 2
    best = nearest_per_pixel(p.point[pairs], off_centre, len(points))  # the points are the "pixels"
    visible = best >= 0
    chosen = pairs[best[visible]]
    rgb = np.zeros((len(points), 3), np.float32)
    rgb[visible] = bilinear(images, p.camera[chosen], p.u[chosen], p.v[chosen]) / 255
    return rgb, visible


def rendered_range_image(points: np.ndarray, images: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                         spec: RangeImageSpec = LIDAR_RANGE_SPEC, projection: CameraProjection | None = None
                         ) -> np.ndarray:
    """(5, H, W) float32: range, R, G, B, visible (1 seen by a camera, 0 not), all -1 where no point.

    Points within 2 m are removed first; a given `projection` must be of the points that remain.
    """
    kept = remove_close(points)
    # The pixel winners first, then colours for those alone (about 2 in 3 points in a nuScenes-sized scan).
    # float32 as LCPR's range projection of float32 scans (and nuScenes' .pcd.bin): the same pixels as it.
    winner, ranges = range_image_winners(kept[:, :3].astype(np.float32), spec)
    needed = np.zeros(len(kept), bool)
    needed[winner[winner >= 0]] = True
    rgb, visible = render_appearance(kept, images, intrinsics, lidar_to_cams, projection=projection, needed=needed)
    features = np.concatenate([rgb, visible[:, None].astype(np.float32)], axis=1)
    return image_of_winners(winner, ranges, spec, features).astype(np.float32, copy=False)
