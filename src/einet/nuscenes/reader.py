"""A thin, fast reader of a nuScenes-format dataroot: one `Frame` per keyframe.

Only the seven tables place recognition needs are read (schema.READER_TABLES); sample_annotation and
the other annotation tables are never loaded. Scenes come in table order and each scene's samples in
time order, following `first_sample_token -> next` as the NUSC-PR scripts do.
"""

from __future__ import annotations

import posixpath
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DatasetError
from ..geometry import make_transform
from .frame import Frame, SensorFrame
from .schema import CAMERAS, LIDAR, LOCATIONS
from .tables import load_table


@dataclass(frozen=True)
class SceneInfo:
    token: str
    name: str
    location: str
    log_token: str
    date: str
    sample_tokens: tuple[str, ...]


class NuScenesReader:
    """Reads `<dataroot>/<version>/` and builds the keyframe list.

    >>> reader = NuScenesReader("data/synth-small", "v1.0-trainval")
    >>> frames = reader.frames(locations=["boston-seaport"])
    """

    def __init__(self, dataroot: str | Path, version: str = "v1.0-trainval"):
        self.dataroot = Path(dataroot)
        self.version = version
        table_root = self.dataroot / version
        if not table_root.is_dir():
            raise DatasetError(f"{table_root}: version folder '{version}' not found in dataroot {self.dataroot}")
        tables = {name: load_table(table_root, name) for name in
                  ("log", "scene", "sample", "sample_data", "calibrated_sensor", "ego_pose", "sensor")}
        self._table_root = table_root
        self._build(tables)

    # -- public API -------------------------------------------------------------------------------

    @property
    def scenes(self) -> list[SceneInfo]:
        return self._scenes

    def frames(self, locations: list[str] | None = None) -> list[Frame]:
        """Keyframes of the given locations (all by default), scenes in table order, time order within."""
        if locations is None:
            return list(self._frames)
        unknown = sorted(set(locations) - set(LOCATIONS))
        if unknown:
            raise DatasetError(f"unknown location(s) {unknown}; nuScenes locations are {list(LOCATIONS)}")
        wanted = set(locations)
        return [f for f in self._frames if f.location in wanted]

    def path(self, sensor: SensorFrame | str) -> Path:
        """Absolute path of a sensor file; filenames were checked at load never to leave the dataroot."""
        filename = sensor if isinstance(sensor, str) else sensor.filename
        _check_relative(filename, "<path>")
        return self.dataroot / filename

    # -- construction -----------------------------------------------------------------------------

    def _build(self, t: dict[str, list]) -> None:
        root = self._table_root
        logs = _index(t["log"], root / "log.json")
        samples = _index(t["sample"], root / "sample.json")
        sensors = _index(t["sensor"], root / "sensor.json")
        calibs = _index(t["calibrated_sensor"], root / "calibrated_sensor.json")
        poses = _index(t["ego_pose"], root / "ego_pose.json")
        channel_of_calib = {}
        for c in calibs.values():
            if c.sensor_token not in sensors:
                raise DatasetError(f"{root / 'calibrated_sensor.json'}: row token {c.token!r}: "
                                   f"sensor_token {c.sensor_token!r} not in sensor.json")
            channel_of_calib[c.token] = sensors[c.sensor_token].channel

        # Keyframe sample_data of the channels we use, keyed by (sample token, channel).
        wanted = set(CAMERAS) | {LIDAR}
        keyframe_data = {}
        for sd in t["sample_data"]:
            if not sd.is_key_frame:
                continue
            channel = channel_of_calib.get(sd.calibrated_sensor_token)
            if channel is None:
                raise DatasetError(f"{root / 'sample_data.json'}: row token {sd.token!r}: calibrated_sensor_token "
                                   f"{sd.calibrated_sensor_token!r} not in calibrated_sensor.json")
            if channel in wanted:
                _check_relative(sd.filename, sd.token)
                if sd.ego_pose_token not in poses:
                    raise DatasetError(f"{root / 'sample_data.json'}: row token {sd.token!r}: ego_pose_token "
                                       f"{sd.ego_pose_token!r} not in ego_pose.json")
                keyframe_data[(sd.sample_token, channel)] = sd

        calib_matrix = {c.token: make_transform(np.asarray(c.rotation, float), np.asarray(c.translation, float))
                        for c in calibs.values()}
        needed = [sd.ego_pose_token for sd in keyframe_data.values()]
        pose_index = {tok: i for i, tok in enumerate(needed)}
        pose_matrices = make_transform(np.array([poses[p].rotation for p in needed], float).reshape(-1, 4),
                                       np.array([poses[p].translation for p in needed], float).reshape(-1, 3))

        def sensor_frame(sample_token: str, channel: str) -> SensorFrame:
            sd = keyframe_data.get((sample_token, channel))
            if sd is None:
                raise DatasetError(f"{root / 'sample_data.json'}: sample {sample_token!r} has no keyframe "
                                   f"sample_data for channel {channel}")
            calib = calibs[sd.calibrated_sensor_token]
            intrinsics = np.asarray(calib.camera_intrinsic, float) if channel != LIDAR else None
            if intrinsics is not None and intrinsics.shape != (3, 3):
                raise DatasetError(f"{root / 'calibrated_sensor.json'}: row token {calib.token!r}: "
                                   f"field 'camera_intrinsic' must be 3x3 for {channel}")
            return SensorFrame(channel, sd.token, sd.filename, sd.timestamp, calib_matrix[calib.token],
                               pose_matrices[pose_index[sd.ego_pose_token]], intrinsics,
                               sd.width or 0, sd.height or 0)

        self._scenes, self._frames = [], []
        for scene in t["scene"]:
            log = logs.get(scene.log_token)
            if log is None:
                raise DatasetError(f"{root / 'scene.json'}: row token {scene.token!r}: log_token "
                                   f"{scene.log_token!r} not in log.json")
            tokens = _walk_scene(scene, samples, root / "sample.json")
            self._scenes.append(SceneInfo(scene.token, scene.name, log.location, log.token, log.date_captured,
                                          tuple(tokens)))
            for tok in tokens:
                self._frames.append(Frame(
                    sample_token=tok, scene_token=scene.token, scene_name=scene.name, location=log.location,
                    log_token=log.token, date=log.date_captured, timestamp=samples[tok].timestamp,
                    lidar=sensor_frame(tok, LIDAR),
                    cameras=tuple(sensor_frame(tok, cam) for cam in CAMERAS)))


def _index(rows: list, path: Path) -> dict:
    index = {}
    for row in rows:
        if row.token in index:
            raise DatasetError(f"{path}: duplicate token {row.token!r}")
        index[row.token] = row
    return index


def _walk_scene(scene, samples: dict, path: Path) -> list[str]:
    """Sample tokens of a scene, first to last by `next`; refuses loops, foreign samples and time going back."""
    tokens, tok, last_time = [], scene.first_sample_token, None
    while tok:
        sample = samples.get(tok)
        if sample is None:
            raise DatasetError(f"{path}: scene {scene.name!r} refers to sample {tok!r}, which is not in the table")
        if sample.scene_token != scene.token:
            raise DatasetError(f"{path}: sample {tok!r} is linked from scene {scene.name!r} "
                               f"but its scene_token is {sample.scene_token!r}")
        if last_time is not None and sample.timestamp <= last_time:
            raise DatasetError(f"{path}: sample {tok!r}: timestamp goes back in time within scene {scene.name!r}")
        if len(tokens) > len(samples):
            raise DatasetError(f"{path}: the 'next' chain of scene {scene.name!r} loops")
        tokens.append(tok)
        last_time, tok = sample.timestamp, sample.next
    return tokens


def _check_relative(filename: str, token: str) -> None:
    """Refuse sample_data filenames that would read outside the dataroot (absolute or with '..')."""
    if not filename or posixpath.isabs(filename) or filename.startswith("\\") or ":" in filename.split("/")[0] \
            or ".." in filename.replace("\\", "/").split("/"):
        raise DatasetError(f"sample_data token {token!r}: field 'filename' {filename!r} "
                           "must be a relative path inside the dataroot")
