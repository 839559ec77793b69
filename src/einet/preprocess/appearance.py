"""Camera -> LiDAR: appearance rendering. Each LiDAR point takes the colour of the pixel it projects to.

A point seen by two cameras takes its colour from the one where it lies nearest the image centre (least
lens distortion, most context); points no camera sees are flagged. The rendered range image carries range,
R, G, B and the visibility flag (EINet-rC keeps only the range).
"""

from __future__ import annotations

import numpy as np

from ..geometry import image_of_winners, range_image_winners
from ..geometry.compiled import bilinear_into, camera_nearest_centre, points_of_winners
from ..geometry.projection import LIDAR_RANGE_SPEC, RangeImageSpec
from .cameras import CameraProjection, project_to_cameras
from .lidar import remove_close


def bilinear(image: np.ndarray, u: np.ndarray, v: np.ndarray, base: np.ndarray | int = 0,
             rows: np.ndarray | None = None, out: np.ndarray | None = None, scale: float = 1.0) -> np.ndarray:
    """Sample (..., H, W, C) uint8 images at continuous pixel coordinates (pixel centres at +0.5), edges
    clamped. With a stack of images, `base` gives each sample's image as a flat offset (image index * H * W).
    Returns (N, C) float32 in 0..255 times `scale`; with `out` and `rows`, sample i goes to out[rows[i]].
    """
    h, w, channels = image.shape[-3:]
    flat = np.ascontiguousarray(image).reshape(-1, channels)
    n = len(u)
    base = np.ascontiguousarray(np.broadcast_to(np.asarray(base, dtype=np.int64), (n,)))
    # The compiled loop trusts its indices: check them here.
    if n and (base.min() < 0 or base.max() > len(flat) - h * w):
        raise ValueError(f"bilinear: image offsets must lie in [0, {len(flat) - h * w}], "
                         f"got {base.min()}..{base.max()}")
    if (out is None) != (rows is None):
        raise ValueError("bilinear: give both `rows` and `out`, or neither")
    if out is None:
        out, rows = np.empty((n, channels), np.float32), np.arange(n)
    elif n and (rows.min() < 0 or rows.max() >= len(out) or out.shape[1:] != (channels,) or out.dtype != np.float32):
        raise ValueError(f"bilinear: rows must index a float32 (M, {channels}) output")
    bilinear_into(out, np.asarray(rows, np.int64), flat, w, h, np.asarray(u), np.asarray(v), base, np.float32(scale))
    return out


def render_appearance(points: np.ndarray, images: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                      min_depth: float = 1.0, projection: CameraProjection | None = None,
                      needed: np.ndarray | None = None, out: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) RGB in 0..1 and (N,) visibility for LiDAR-frame points, from (C, H, W, 3) uint8 images.

    `projection` may pass the points' projection into these cameras (at the images' resolution) when the
    caller has it already. `needed`, an (N,) mask, limits the work to those points (the others get colour
    0 and visibility False): a range image keeps one point per pixel, and sampling is the costly part.
    `out`, an (N, 3) float32 array of zeros (a view into a wider one may be), receives the RGB.
    """
    n_cams, h, w = images.shape[:3]
    if n_cams > 8:
        raise ValueError(f"render_appearance: {n_cams} cameras; the camera index is packed into 3 bits (at most 8)")
    if projection is None:
        projection = project_to_cameras(points, intrinsics, lidar_to_cams, (w, h), min_depth)
    p = projection
    # The camera nearest the image centre (near-ties to the lower camera), every point in one pass.
    needed = np.ones(len(points), bool) if needed is None else np.ascontiguousarray(needed, dtype=bool)
    pair = camera_nearest_centre(p.camera, p.point, p.u, p.v, p.depth, needed, len(points), w, h,
                                 np.float32(min_depth))
    visible = pair >= 0
    chosen = pair[visible]
    rgb = np.zeros((len(points), 3), np.float32) if out is None else out
    bilinear(images, p.u[chosen], p.v[chosen], p.camera[chosen] * (h * w), rows=p.point[chosen], out=rgb, scale=1 / 255)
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
    features = np.zeros((len(kept), 4), np.float32)  # R, G, B, visible, written in place (no concatenation)
    _, visible = render_appearance(kept, images, intrinsics, lidar_to_cams, projection=projection,
                                   needed=points_of_winners(winner, len(kept)), out=features[:, :3])
    features[:, 3] = visible
    return image_of_winners(winner, ranges, spec, features).astype(np.float32, copy=False)
