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


def bilinear(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Sample (H, W, C) at continuous pixel coordinates (pixel centres at +0.5), edges clamped."""
    h, w = image.shape[:2]
    x = np.clip(u - 0.5, 0, w - 1)
    y = np.clip(v - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def render_appearance(points: np.ndarray, images: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                      min_depth: float = 1.0, projection: CameraProjection | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) RGB in 0..1 and (N,) visibility for LiDAR-frame points, from (C, H, W, 3) uint8 images.

    `projection` may pass the points' projection into these cameras (at the images' resolution) when the
    caller has it already.
    """
    projection = projection or project_to_cameras(points, intrinsics, lidar_to_cams)
    uv, depth = projection.uv, projection.depth
    sizes = np.array([img.shape[1::-1] for img in images], dtype=np.float64)[:, None, :]  # (C, 1, [W, H])
    inside = (depth > min_depth) & (uv >= 0).all(-1) & (uv < sizes).all(-1)
    centre = (((uv - sizes / 2) / sizes) ** 2).sum(-1)  # squared distance to the image centre, in image units
    camera = np.argmin(np.where(inside, centre, np.inf), axis=0)
    visible = inside.any(0)
    rgb = np.zeros((len(points), 3))
    for c, img in enumerate(images):  # sample each image once, for the points that chose it
        chosen = np.flatnonzero(visible & (camera == c))
        if len(chosen):
            rgb[chosen] = bilinear(img, uv[c, chosen, 0], uv[c, chosen, 1]) / 255.0
    return rgb, visible


def rendered_range_image(points: np.ndarray, images: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                         spec: RangeImageSpec = LIDAR_RANGE_SPEC, projection: CameraProjection | None = None
                         ) -> np.ndarray:
    """(5, H, W) float32: range, R, G, B, visible (1 seen by a camera, 0 not), all -1 where no point.

    Points within 2 m are removed first; a given `projection` must be of the points that remain.
    """
    kept = remove_close(points)
    rgb, visible = render_appearance(kept, images, intrinsics, lidar_to_cams, projection=projection)
    features = np.concatenate([rgb, visible[:, None].astype(np.float64)], 1)
    return range_image(kept[:, :3].astype(np.float64), spec, features=features).astype(np.float32)
