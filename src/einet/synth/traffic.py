"""Moving road users: vehicles in the traffic lanes and pedestrians on the sidewalks, other ones in every log.

Real revisits are never empty streets. nuScenes annotates 1.4 M objects in its 40 k keyframes (Caesar et al.,
"nuScenes: A multimodal dataset for autonomous driving", CVPR 2020), about 35 per keyframe, cars and
pedestrians the most frequent classes; none of them is in the map, and they differ from drive to drive. Here
each log draws its own vehicles (a car's size, one of the city's car colours) driving their lane at 3-12 m/s
and pedestrians (0.6 x 0.6 x 1.75 m, a clothing colour) walking the sidewalks at 1-1.7 m/s, both wrapping
around the city's extent. LiDAR and cameras see them as boxes; nothing aims them at one descriptor: they stand
where real road users do, in lanes and on sidewalks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .city import Box, City

VEHICLE_SIZE = np.array([4.5, 1.85, 1.5])
PEDESTRIAN_SIZE = np.array([0.6, 0.6, 1.75])


@dataclass
class RoadUsers:
    """Straight-line movers of one log: at time t (s), mover i is at start + ((t * speed + phase) mod span)
    along its axis, with the cross-axis coordinate fixed (its lane or sidewalk line)."""

    axis: np.ndarray  # (M,) 0: moves along y (a north-south street), 1: moves along x
    line: np.ndarray  # (M,) the fixed coordinate (lane or sidewalk)
    low: np.ndarray  # (M,) start of the street's span along the moving axis
    span: np.ndarray  # (M,) length of that span
    phase: np.ndarray  # (M,) metres along the span at t = 0
    velocity: np.ndarray  # (M,) signed metres per second along the axis
    size: np.ndarray  # (M, 3) box extents along x, y, z
    material: np.ndarray  # (M,) material ids

    def boxes_at(self, t: float, away_from: np.ndarray, clearance: float = 8.0) -> list[Box]:
        """The movers at time t as boxes, leaving out those within `clearance` metres of `away_from` (the
        ego vehicle: a real one keeps its distance, and no sensor must start inside a box)."""
        along = self.low + np.mod(self.phase + self.velocity * t, self.span)
        xy = np.where(self.axis[:, None] == 0, np.stack([self.line, along], 1), np.stack([along, self.line], 1))
        far = np.linalg.norm(xy - away_from[:2], axis=1) > clearance
        return [Box(np.array([x, y, s[2] / 2 + 0.05]), s, int(m))
                for (x, y), s, m in zip(xy[far], self.size[far], self.material[far])]


def road_users(city: City, rng: np.random.Generator, vehicles_per_km: float, pedestrians_per_km: float
               ) -> RoadUsers:
    """One log's vehicles (per km of each traffic lane) and pedestrians (per km of each sidewalk)."""
    cfg = city.config
    half = cfg.street_width / 2
    rows = []
    for axis, lines, other in ((0, city.street_x, city.street_y), (1, city.street_y, city.street_x)):
        low, span = other[0] - half, other[-1] - other[0] + 2 * half
        for line in lines:
            for side in (-1, 1):
                # Two traffic lanes each way (1.75 and 5.25 m from the centreline), right-hand traffic.
                for offset in (1.75, 5.25):
                    count = rng.poisson(vehicles_per_km * span / 1000)
                    speed = rng.uniform(3, 12, count) * side
                    rows += [(axis, line + side * offset, low, span, p, v, 0) for p, v in
                             zip(rng.uniform(0, span, count), speed)]
                count = rng.poisson(pedestrians_per_km * span / 1000)
                speed = rng.uniform(1.0, 1.7, count) * rng.choice([-1, 1], count)
                rows += [(axis, line + side * (half + cfg.sidewalk / 2), low, span, p, v, 1) for p, v in
                         zip(rng.uniform(0, span, count), speed)]
    if not rows:
        return RoadUsers(*(np.zeros(0) for _ in range(6)), np.zeros((0, 3)), np.zeros(0, int))
    axis, line, low, span, phase, velocity, walker = (np.array(c) for c in zip(*rows))
    vehicle_size = VEHICLE_SIZE * rng.uniform(0.9, 1.15, (len(rows), 1))
    size = np.where(walker[:, None] == 1, PEDESTRIAN_SIZE * rng.uniform(0.9, 1.1, (len(rows), 1)), vehicle_size)
    size = np.where((axis[:, None] == 0) & (walker[:, None] == 0), size[:, [1, 0, 2]], size)  # length along y
    clothing, paint = rng.choice(city.pedestrian_materials, len(rows)), rng.choice(city.car_materials, len(rows))
    material = np.where(walker == 1, clothing, paint)
    return RoadUsers(axis.astype(int), line, low, span, phase, velocity, size, material.astype(int))
