"""A procedural city per location: street grid, blocks, buildings, poles, trees and parking spots.

The layout is pure data (boxes and spheres with material ids); `mesh.py` turns it into triangles.
Districts make each modality ambiguous somewhere:
- `repeat`: every block has the same building geometry (and no poles or trees), but facades differ ->
  LiDAR alone is ambiguous;
- `uniform`: one facade material for every building, geometry random -> camera alone is ambiguous;
- `mixed`: random geometry and random facades.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .materials import Material, MaterialBank

MAP_MARGIN = 100.0


@dataclass(frozen=True)
class CityConfig:
    blocks_x: int = 4
    blocks_y: int = 4
    block_size: float = 80.0  # centre-to-centre spacing of streets, metres
    street_width: float = 18.0  # kerb to kerb: two 3.5 m lanes each way plus a parking lane
    sidewalk: float = 3.0
    # Fraction of block columns given to each district type, from west to east.
    districts: tuple[str, ...] = ("repeat", "mixed", "uniform", "uniform")


@dataclass
class Box:
    center: np.ndarray  # (3,) centre of the box, metres
    size: np.ndarray  # (3,) full extents
    material: int


@dataclass
class Sphere:
    center: np.ndarray
    radius: float
    material: int


@dataclass
class City:
    config: CityConfig
    street_x: np.ndarray  # x of north-south street centrelines
    street_y: np.ndarray  # y of east-west street centrelines
    buildings: list[Box] = field(default_factory=list)
    poles: list[Box] = field(default_factory=list)
    trunks: list[Box] = field(default_factory=list)
    crowns: list[Sphere] = field(default_factory=list)
    parking: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # x, y, heading of each spot
    materials: MaterialBank = field(default_factory=MaterialBank)
    district_of_block: dict = field(default_factory=dict)
    car_materials: list[int] = field(default_factory=list)
    pedestrian_materials: list[int] = field(default_factory=list)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        m = self.config.street_width
        return (self.street_x[0] - m, self.street_x[-1] + m, self.street_y[0] - m, self.street_y[-1] + m)

    def district_at(self, x: float, y: float) -> str:
        """District of the block whose area (sidewalks included) contains the point."""
        size = self.config.block_size
        i = int(np.clip((x - self.street_x[0]) // size, 0, self.config.blocks_x - 1))
        j = int(np.clip((y - self.street_y[0]) // size, 0, self.config.blocks_y - 1))
        return self.district_of_block[(i, j)]

    def is_road(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        half = self.config.street_width / 2
        on_x = np.abs(x[..., None] - self.street_x).min(-1) < half
        on_y = np.abs(y[..., None] - self.street_y).min(-1) < half
        return on_x | on_y


def build_city(config: CityConfig, rng: np.random.Generator) -> City:
    """Lay out the whole city deterministically from `rng`."""
    bx, by = config.blocks_x, config.blocks_y
    # The city starts MAP_MARGIN metres from the map origin so that every coordinate is positive, as the
    # devkit's map masks assume (pixel row 0 is the northern edge, column 0 is x = 0).
    street_x = MAP_MARGIN + np.arange(bx + 1) * config.block_size
    street_y = MAP_MARGIN + np.arange(by + 1) * config.block_size
    city = City(config, street_x, street_y)
    bank = city.materials
    uniform_facade = bank.add(Material.facade(rng, uniform=True))
    repeat_template = _block_template(config, rng)
    for i in range(bx):
        district = config.districts[min(i * len(config.districts) // bx, len(config.districts) - 1)]
        for j in range(by):
            city.district_of_block[(i, j)] = district
            x0 = street_x[i] + config.street_width / 2 + config.sidewalk
            y0 = street_y[j] + config.street_width / 2 + config.sidewalk
            inner = config.block_size - config.street_width - 2 * config.sidewalk
            lots = repeat_template if district == "repeat" else _block_template(config, rng)
            for lot in lots:
                if district == "uniform":
                    material = uniform_facade
                else:
                    material = bank.add(Material.facade(rng))
                cx, cy, sx, sy, h = lot
                city.buildings.append(Box(np.array([x0 + cx * inner, y0 + cy * inner, h / 2]),
                                          np.array([sx * inner, sy * inner, h]), material))
    _street_furniture(city, rng)
    return city


def _block_template(config: CityConfig, rng: np.random.Generator) -> list[tuple]:
    """Buildings of one block as (cx, cy, sx, sy, height), in fractions of the inner block size.

    Lots of random width line the four sides with random depth, setback and height; some lots stay empty.
    """
    inner = config.block_size - config.street_width - 2 * config.sidewalk
    lots = []
    for side in range(4):
        pos = 0.0
        while pos < inner - 6:
            width = min(rng.uniform(8, 26), inner - pos)
            if rng.random() < 0.82:
                depth = rng.uniform(8, min(22, inner / 2 - 1))
                setback = rng.uniform(0, 4) if rng.random() < 0.5 else 0.0
                height = rng.choice([rng.uniform(5, 12), rng.uniform(12, 30), rng.uniform(30, 55)], p=[0.4, 0.45, 0.15])
                a, b = (pos + width / 2) / inner, (setback + depth / 2) / inner
                w, d = (width - 1.0) / inner, depth / inner
                # side 0: south edge, 1: east, 2: north, 3: west (footprints rotate with the side)
                cx, cy, sx, sy = [(a, b, w, d), (1 - b, a, d, w), (1 - a, 1 - b, w, d), (b, 1 - a, d, w)][side]
                lots.append((cx, cy, sx, sy, height))
            pos += width
    return lots


def _street_furniture(city: City, rng: np.random.Generator) -> None:
    """Poles and trees on the sidewalks, parking spots along the kerbs."""
    cfg, bank = city.config, city.materials
    pole_mat = bank.add(Material.plain((0.45, 0.45, 0.48), intensity=0.7, kind="pole"))
    trunk_mat = bank.add(Material.plain((0.35, 0.25, 0.15), intensity=0.4, kind="trunk"))
    crown_mats = [bank.add(Material.plain((0.2, 0.45, 0.15), intensity=0.35, kind="tree")) for _ in range(3)]
    city.car_materials = [bank.add(Material.plain(c, intensity=0.6, kind="car")) for c in
                          ((0.8, 0.1, 0.1), (0.1, 0.1, 0.12), (0.9, 0.9, 0.92), (0.2, 0.3, 0.7), (0.5, 0.5, 0.5))]
    half = cfg.street_width / 2
    spots = []
    for axis, lines, other in ((0, city.street_x, city.street_y), (1, city.street_y, city.street_x)):
        for line in lines:
            for side in (-1, 1):
                t = other[0] + rng.uniform(0, 10)
                while t < other[-1]:
                    near_crossing = np.abs(t - other).min() < half + 4
                    if not near_crossing:
                        kerb = line + side * (half + 0.8)
                        xy = (kerb, t) if axis == 0 else (t, kerb)
                        # Repeating districts keep their geometry identical block to block: no poles or trees.
                        kind = rng.random() if city.district_at(*xy) != "repeat" else 1.0
                        if kind < 0.35:
                            city.poles.append(Box(np.array([*xy, 3.5]), np.array([0.3, 0.3, 7.0]), pole_mat))
                        elif kind < 0.7:
                            h = rng.uniform(2.5, 4.5)
                            city.trunks.append(Box(np.array([*xy, h / 2]), np.array([0.4, 0.4, h]), trunk_mat))
                            r = rng.uniform(1.8, 3.2)
                            city.crowns.append(Sphere(np.array([*xy, h + r * 0.7]), r, int(rng.choice(crown_mats))))
                        lane = line + side * (half - 1.2)
                        heading = 0.5 * np.pi if axis == 0 else 0.0
                        spots.append(((lane, t) if axis == 0 else (t, lane)) + (heading,))
                    t += rng.uniform(9, 22)
    city.parking = np.array(spots, dtype=float).reshape(-1, 3)
    # Clothing for the road users of traffic.py; added last and without drawing, so no other id or draw moves.
    city.pedestrian_materials = [bank.add(Material.plain(c, intensity=0.3, kind="pedestrian")) for c in
                                 ((0.15, 0.15, 0.2), (0.6, 0.15, 0.1), (0.25, 0.35, 0.6), (0.75, 0.7, 0.6))]
