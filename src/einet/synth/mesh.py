"""Triangle meshes of a city (plus one log's parked cars) and ray casting with Embree.

Geometry is built with trimesh and cast with embreex (Intel Embree), a few million rays per second
per core. Each triangle keeps a material id and an outward normal for shading and LiDAR intensity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

from .city import Box, City

_CAR_SIZE = np.array([4.5, 1.85, 1.5])


def parked_cars(city: City, rng: np.random.Generator, occupancy: float = 0.5) -> list[Box]:
    """One log's parked cars: a random subset of the parking spots, random colours (cars move between logs)."""
    cars = []
    for x, y, heading in city.parking[rng.random(len(city.parking)) < occupancy]:
        size = _CAR_SIZE[[0, 1, 2]] if heading == 0.0 else _CAR_SIZE[[1, 0, 2]]
        scaled = size * rng.uniform(0.9, 1.1)
        cars.append(Box(np.array([x, y, 0.2 + size[2] / 2]), scaled, int(rng.choice(city.car_materials))))
    return cars


@dataclass
class Hits:
    distance: np.ndarray  # (N,) metres along the unit ray, inf where nothing was hit
    material: np.ndarray  # (N,) material id, -1 where nothing was hit
    normal: np.ndarray  # (N, 3) outward unit normal of the hit triangle
    points: np.ndarray  # (N, 3) hit points (origin where nothing was hit)

    @property
    def hit(self) -> np.ndarray:
        return np.isfinite(self.distance)


class RayScene:
    """Boxes, spheres and optionally the ground plane as one Embree scene: the static city with a log's parked
    cars (`RayScene.of_city`), or the road users of one keyframe (`RayScene(boxes)`)."""

    def __init__(self, boxes: list[Box], spheres: list = (), ground: tuple | None = None):
        tris, mats = [np.zeros((0, 3, 3))], [np.zeros(0, dtype=int)]
        for box in boxes:
            m = trimesh.creation.box(extents=box.size, transform=trimesh.transformations.translation_matrix(box.center))
            tris.append(m.triangles)
            mats.append(np.full(len(m.faces), box.material))
        ball = trimesh.creation.icosphere(subdivisions=1)
        for s in spheres:
            tris.append(ball.triangles * s.radius + s.center)
            mats.append(np.full(len(ball.faces), s.material))
        if ground is not None:
            x0, x1, y0, y1 = ground
            pad = 200.0
            tris.append(np.array([[[x0 - pad, y0 - pad, 0], [x1 + pad, y0 - pad, 0], [x1 + pad, y1 + pad, 0]],
                                  [[x0 - pad, y0 - pad, 0], [x1 + pad, y1 + pad, 0], [x0 - pad, y1 + pad, 0]]]))
            mats.append(np.zeros(2, dtype=int))
        self.triangles = np.concatenate(tris).astype(np.float32)
        self.material = np.concatenate(mats).astype(np.int32)
        n = np.cross(self.triangles[:, 1] - self.triangles[:, 0], self.triangles[:, 2] - self.triangles[:, 0])
        self.normal = n / np.linalg.norm(n, axis=1, keepdims=True)
        self._scene = rtcs.EmbreeScene()
        self._mesh = TriangleMesh(self._scene, self.triangles) if len(self.triangles) else None  # keep a reference

    @classmethod
    def of_city(cls, city: City, cars: list[Box]) -> RayScene:
        """The static city and a log's parked cars."""
        return cls([*city.buildings, *city.poles, *city.trunks, *cars], city.crowns, city.extent)

    def cast(self, origins: np.ndarray, directions: np.ndarray, max_distance: float = np.inf,
             also: RayScene | None = None) -> Hits:
        """First hit of each ray (directions need not be unit length; distances are in metres), in this scene
        or, where nearer, in `also` (a keyframe's road users)."""
        directions = directions / np.linalg.norm(directions, axis=-1, keepdims=True)
        origins = np.broadcast_to(origins, directions.shape)
        prim, dist = self._first_hits(origins, directions)
        normals, materials = self.normal, self.material
        if also is not None and also._mesh is not None:  # its triangles numbered after this scene's
            other, other_dist = also._first_hits(origins, directions)
            nearer = other_dist < dist
            prim = np.where(nearer, other + len(self.triangles), prim)
            dist = np.where(nearer, other_dist, dist)
            normals, materials = np.concatenate([normals, also.normal]), np.concatenate([materials, also.material])
        dist[dist > max_distance] = np.inf
        hit = np.isfinite(dist)
        safe = np.where(hit, prim, 0)
        normal = normals[safe]
        # Face the normal towards the ray origin (the ground is hit from above, walls from outside).
        flip = np.einsum("ij,ij->i", normal, directions) > 0
        normal = np.where(flip[:, None], -normal, normal)
        points = origins + directions * np.where(hit, dist, 0.0)[:, None]
        return Hits(dist, np.where(hit, materials[safe], -1), normal, points)

    def _first_hits(self, origins, directions) -> tuple[np.ndarray, np.ndarray]:
        """Triangle id (-1: none) and distance (inf: none) of each ray's first hit."""
        res = self._scene.run(np.ascontiguousarray(origins, np.float32), np.ascontiguousarray(directions, np.float32),
                              output=1)
        prim = res["primID"]
        return prim, np.where(prim >= 0, res["tfar"].astype(np.float64), np.inf)
