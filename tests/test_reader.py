"""einet.nuscenes: the reader's frames, and a named error for every kind of bad input."""

import json

import numpy as np
import pytest
from PIL import Image

from einet.errors import DatasetError, SensorFileError
from einet.nuscenes import CAMERAS, NuScenesReader, read_image, read_lidar

VERSION = "v1.0-trainval"


def _tables(root):
    return root / VERSION


def _edit(root, table, fn):
    path = _tables(root) / f"{table}.json"
    rows = json.loads(path.read_text())
    fn(rows)
    path.write_text(json.dumps(rows))


def test_frames_follow_scene_and_time_order(micro_world):
    reader = NuScenesReader(micro_world, VERSION)
    frames = reader.frames()
    scenes = json.loads((_tables(micro_world) / "scene.json").read_text())
    assert len(frames) == sum(s["nbr_samples"] for s in scenes) == 3 * 40
    assert [s.token for s in reader.scenes] == [s["token"] for s in scenes]
    seen = [f.scene_token for f in frames]
    assert seen == sorted(seen, key=[s["token"] for s in scenes].index)
    for a, b in zip(frames, frames[1:]):
        if a.scene_token == b.scene_token:
            assert b.timestamp > a.timestamp
    f = frames[5]
    assert [c.channel for c in f.cameras] == list(CAMERAS)
    assert f.lidar.timestamp == f.timestamp and f.location == "boston-seaport"
    assert f.cameras[0].intrinsics.shape == (3, 3) and f.lidar.intrinsics is None
    # Cameras have their own timestamps and ego poses (the full transform chain).
    assert any(c.timestamp != f.timestamp for c in f.cameras)
    np.testing.assert_allclose(f.position, f.lidar.ego_to_global[:3, 3])
    assert reader.path(f.lidar).is_file() and reader.path(f.cameras[3]).is_file()
    assert reader.frames(["singapore-onenorth"]) == []
    with pytest.raises(DatasetError, match="unknown location"):
        reader.frames(["atlantis"])


def test_missing_version_folder_and_table(micro_tables):
    with pytest.raises(DatasetError, match="v1.0-mini.*not found"):
        NuScenesReader(micro_tables, "v1.0-mini")
    (_tables(micro_tables) / "ego_pose.json").unlink()
    with pytest.raises(DatasetError, match=r"ego_pose\.json: table 'ego_pose' is missing"):
        NuScenesReader(micro_tables, VERSION)


def test_missing_field_names_table_token_and_field(micro_tables):
    victim = {}

    def drop(rows):
        victim["token"] = rows[4]["token"]
        del rows[4]["timestamp"]

    _edit(micro_tables, "sample", drop)
    with pytest.raises(DatasetError) as err:
        NuScenesReader(micro_tables, VERSION)
    msg = str(err.value)
    assert "sample.json" in msg and victim["token"] in msg and "'timestamp'" in msg


@pytest.mark.parametrize("bad", ["../../etc/passwd", "/etc/passwd", "samples/../../x.jpg"])
def test_filename_escaping_the_dataroot_is_refused(micro_tables, bad):
    victim = {}

    def escape(rows):
        victim["token"] = rows[0]["token"]
        rows[0]["filename"] = bad

    _edit(micro_tables, "sample_data", escape)
    with pytest.raises(DatasetError, match="filename") as err:
        NuScenesReader(micro_tables, VERSION)
    assert victim["token"] in str(err.value)


def test_non_finite_pose_names_the_token(micro_tables):
    victim = {}

    def poison(rows):
        victim["token"] = rows[7]["token"]
        rows[7]["translation"][0] = float("nan")

    _edit(micro_tables, "ego_pose", poison)  # Python's json writes NaN, which strict JSON forbids
    with pytest.raises(DatasetError, match="not finite") as err:
        NuScenesReader(micro_tables, VERSION)
    assert victim["token"] in str(err.value) and "ego_pose.json" in str(err.value)


def test_dangling_reference_is_named(micro_tables):
    _edit(micro_tables, "scene", lambda rows: rows[1].update(log_token="0" * 32))
    with pytest.raises(DatasetError, match="log_token '0{32}' not in log.json"):
        NuScenesReader(micro_tables, VERSION)


def test_lidar_reader_checks_size_and_finiteness(tmp_path, micro_world):
    frame = NuScenesReader(micro_world, VERSION).frames()[0]
    good = NuScenesReader(micro_world, VERSION).path(frame.lidar)
    pts = read_lidar(good)
    assert pts.shape[1] == 5 and pts.dtype == np.float32 and len(pts) > 10000
    truncated = tmp_path / "cut.pcd.bin"
    truncated.write_bytes(good.read_bytes()[:-7])
    with pytest.raises(SensorFileError, match=r"cut\.pcd\.bin.*not a multiple of 20"):
        read_lidar(truncated)
    bad = pts.copy()
    bad[3, 1] = np.inf
    nonfinite = tmp_path / "inf.pcd.bin"
    nonfinite.write_bytes(bad.tobytes())
    with pytest.raises(SensorFileError, match=r"inf\.pcd\.bin.*non-finite.*row 3"):
        read_lidar(nonfinite)
    with pytest.raises(SensorFileError, match="missing.pcd.bin"):
        read_lidar(tmp_path / "missing.pcd.bin")


def test_image_reader_names_missing_and_corrupt_files(tmp_path, micro_world):
    reader = NuScenesReader(micro_world, VERSION)
    path = reader.path(reader.frames()[0].cameras[0])
    img = read_image(path)
    assert img.shape == (36, 64, 3) and img.dtype == np.uint8
    assert np.array_equal(img, np.asarray(Image.open(path).convert("RGB")))
    grey = tmp_path / "grey.png"  # any mode comes out as RGB
    Image.fromarray(img[..., 1]).save(grey)
    assert np.array_equal(read_image(grey), np.repeat(img[..., 1:2], 3, axis=2))
    with pytest.raises(SensorFileError, match="nope.jpg.*not found"):
        read_image(tmp_path / "nope.jpg")
    corrupt = tmp_path / "corrupt.jpg"
    corrupt.write_bytes(path.read_bytes()[:40])
    with pytest.raises(SensorFileError, match="corrupt.jpg.*cannot decode"):
        read_image(corrupt)
    half = tmp_path / "half.jpg"  # the header reads, the data ends early: the error comes when decoding
    half.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    with pytest.raises(SensorFileError, match="half.jpg.*cannot decode"):
        read_image(half)
    garbage = tmp_path / "garbage.jpg"
    garbage.write_bytes(b"not an image at all")
    with pytest.raises(SensorFileError, match="garbage.jpg"):
        read_image(garbage)


def test_a_dataroot_without_scenes_reads_as_empty(micro_tables):
    for table in ("scene", "sample", "sample_data", "ego_pose"):
        (micro_tables / VERSION / f"{table}.json").write_text("[]")
    reader = NuScenesReader(micro_tables, VERSION)
    assert len(reader) == 0 and reader.frames() == [] and reader.positions.shape == (0, 3)
