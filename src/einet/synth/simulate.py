"""Sensor simulation for one keyframe: the LiDAR sweep and the six camera images."""

from __future__ import annotations

import numpy as np

from .city import City
from .drive import Lighting
from .mesh import Hits, RayScene
from .rig import LidarModel
from .shading import camera_colour, lidar_intensity


def lidar_directions(model: LidarModel) -> tuple[np.ndarray, np.ndarray]:
    """Unit ray directions (R*P, 3) in the LiDAR frame and the ring index of each, ring 0 lowest."""
    elev = model.ring_elevations()
    az = np.linspace(0, 2 * np.pi, model.points_per_ring, endpoint=False)
    e, a = np.meshgrid(elev, az, indexing="ij")
    dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    rings = np.repeat(np.arange(model.rings), model.points_per_ring)
    return dirs, rings


def simulate_lidar(scene: RayScene, city: City, lidar_to_global: np.ndarray, model: LidarModel,
                   rng: np.random.Generator, movers: RayScene | None = None) -> np.ndarray:
    """(N, 5) float32 x, y, z, intensity, ring in the LiDAR frame, as a nuScenes `.pcd.bin` holds; `movers`:
    the keyframe's road users."""
    dirs, rings = lidar_directions(model)
    world_dirs = dirs @ lidar_to_global[:3, :3].T
    hits = scene.cast(lidar_to_global[:3, 3], world_dirs, model.max_range, also=movers)
    keep = hits.hit & (rng.random(len(dirs)) >= model.dropout)
    rng_m = hits.distance[keep] + rng.normal(0, model.range_noise, int(keep.sum()))
    xyz = dirs[keep] * rng_m[:, None]
    kept = Hits(hits.distance[keep], hits.material[keep], hits.normal[keep], hits.points[keep])
    intensity = lidar_intensity(city, kept, world_dirs[keep], rng)
    return np.column_stack([xyz, intensity, rings[keep]]).astype(np.float32)


def camera_rays(intrinsics: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H*W, 3) rays through pixel centres in the camera frame (x right, y down, z forward)."""
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    pix = np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3)
    return pix @ np.linalg.inv(intrinsics).T


def render_cameras(scene: RayScene, city: City, cameras: list[tuple[np.ndarray, np.ndarray]], size: tuple[int, int],
                   lighting: Lighting, day_of_year: float, rng: np.random.Generator | None,
                   movers: RayScene | None = None) -> list[np.ndarray]:
    """One (H, W, 3) uint8 image per camera (camera-to-global pose, intrinsics) of `size` (width, height), all
    cast in one Embree call; noise-free when rng is None; `movers`: the keyframe's road users."""
    (width, height), origins, dirs = size, [], []
    for pose, k in cameras:
        rays = camera_rays(k, width, height)
        dirs.append(rays @ pose[:3, :3].T)
        origins.append(np.broadcast_to(pose[:3, 3], rays.shape))
    hits = scene.cast(np.concatenate(origins), np.concatenate(dirs), also=movers)
    colour = camera_colour(city, hits, lighting, day_of_year)
    if rng is not None:
        colour = colour + rng.normal(0, lighting.noise, colour.shape)
    images = np.clip(colour * 255 + 0.5, 0, 255).astype(np.uint8).reshape(len(cameras), height, width, 3)
    return list(images)


def expected_colours(scene: RayScene, city: City, cam_to_global: np.ndarray, points_global: np.ndarray,
                     lighting: Lighting, day_of_year: float) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free colour a camera sees towards each point, and whether that point is the visible surface.

    Used by the consistency check between LiDAR and cameras: a ray from the camera centre to the point
    must first hit (within 10 cm) the point itself, or the point is occluded for that camera.
    """
    origin = cam_to_global[:3, 3]
    d = points_global - origin
    dist = np.linalg.norm(d, axis=1)
    hits = scene.cast(origin, d)
    visible = np.abs(hits.distance - dist) < 0.1
    return camera_colour(city, hits, lighting, day_of_year), visible
