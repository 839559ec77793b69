"""Rendering of one log's sensor files (a unit of work for a worker process)."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from ..io import write_bytes
from ..nuscenes.schema import CAMERAS, LIDAR
from .camera_model import wet_lens
from .city import MAP_MARGIN
from .lights import night_lights, street_lamps
from .mesh import RayScene, parked_cars
from .plan import LogPlan, rng_for
from .presets import WorldPreset
from .records import log_keyframes, sensor_to_global
from .rig import LidarModel, Rig
from .simulate import Moment, render_cameras, simulate_lidar
from .traffic import RoadUsers, road_users

JPEG_QUALITY = 92


def log_scene(city, seed: int, log: LogPlan) -> RayScene:
    """The city plus this log's parked cars, which differ from log to log."""
    return RayScene.of_city(city, parked_cars(city, rng_for(seed, 4, log.stream, log.log_index)))


def log_road_users(preset: WorldPreset, city, seed: int, log: LogPlan) -> RoadUsers | None:
    """This log's moving vehicles and pedestrians (None where the preset has no traffic)."""
    if not (preset.vehicles_per_km or preset.pedestrians_per_km):
        return None
    return road_users(city, rng_for(seed, 6, log.stream, log.log_index), preset.vehicles_per_km,
                      preset.pedestrians_per_km)


def render_log(preset: WorldPreset, seed: int, city, log: LogPlan, dataroot, on_frame=None) -> int:
    """Write the .pcd.bin and six .jpg files of every keyframe of a log; returns the number of rays cast."""
    scene = log_scene(city, seed, log)
    users = log_road_users(preset, city, seed, log)
    rig, lidar = Rig(preset.image_width, preset.image_height), LidarModel()
    intrinsics = [rig.camera_intrinsics(ch) for ch in CAMERAS]
    lighting = log.lighting
    lamps = street_lamps(city) if lighting.lamps else None
    rays = 0
    for n, kf in enumerate(log_keyframes(log)):
        rng = rng_for(seed, 5, log.stream, log.log_index, n)
        lidar_pose = sensor_to_global(kf, LIDAR)
        movers, boxes = None, []  # where they are at the LiDAR's time (the cameras' lie within ~25 ms of it)
        if users is not None:
            boxes = users.boxes_at((kf.timestamps[LIDAR] - log.start_us) / 1e6, lidar_pose[:3, 3])
            movers = RayScene(boxes)
        points = simulate_lidar(scene, city, lidar_pose, lidar, rng, movers, wet=bool(lighting.wet))
        write_bytes(dataroot / kf.filenames[LIDAR], points.astype("<f4").tobytes())
        cameras = list(zip([sensor_to_global(kf, ch) for ch in CAMERAS], intrinsics))
        lights = night_lights(lamps, kf.ego_to_global[LIDAR], boxes) if lamps is not None else None
        images = render_cameras(scene, city, cameras, (preset.image_width, preset.image_height), lighting,
                                log.day_of_year, rng, Moment(movers, lights))
        if lighting.wet:
            images = [wet_lens(img, rng_for(seed, 8, log.stream, log.log_index, kf.scene_index, c))
                      if c in wet_cameras(seed, log, kf.scene_index) else img for c, img in enumerate(images)]
        for ch, img in zip(CAMERAS, images):
            buf = io.BytesIO()
            Image.fromarray(img).save(buf, format="JPEG", quality=JPEG_QUALITY)
            write_bytes(dataroot / kf.filenames[ch], buf.getvalue())
        rays += lidar.rings * lidar.points_per_ring + len(CAMERAS) * preset.image_width * preset.image_height
        if on_frame is not None:
            on_frame()
    return rays


def wet_cameras(seed: int, log: LogPlan, scene_index: int) -> set[int]:
    """The cameras (indices into CAMERAS) with water on their lens in a rain scene: one to three, drawn per
    scene (drops stay put for a scene's 20 s)."""
    rng = rng_for(seed, 8, log.stream, log.log_index, scene_index)
    return set(rng.choice(len(CAMERAS), int(rng.integers(1, 4)), replace=False).tolist())


def road_mask(city, resolution: float = 0.1) -> np.ndarray:
    """Semantic-prior map (255 on streets) at nuScenes' 0.1 m/pixel, as the devkit's MapMask reads it:
    column 0 is x = 0, the last row is y = 0 (north up)."""
    _, x1, _, y1 = city.extent
    width, height = int(np.ceil((x1 + MAP_MARGIN) / resolution)), int(np.ceil((y1 + MAP_MARGIN) / resolution))
    xs = (np.arange(width) + 0.5) * resolution
    ys = (height - np.arange(height) - 0.5) * resolution
    half = city.config.street_width / 2
    on_x = np.abs(xs[:, None] - city.street_x).min(1) < half
    on_y = np.abs(ys[:, None] - city.street_y).min(1) < half
    return np.where(on_y[:, None] | on_x[None, :], 255, 0).astype(np.uint8)
