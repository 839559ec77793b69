"""What the sensors measure at a hit: camera colour (albedo, pattern, light, haze) and LiDAR intensity.

Both read the same materials, so a LiDAR point projected into an image lands on a pixel of the colour
of the surface it hit (a test checks this).
"""

from __future__ import annotations

import numpy as np

from .city import City
from .drive import Lighting
from .materials import season_tint
from .mesh import Hits

_ROAD, _SIDEWALK, _MARKING = np.array([0.22, 0.22, 0.24]), np.array([0.55, 0.54, 0.5]), np.array([0.9, 0.9, 0.85])


def albedo(city: City, hits: Hits, day_of_year: float) -> np.ndarray:
    """(N, 3) surface colour at each hit, before lighting."""
    mats = city.materials.arrays()
    m = np.where(hits.hit, hits.material, 0)
    out = mats["albedo"][m].copy()
    p, n = hits.points, hits.normal
    # Facades: windows on a floor grid, optional banding. u runs along the wall.
    wall = (np.abs(n[:, 2]) < 0.5) & (mats["spacing"][m] > 0)
    u = np.where(np.abs(n[:, 0]) > np.abs(n[:, 1]), p[:, 1], p[:, 0])
    spacing = np.where(wall, mats["spacing"][m], 1.0)
    floor = mats["floor"][m]
    fu, fz = np.mod(u / spacing, 1.0), np.mod(p[:, 2] / floor, 1.0)
    window = wall & (fu > 0.25) & (fu < 0.75) & (fz > 0.3) & (fz < 0.75) & (p[:, 2] > 1.2)
    out[window] = mats["window"][m][window]
    band = (mats["stripe"][m] > 0) & (fz < 0.12) & (np.abs(n[:, 2]) < 0.5)
    out[band] *= 1 - mats["stripe"][m][band, None]
    # Trees follow the season.
    tree = mats["is_tree"][m]
    out[tree] = np.clip(out[tree] * season_tint(day_of_year), 0, 1)
    # Ground: asphalt on streets with dashed centre lines, pale sidewalks elsewhere.
    ground = hits.hit & (m == 0)
    if ground.any():
        g = p[ground]
        road = city.is_road(g[:, 0], g[:, 1])
        colour = np.where(road[:, None], _ROAD, _SIDEWALK)
        dx = np.abs(g[:, 0][:, None] - city.street_x).min(-1)
        dy = np.abs(g[:, 1][:, None] - city.street_y).min(-1)
        dash_x = (dx < 0.12) & (np.mod(g[:, 1], 6.0) < 3.0)
        dash_y = (dy < 0.12) & (np.mod(g[:, 0], 6.0) < 3.0)
        colour[road & (dash_x ^ dash_y)] = _MARKING
        out[ground] = colour
    return out


def camera_colour(city: City, hits: Hits, lighting: Lighting, day_of_year: float) -> np.ndarray:
    """(N, 3) noise-free colour in 0..1 seen along each ray: lit albedo blended with haze, sky where nothing."""
    base = albedo(city, hits, day_of_year)
    sun = np.asarray(lighting.sun_dir)
    diffuse = np.clip(hits.normal @ sun, 0, None)
    lit = base * (lighting.ambient + (1 - lighting.ambient) * diffuse)[:, None]
    fog = 1 - np.exp(-np.where(hits.hit, hits.distance, 1e9) / lighting.haze_distance)
    sky = np.asarray(lighting.haze_color) * 1.1
    colour = lit * (1 - fog[:, None]) + sky * fog[:, None]
    return np.clip(colour * lighting.exposure * np.asarray(lighting.cast), 0, 1)


def lidar_intensity(city: City, hits: Hits, directions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Reflectivity by material and incidence angle, 0..255 like nuScenes intensities."""
    refl = city.materials.arrays()["intensity"][np.where(hits.hit, hits.material, 0)]
    ground = hits.material == 0
    if ground.any():
        g = hits.points[ground]
        refl = refl.copy()
        refl[ground] = np.where(city.is_road(g[:, 0], g[:, 1]), 0.08, 0.25)
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    cos = np.abs(np.einsum("ij,ij->i", hits.normal, d))
    value = 255 * refl * (0.4 + 0.6 * cos) + rng.normal(0, 2.0, len(refl))
    return np.clip(value, 0, 255)
