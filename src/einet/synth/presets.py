"""Sizes of the synthetic world: `tiny` for tests, `small` for the demo, `medium` (and `medium-singapore` for
zero-shot generalisation) for the learning study, `trainval` for scale tests."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..nuscenes.schema import LOCATIONS
from .city import CityConfig
from .conditions import NUSCENES_SHARES


@dataclass(frozen=True)
class WorldPreset:
    name: str
    locations: tuple[str, ...]
    logs_per_location: tuple[int, ...]  # one entry per location
    scenes_per_location: tuple[int, ...]  # spread as evenly as possible over the location's logs
    city: CityConfig
    image_width: int = 320
    image_height: int = 180  # 1600 x 900 aspect
    span_days: int = 240  # logs are spread over this many days per location
    scene_seconds: float = 20.0
    scene_gap_seconds: float = 10.0
    keyframe_hz: float = 2.0
    version: str = "v1.0-trainval"
    # Moving road users per km of each traffic lane and of each sidewalk (traffic.py); 0: empty streets.
    vehicles_per_km: float = 0.0
    pedestrians_per_km: float = 0.0
    # Shares of logs driven at night and in rain (conditions.py); nuScenes' by default.
    night_share: float = NUSCENES_SHARES["night"]
    rain_share: float = NUSCENES_SHARES["rain"]

    def scenes_of_log(self, location_index: int, log_index: int) -> int:
        n, logs = self.scenes_per_location[location_index], self.logs_per_location[location_index]
        return n // logs + (1 if log_index < n % logs else 0)

    @property
    def keyframes_per_scene(self) -> int:
        return int(round(self.scene_seconds * self.keyframe_hz))


PRESETS: dict[str, WorldPreset] = {
    "tiny": WorldPreset("tiny", ("boston-seaport",), (6,), (12,),
                        CityConfig(blocks_x=3, blocks_y=3, districts=("repeat", "mixed", "uniform")),
                        image_width=192, image_height=108),
    "small": WorldPreset("small", LOCATIONS, (12, 12, 12, 12), (24, 24, 24, 24),
                         CityConfig(blocks_x=3, blocks_y=3, districts=("repeat", "mixed", "uniform")),
                         image_width=192, image_height=108),
    # The learning study's world: boston-seaport alone with nuScenes' revisit structure (v1.0-trainval has
    # 468 boston-seaport scenes in 37 logs over about 240 days; here 96 scenes in 48 logs), and traffic.
    "medium": WorldPreset("medium", ("boston-seaport",), (48,), (96,),
                          CityConfig(blocks_x=3, blocks_y=3, districts=("repeat", "mixed", "uniform")),
                          image_width=192, image_height=108, vehicles_per_km=8.0, pedestrians_per_km=15.0),
    # Table III's zero-shot locations beside `medium`: the three Singapore locations at medium's density, traffic
    # and image size, their scenes in nuScenes' proportions scaled as medium scales boston-seaport's (170, 110 and
    # 102 of v1.0-trainval's scenes, x0.2, two scenes per log). Each location is the same city as in every other
    # world (plan.location_stream), and boston-seaport's own world stays byte for byte what it was.
    "medium-singapore": WorldPreset("medium-singapore", LOCATIONS[1:], (17, 12, 11), (34, 24, 22),
                                    CityConfig(blocks_x=3, blocks_y=3, districts=("repeat", "mixed", "uniform")),
                                    image_width=192, image_height=108, vehicles_per_km=8.0, pedestrians_per_km=15.0),
    # nuScenes v1.0-trainval proportions: 850 scenes in 68 logs, about 34k keyframes (metadata only).
    "trainval": WorldPreset("trainval", LOCATIONS, (37, 14, 9, 8), (468, 170, 110, 102),
                            CityConfig(blocks_x=8, blocks_y=8)),
}


def get_preset(name: str, **overrides) -> WorldPreset:
    if name not in PRESETS:
        raise ValueError(f"unknown world preset {name!r}; choose one of {sorted(PRESETS)}")
    preset = PRESETS[name]
    return replace(preset, **overrides) if overrides else preset
