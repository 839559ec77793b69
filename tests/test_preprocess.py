"""`einet preprocess`: the cache's content, resume, bad frames, and refusing mixed inputs."""

import shutil

import numpy as np
import pytest

from einet.cli import main
from einet.errors import EINetError
from einet.nuscenes import NuScenesReader
from einet.preprocess import sparse_depth
from einet.preprocess.cache import (
    CacheConfig,
    frame_path,
    frame_record,
    load_record,
    rendered_from_record,
    sparse_to_dense,
)
from einet.preprocess.run import preprocess, split_tokens
from einet.spec import ImageSize

SMALL = CacheConfig(ImageSize(160, 88))


@pytest.fixture()
def split(micro_split):
    return micro_split


def test_cache_holds_what_the_geometry_computes(micro_world, split, tmp_path):
    result = preprocess(micro_world, "v1.0-trainval", split, tmp_path / "c", SMALL, workers=2, progress=False)
    tokens = split_tokens(split)
    assert result["frames"] == len(tokens) and result["bad_frames"] == 0
    reader = NuScenesReader(micro_world)
    frame = next(f for f in reader.frames() if f.sample_token == tokens[3])
    record = load_record(tmp_path / "c", tokens[3])
    fresh = frame_record(micro_world, frame, SMALL)
    rendered = rendered_from_record(record)
    assert rendered.shape == (5, 32, 1056)
    np.testing.assert_array_equal(rendered[0], fresh["range"])
    filled = rendered[0] > 0
    assert (rendered[1:, filled] >= 0).all() and (rendered[1:, ~filled] == -1).all()
    assert 0.3 < rendered[4, filled].mean() < 1.0  # most returns are seen by some camera, not all
    dense = sparse_to_dense(record, 6, 88, 160)
    from einet.geometry import invert_transform

    lidar_to_cams = np.stack([invert_transform(t.astype(np.float64)) for t in record["cam_to_lidar"]])
    from einet.nuscenes import read_lidar
    from einet.preprocess import remove_close

    expect = sparse_depth(remove_close(read_lidar(reader.path(frame.lidar))), record["intrinsics"].astype(float),
                          lidar_to_cams, 88, 160)
    # The cache scales the native projection; sparse_depth projects with the working intrinsics. In float32
    # a point on a pixel boundary can fall on either side, so a handful of pixels may differ.
    close = np.isclose(dense, expect, rtol=2e-3, atol=1e-3)  # stored as float16
    assert (~close).sum() <= 1e-3 * (expect > 0).sum()
    assert (dense > 0).sum() > 1000
    assert not list((tmp_path / "c").rglob("*.tmp"))


def test_resume_skips_finished_frames(micro_world, split, tmp_path):
    preprocess(micro_world, "v1.0-trainval", split, tmp_path / "c", SMALL, progress=False)
    victim = frame_path(tmp_path / "c", split_tokens(split)[0])
    victim.unlink()
    again = preprocess(micro_world, "v1.0-trainval", split, tmp_path / "c", SMALL, progress=False)
    assert again["processed"] == 1 and victim.is_file()


def test_bad_frames_stop_or_are_reported(micro_world, split, tmp_path, capsys):
    broken = tmp_path / "world"
    shutil.copytree(micro_world, broken)
    reader = NuScenesReader(broken)
    frame = next(f for f in reader.frames() if f.sample_token == split_tokens(split)[5])
    reader.path(frame.cameras[2]).write_bytes(b"garbage")
    args = ["preprocess", "--dataroot", str(broken), "--split", str(split), "--image-size", "160x88",
            "--workers", "1", "--quiet"]
    assert main(args + ["--out", str(tmp_path / "stop")]) == 2
    assert frame.cameras[2].filename.split("/")[-1] in capsys.readouterr().err
    assert main(args + ["--out", str(tmp_path / "skip"), "--skip-bad"]) == 1
    import json

    report = json.loads((tmp_path / "skip" / "report.json").read_text())
    assert [b["token"] for b in report["bad_frames"]] == [frame.sample_token]


def test_split_of_other_data_is_refused(micro_world, tables_world, split, tmp_path):
    with pytest.raises(EINetError, match="other data"):
        preprocess(tables_world, "v1.0-trainval", split, tmp_path / "c", SMALL, progress=False)
    preprocess(micro_world, "v1.0-trainval", split, tmp_path / "c", SMALL, progress=False)
    with pytest.raises(EINetError, match="holds a cache of other (data|settings)"):
        preprocess(micro_world, "v1.0-trainval", split, tmp_path / "c", CacheConfig(), progress=False)


def test_damaged_cache_file_is_named(micro_world, split, tmp_path):
    preprocess(micro_world, "v1.0-trainval", split, tmp_path / "c", SMALL, progress=False)
    token = split_tokens(split)[1]
    frame_path(tmp_path / "c", token).write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(EINetError, match=f"{token}.npz: damaged"):
        load_record(tmp_path / "c", token)
