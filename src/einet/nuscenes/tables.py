"""Decoding of the nuScenes JSON tables the pipeline needs, fast and lean.

msgspec decodes each table straight into slotted structs holding only the fields we use (the rest of
every row is skipped without being allocated), which is what makes the reader several times faster and
smaller than loading every table into dicts. When decoding fails, the table is parsed again with the
standard library only to find and name the offending row and field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import msgspec

from ..errors import DatasetError


class Log(msgspec.Struct, gc=False):
    token: str
    logfile: str
    date_captured: str
    location: str


class Scene(msgspec.Struct, gc=False):
    token: str
    log_token: str
    name: str
    first_sample_token: str
    nbr_samples: int


class Sample(msgspec.Struct, gc=False):
    token: str
    timestamp: int
    scene_token: str
    next: str
    prev: str


class SampleData(msgspec.Struct, gc=False):
    token: str
    sample_token: str
    ego_pose_token: str
    calibrated_sensor_token: str
    timestamp: int
    is_key_frame: bool
    filename: str
    width: int | None = 0
    height: int | None = 0


class CalibratedSensor(msgspec.Struct, gc=False):
    token: str
    sensor_token: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]
    camera_intrinsic: list[list[float]]


class EgoPose(msgspec.Struct, gc=False):
    token: str
    timestamp: int
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


class Sensor(msgspec.Struct, gc=False):
    token: str
    channel: str
    modality: str


ROW_TYPES: dict[str, type] = {
    "log": Log, "scene": Scene, "sample": Sample, "sample_data": SampleData,
    "calibrated_sensor": CalibratedSensor, "ego_pose": EgoPose, "sensor": Sensor,
}


def load_table(table_root: Path, name: str) -> list:
    """Rows of `<table_root>/<name>.json` as structs; DatasetError naming the file, row and field if bad."""
    path = table_root / f"{name}.json"
    if not path.is_file():
        raise DatasetError(f"{path}: table '{name}' is missing")
    data = path.read_bytes()
    try:
        rows = msgspec.json.decode(data, type=list[ROW_TYPES[name]])
    except msgspec.DecodeError as err:
        raise DatasetError(_explain(path, name, data, err)) from None
    for row in rows:
        for field in ("translation", "rotation"):
            values = getattr(row, field, None)
            if values is not None and not all(math.isfinite(v) for v in values):
                raise DatasetError(f"{path}: row token {row.token!r}: field '{field}' is not finite: {values}")
    return rows


def _explain(path: Path, name: str, data: bytes, err: Exception) -> str:
    """Re-parse with the standard library to name the bad row; fall back to msgspec's own message."""
    try:
        rows = json.loads(data)
    except ValueError as json_err:
        return f"{path}: not valid JSON: {json_err}"
    if not isinstance(rows, list):
        return f"{path}: table '{name}' must be a JSON list of records"
    fields = ROW_TYPES[name].__struct_fields__
    defaults = len(ROW_TYPES[name].__struct_defaults__)
    required = fields[: len(fields) - defaults]
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            return f"{path}: row {i} is not a record"
        token = row.get("token", f"#{i}")
        for field in required:
            if field not in row:
                return f"{path}: row token {token!r}: field '{field}' is missing"
        for field, value in row.items():
            if isinstance(value, float) and not math.isfinite(value):
                return f"{path}: row token {token!r}: field '{field}' is not finite"
            if isinstance(value, list) and any(isinstance(v, float) and not math.isfinite(v) for v in value):
                return f"{path}: row token {token!r}: field '{field}' is not finite: {value}"
    return f"{path}: {err}"
