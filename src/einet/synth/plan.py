"""The plan of a synthetic dataset: which logs drive where, when, under which light; every keyframe's time.

Planning is cheap and fully determined by (preset, seed), so a worker process that renders one log can
re-plan the world itself instead of receiving large arrays.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone

import numpy as np

from ..nuscenes.schema import LOCATIONS
from .city import City, build_city
from .conditions import assign_conditions, night_hour
from .drive import Lighting, Trajectory, plan_drive
from .presets import WorldPreset

# First day of recording and UTC offset (hours) per location; Singapore drives on the left.
_LOCATION_CLOCK = {
    "boston-seaport": (datetime(2018, 5, 21), -4, "n008"),
    "singapore-onenorth": (datetime(2018, 6, 4), 8, "n015"),
    "singapore-queenstown": (datetime(2018, 6, 11), 8, "n015"),
    "singapore-hollandvillage": (datetime(2018, 7, 2), 8, "n015"),
}


def make_token(seed: int, *parts) -> str:
    """A deterministic 32-hex-digit token, shaped like nuScenes tokens."""
    return hashlib.blake2b((f"{seed}/" + "/".join(map(str, parts))).encode(), digest_size=16).hexdigest()


def location_stream(location: str) -> int:
    """The number that keys a location's random draws and tokens: its place in nuScenes' location list, not in
    the preset's, so that a location is the same city in every world that holds it (a world of the three
    Singapore locations never redraws boston-seaport's streets as one of them)."""
    return LOCATIONS.index(location)


def rng_for(seed: int, *parts: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, *parts]))


@dataclass
class ScenePlan:
    token: str
    name: str
    keyframe_offsets: np.ndarray  # seconds since the log's start
    sample_tokens: list[str]


@dataclass
class LogPlan:
    token: str
    logfile: str
    location: str
    location_index: int  # in the preset's locations
    log_index: int
    date: str  # local date, as log.date_captured
    start_us: int  # UTC microseconds at the log's start
    day_of_year: float
    lighting: Lighting
    trajectory: Trajectory
    scenes: list[ScenePlan]

    @property
    def stream(self) -> int:
        return location_stream(self.location)

    def timestamp_us(self, offset_s) -> np.ndarray:
        return self.start_us + np.round(np.asarray(offset_s) * 1e6).astype(np.int64)


def log_days(n_logs: int, span_days: int, rng: np.random.Generator) -> np.ndarray:
    """Recording day of each log: half of them in the first 45 days, the rest spread up to `span_days`.

    Both NUSC-PR date thresholds (50 and 105 days) then leave drives on each side, and the database of the
    strict protocol (frames before the threshold) covers the streets well enough to be searched.
    """
    early = (n_logs + 1) // 2
    first = np.linspace(0, 45, early) + np.r_[0, rng.uniform(-2, 2, early - 1)]
    later = np.linspace(55, span_days, n_logs - early) + rng.uniform(-3, 3, n_logs - early)
    return np.clip(np.round(np.concatenate([first, later])), 0, span_days).astype(int)


def location_city(preset: WorldPreset, seed: int, location_index: int) -> City:
    return build_city(preset.city, rng_for(seed, 1, location_stream(preset.locations[location_index])))


def plan_location(preset: WorldPreset, seed: int, location_index: int, city: City,
                  first_scene_number: int) -> list[LogPlan]:
    location = preset.locations[location_index]
    stream = location_stream(location)
    start_day, utc_offset, vehicle = _LOCATION_CLOCK[location]
    n_logs = preset.logs_per_location[location_index]
    rng = rng_for(seed, 2, stream)
    days = log_days(n_logs, preset.span_days, rng)
    # A stream of its own: the conditions change no other draw (routes, parked cars, traffic stay the same).
    conditions = assign_conditions(n_logs, {"night": preset.night_share, "rain": preset.rain_share},
                                   rng_for(seed, 7, stream))
    logs, scene_number = [], first_scene_number
    for k in range(n_logs):
        log_rng = rng_for(seed, 3, stream, k)
        hour = float(log_rng.uniform(7.0, 18.5))
        if conditions[k] == "night":
            hour = night_hour(hour)
        local = start_day + timedelta(days=int(days[k]), hours=hour)
        utc = (local - timedelta(hours=utc_offset)).replace(tzinfo=timezone.utc)
        start_us = int(utc.timestamp() * 1e6)
        tz = f"{'+' if utc_offset >= 0 else '-'}{abs(utc_offset):02d}00"
        logfile = f"{vehicle}-{local:%Y-%m-%d-%H-%M-%S}{tz}"
        n_scenes = preset.scenes_of_log(location_index, k)
        period = preset.scene_seconds + preset.scene_gap_seconds
        trajectory = plan_drive(city, log_rng, n_scenes * period + 1.0, right_hand=location == LOCATIONS[0])
        scenes = []
        for s in range(n_scenes):
            offsets = s * period + 0.5 + np.arange(preset.keyframes_per_scene) / preset.keyframe_hz
            tokens = [make_token(seed, "sample", stream, k, s, i) for i in range(len(offsets))]
            scenes.append(ScenePlan(make_token(seed, "scene", stream, k, s), f"scene-{scene_number:04d}",
                                    offsets, tokens))
            scene_number += 1
        logs.append(LogPlan(make_token(seed, "log", stream, k), logfile, location, location_index, k,
                            f"{local:%Y-%m-%d}", start_us, float(local.timetuple().tm_yday),
                            Lighting.random(log_rng, hour, conditions[k]), trajectory, scenes))
    return logs
