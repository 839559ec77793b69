"""The block-wise table decoder gives the same rows as a whole-file decode, whatever the block size."""

import json

import msgspec
import pytest

from einet.errors import DatasetError
from einet.nuscenes import NuScenesReader, tables
from einet.nuscenes.tables import ROW_TYPES, load_table


@pytest.mark.parametrize("block", [97, 1000, 4096])
def test_small_blocks_match_whole_file(micro_world, monkeypatch, block):
    root = micro_world / "v1.0-trainval"
    whole = {name: load_table(root, name) for name in ("sample_data", "ego_pose", "scene")}
    reference = NuScenesReader(micro_world).frames()
    monkeypatch.setattr(tables, "BLOCK_BYTES", block)
    for name, rows in whole.items():
        assert load_table(root, name) == rows
    frames = NuScenesReader(micro_world).frames()
    assert [f.lidar.token for f in frames] == [f.lidar.token for f in reference]
    assert all((a.cameras[2].ego_to_global == b.cameras[2].ego_to_global).all() for a, b in zip(frames, reference))


def test_braces_in_strings_nested_objects_and_escapes(tmp_path, monkeypatch):
    rows = [{"token": f"t{i}", "channel": "CAM_{FRONT}" if i % 3 else 'x"}', "modality": "camera",
             "extra": {"nested": [1, {"deep": "}"}]} if i % 5 == 0 else None} for i in range(200)]
    path = tmp_path / "sensor.json"
    path.write_text(json.dumps(rows, indent=1))
    monkeypatch.setattr(tables, "BLOCK_BYTES", 300)
    got = load_table(tmp_path, "sensor")
    assert got == msgspec.json.decode(path.read_bytes(), type=list[ROW_TYPES["sensor"]])
    assert [r.token for r in got] == [f"t{i}" for i in range(200)]


def test_truncated_large_table_is_refused(tmp_path, monkeypatch):
    rows = [{"token": f"t{i}", "channel": "LIDAR_TOP", "modality": "lidar"} for i in range(500)]
    text = json.dumps(rows, indent=0)
    (tmp_path / "sensor.json").write_text(text[: len(text) * 2 // 3])
    monkeypatch.setattr(tables, "BLOCK_BYTES", 512)
    with pytest.raises(DatasetError, match=r"sensor\.json: not valid JSON"):
        load_table(tmp_path, "sensor")


def test_escapes_and_nested_rows_late_in_the_file(tmp_path, monkeypatch):
    rows = [{"token": f"t{i}", "channel": "LIDAR_TOP", "modality": "lidar"} for i in range(300)]
    rows[250]["channel"] = 'a\\"}\\\\'  # escaped quote and backslash, deep in the file
    rows[280]["extra"] = {"inner": {"x": "}"}, "y": [{"z": 1}]}
    path = tmp_path / "sensor.json"
    path.write_text(json.dumps(rows))
    monkeypatch.setattr(tables, "BLOCK_BYTES", 256)
    got = load_table(tmp_path, "sensor")
    assert [r.token for r in got] == [f"t{i}" for i in range(300)]
    assert got[250].channel == 'a\\"}\\\\'
