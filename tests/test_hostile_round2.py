"""The second hostile probe's cases (docs/reliability.md, "Second round"): maps that never lose entries,
outputs that never clobber, no silent NaN, sensor files that cannot hang a read, one line for every mistake."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from einet.benchmark.files import load_set
from einet.cli import main
from einet.errors import DatasetError, EINetError, SensorFileError
from einet.io import writer_lock
from einet.nuscenes import NuScenesReader, read_image, read_lidar

from .conftest import train_tiny_ot

VERSION = "v1.0-trainval"


def error_of(argv, capsys, code: int = 2) -> str:
    """The stderr of a command that must fail with `code` and one line (no traceback)."""
    assert main([str(a) for a in argv]) == code
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


def _scenes(world) -> list[str]:
    return sorted({f.scene_name for f in NuScenesReader(world, VERSION).frames()})


def _build(world, out, scenes, *extra) -> int:
    return main(["map", "build", "--model", "scan_context_lidar", "--dataroot", str(world), "--scenes",
                 ",".join(scenes), "--map", str(out), "--quiet", *map(str, extra)])


@pytest.fixture(scope="module")
def small_map(micro_world, tmp_path_factory):
    out = tmp_path_factory.mktemp("maps") / "m"
    assert _build(micro_world, out, _scenes(micro_world)[:1]) == 0
    return out


# Data loss -------------------------------------------------------------------------------------------------

def test_two_extends_at_once_lose_nothing(micro_world, tmp_path):
    scenes = _scenes(micro_world)
    out = tmp_path / "m"
    assert _build(micro_world, out, scenes[:1]) == 0
    env = {**os.environ, "EINET_WORKERS": "0"}
    procs = [subprocess.Popen([sys.executable, "-m", "einet", "map", "extend", "--map", str(out), "--dataroot",
                               str(micro_world), "--scenes", scene, "--quiet"], env=env, stderr=subprocess.PIPE,
                              text=True) for scene in scenes[1:3]]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert all(code == 0 for code, _ in results), results
    manifest = json.loads((out / "manifest.json").read_text())
    frames = NuScenesReader(micro_world, VERSION).frames()
    assert manifest["count"] == sum(f.scene_name in scenes[:3] for f in frames)  # both extensions are in it
    assert sorted(manifest["scenes"]) == sorted(scenes[:3])
    assert [p.name for p in out.iterdir() if p.name.startswith("gen-")] == [manifest["generation"]]


def test_a_map_build_keeps_what_it_did_not_create(micro_world, tmp_path):
    out = tmp_path / "m"
    (out / "gen-notes").mkdir(parents=True)
    (out / "gen-notes" / "mine.txt").write_text("keep me")
    assert _build(micro_world, out, _scenes(micro_world)[:1]) == 0
    assert _build(micro_world, out, _scenes(micro_world)[:2]) == 0  # a second generation replaces the first
    assert (out / "gen-notes" / "mine.txt").read_text() == "keep me"
    assert sorted(p.name for p in out.iterdir() if p.name.startswith("gen-0")) == ["gen-000002"]


def test_outputs_of_another_kind_are_refused_untouched(micro_world, micro_split, small_map, tmp_path, capsys):
    before = (micro_split / "manifest.json").read_bytes()
    err = error_of(["map", "build", "--model", "scan_context_lidar", "--dataroot", micro_world, "--scenes",
                    _scenes(micro_world)[0], "--map", micro_split], capsys)
    assert f"--map {micro_split} holds a split" in err and "not a map" in err
    assert (micro_split / "manifest.json").read_bytes() == before
    before = (small_map / "manifest.json").read_bytes()
    err = error_of(["benchmark", "build", "--dataroot", micro_world, "--out", small_map], capsys)
    assert "holds a map" in err and (small_map / "manifest.json").read_bytes() == before
    err = error_of(["preprocess", "--dataroot", micro_world, "--split", micro_split, "--out", small_map], capsys)
    assert "holds a map" in err and "not a cache" in err
    (tmp_path / "file").write_text("x")
    err = error_of(["benchmark", "build", "--dataroot", micro_world, "--out", tmp_path / "file"], capsys)
    assert "a file, not a folder" in err


def test_a_bad_index_option_never_replaces_a_good_map(micro_world, small_map, capsys):
    before = (small_map / "manifest.json").read_bytes()
    for option, message in (("nbits=0", "nbits=0 must be an integer >= 1 and <= 16"),
                            ("nlist=-1", "nlist=-1 must be an integer >= 0"), ("m=0", "m=0 must be an integer"),
                            ("nprobe=0", "nprobe=0 must be"), ("rerank=x", "rerank='x' must be an integer")):
        err = error_of(["map", "build", "--model", "scan_context_lidar", "--dataroot", micro_world, "--scenes",
                        _scenes(micro_world)[0], "--map", small_map, "--index", "ivfpq", "--index-option", option],
                       capsys)
        assert message in err, err
    for option in ("M=0", "M=-1", "ef_search=-1", "ef_construction=0"):
        err = error_of(["map", "build", "--model", "scan_context_lidar", "--dataroot", micro_world, "--scenes",
                        _scenes(micro_world)[0], "--map", small_map, "--index", "hnsw", "--index-option", option],
                       capsys)
        assert f"index hnsw: {option}" in err
    assert (small_map / "manifest.json").read_bytes() == before
    assert main(["map", "info", "--map", str(small_map)]) == 0


def test_an_index_that_does_not_open_is_never_switched_to(micro_world, small_map, monkeypatch):
    import einet.online.map_store as store
    from einet.online import FrameSelection, PlaceRecognizer

    before = (small_map / "manifest.json").read_bytes()

    def broken(*args):
        raise RuntimeError("Error in faiss::read_index: cannot read")

    monkeypatch.setattr(store, "open_backend", broken)
    with pytest.raises(EINetError, match="the new exact index of the map does not open .* the map is unchanged"):
        PlaceRecognizer.from_model("scan_context_lidar").build_map(
            micro_world, VERSION, small_map, FrameSelection(scenes=_scenes(micro_world)[:2]), progress=False)
    assert (small_map / "manifest.json").read_bytes() == before
    assert not [p for p in small_map.iterdir() if p.name.endswith(".partial")]


def test_a_second_writer_of_a_cache_is_refused_naming_the_holder(micro_world, micro_split, tmp_path, capsys):
    cache = tmp_path / "cache"
    with writer_lock(cache, "einet preprocess"):
        err = error_of(["preprocess", "--dataroot", micro_world, "--split", micro_split, "--out", cache,
                        "--image-size", "96x64", "--quiet"], capsys)
    assert f"{cache} is being written by pid {os.getpid()} (einet preprocess, since" in err
    assert not (cache / "manifest.json").exists()


# Silently wrong ------------------------------------------------------------------------------------------

def test_a_diverging_run_stops_and_saves_nothing(tiny_train_inputs, tmp_path, capsys):
    world, split, cache = tiny_train_inputs
    err = error_of(["train", "--dataroot", world, "--split", split, "--cache", cache, "--model", "ot", "--preset",
                    "tiny", "--epochs", "1", "--steps-per-epoch", "3", "--lr", "inf", "--no-validate", "--quiet",
                    "--out", tmp_path / "run"], capsys)
    assert "not finite" in err and "diverged" in err and "nothing of this epoch was saved" in err
    assert not (tmp_path / "run" / "checkpoints").exists()


def test_nan_weights_give_no_map_and_no_scores(micro_world):
    from einet.online import FrameSelection, PlaceRecognizer

    recognizer = PlaceRecognizer.from_model("ot", "tiny")
    with torch.no_grad():
        for p in recognizer.model.parameters():
            p.fill_(float("nan"))
    with pytest.raises(EINetError, match="descriptors of .* frames are not finite .* nothing was written"):
        recognizer.build_map(micro_world, VERSION, micro_world.parent / "nan-map",
                             FrameSelection(scenes=_scenes(micro_world)[:1]), progress=False)
    assert not (micro_world.parent / "nan-map" / "manifest.json").exists()


def _edit(root: Path, table: str, change) -> None:
    path = root / VERSION / f"{table}.json"
    rows = json.loads(path.read_text())
    change(rows)
    path.write_text(json.dumps(rows))


@pytest.mark.parametrize("table", ["calibrated_sensor", "ego_pose"])
def test_rotations_of_zero_norm_are_refused(micro_tables, table):
    _edit(micro_tables, table, lambda rows: [row.update(rotation=[0, 0, 0, 0]) for row in rows])
    with pytest.raises(DatasetError, match=rf"{table}.json: row token .*: rotation \[0.0, 0.0, 0.0, 0.0\] has zero"):
        NuScenesReader(micro_tables, VERSION)


def test_a_camera_with_zero_focal_length_is_refused(micro_tables):
    def zero_focal(rows):
        camera = next(r for r in rows if r["camera_intrinsic"])
        camera["camera_intrinsic"][0][0] = 0.0

    _edit(micro_tables, "calibrated_sensor", zero_focal)
    with pytest.raises(DatasetError, match="camera_intrinsic' must be a finite 3x3 matrix with positive focal"):
        NuScenesReader(micro_tables, VERSION).frames()


def test_lidar_points_beyond_10_km_and_images_of_another_size_are_refused(micro_world, tmp_path):
    points = np.ones((10, 5), "<f4")
    points[3, 0] = 1e30
    (tmp_path / "far.pcd.bin").write_bytes(points.tobytes())
    with pytest.raises(SensorFileError, match="far.pcd.bin: 1 point.* beyond 10 km"):
        read_lidar(tmp_path / "far.pcd.bin")
    frame = NuScenesReader(micro_world, VERSION).frames()[0]
    camera = frame.cameras[0]
    path = micro_world / camera.filename
    with pytest.raises(SensorFileError, match=f"is {camera.width} x {camera.height}, but sample_data.json says "
                                              f"{camera.width + 1} x {camera.height}"):
        read_image(path, expect=(camera.width + 1, camera.height))


# Crashes, hangs, resource exhaustion --------------------------------------------------------------------

def test_a_sensor_file_linking_out_of_the_dataroot_is_refused(micro_world, tmp_path):
    import shutil

    from einet.nuscenes import sensor_path

    world = tmp_path / "world"
    shutil.copytree(micro_world, world, symlinks=True)
    frame = NuScenesReader(world, VERSION).frames()[0]
    (tmp_path / "secret").write_bytes(b"\0" * 40)
    (world / frame.lidar.filename).unlink()
    (world / frame.lidar.filename).symlink_to(tmp_path / "secret")
    with pytest.raises(SensorFileError, match="a sensor file that links out of the dataroot"):
        sensor_path(world, frame.lidar)
    linked = tmp_path / "linked-world"  # a dataroot whose sample folders live on another disk still reads
    linked.mkdir()
    for entry in micro_world.iterdir():
        (linked / entry.name).symlink_to(entry)
    assert read_lidar(sensor_path(linked, frame.lidar)).shape[1] == 5


def test_sensor_files_that_would_hang_or_exhaust_a_read_are_refused(tmp_path):
    os.mkfifo(tmp_path / "fifo.pcd.bin")
    with pytest.raises(SensorFileError, match="fifo.pcd.bin: LiDAR file is not a regular file"):
        read_lidar(tmp_path / "fifo.pcd.bin")  # a read would block forever
    (tmp_path / "zero.pcd.bin").symlink_to("/dev/zero")
    with pytest.raises(SensorFileError, match="zero.pcd.bin: LiDAR file is not a regular file"):
        read_lidar(tmp_path / "zero.pcd.bin")  # a read would never end


def test_a_jpeg_whose_header_claims_a_huge_image_is_refused_before_decoding(micro_world, tmp_path):
    frame = NuScenesReader(micro_world, VERSION).frames()[0]
    data = bytearray((micro_world / frame.cameras[0].filename).read_bytes())
    sof = data.index(b"\xff\xc0")  # baseline frame header: length (2), precision (1), height (2), width (2)
    data[sof + 5:sof + 9] = (60000).to_bytes(2, "big") * 2
    (tmp_path / "bomb.jpg").write_bytes(bytes(data))
    with pytest.raises(SensorFileError, match="bomb.jpg: camera image header claims .* refused before decoding"):
        read_image(tmp_path / "bomb.jpg")


def test_a_scan_of_only_ego_returns_is_a_per_frame_error_that_skip_bad_skips(micro_world, micro_split, tmp_path,
                                                                              capsys):
    import shutil

    world = tmp_path / "world"
    shutil.copytree(micro_world, world)
    frame = NuScenesReader(world, VERSION).frames()[0]
    ego = np.zeros((50, 5), "<f4")
    ego[:, :2] = 0.5
    (world / frame.lidar.filename).write_bytes(ego.tobytes())
    split = tmp_path / "split"
    assert main(["benchmark", "build", "--dataroot", str(world), "--locations", "boston-seaport", "--out",
                 str(split)]) == 0
    argv = ["preprocess", "--dataroot", world, "--split", split, "--image-size", "96x64", "--workers", "0", "--quiet"]
    err = error_of([*argv, "--out", tmp_path / "c1"], capsys)
    assert "no LiDAR point outside the ego vehicle" in err
    if frame.sample_token in set(t for s in ("database", "train", "val", "test")
                                 for t in load_set(split, "boston-seaport", s).tokens):
        assert main([str(a) for a in [*argv, "--out", tmp_path / "c2", "--skip-bad"]]) == 1  # 1: some were bad
        report = json.loads((tmp_path / "c2" / "report.json").read_text())
        assert [b["token"] for b in report["bad_frames"]] == [frame.sample_token]


@pytest.mark.parametrize("command", ["train", "map build"])
def test_ctrl_c_in_train_and_map_build_is_one_line(command, tiny_train_inputs, tmp_path, capsys, monkeypatch):
    from einet.online import PlaceRecognizer
    from einet.train.trainer import Trainer

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    world, split, cache = tiny_train_inputs
    if command == "train":
        monkeypatch.setattr(Trainer, "epoch", interrupted)
        argv = ["train", "--dataroot", world, "--split", split, "--cache", cache, "--model", "ot", "--preset",
                "tiny", "--epochs", "1", "--steps-per-epoch", "1", "--quiet", "--out", tmp_path / "out"]
    else:
        monkeypatch.setattr(PlaceRecognizer, "describe_frames", interrupted)
        argv = ["map", "build", "--model", "scan_context_lidar", "--dataroot", world, "--scenes",
                _scenes(world)[0], "--quiet", "--map", tmp_path / "out"]
    assert main([str(a) for a in argv]) == 130
    assert capsys.readouterr().err.strip() == f"einet {command.split()[0]}: interrupted; nothing half-written was kept"
    assert not (tmp_path / "out" / "checkpoints").exists() and not (tmp_path / "out" / "manifest.json").exists()


@pytest.mark.parametrize("code,reason", [(errno.EROFS, "Read-only file system"), (errno.EACCES, "Permission denied")])
def test_a_read_only_or_forbidden_folder_is_one_line(code, reason, micro_world, tmp_path, capsys, monkeypatch):
    import einet.online.map_store as store

    def refused(*args, **kwargs):  # as the kernel answers a write there (the tests run as root: simulated)
        raise OSError(code, reason, str(tmp_path / "m" / "gen-000001.partial" / "descriptors.npy"))

    monkeypatch.setattr(store.np, "save", refused)
    err = error_of(["map", "build", "--model", "scan_context_lidar", "--dataroot", micro_world, "--scenes",
                    _scenes(micro_world)[0], "--map", tmp_path / "m", "--quiet"], capsys, code=1)
    assert err.endswith(f"descriptors.npy: {reason}")


def test_export_of_nan_weights_writes_no_model(tiny_train_inputs, tmp_path, capsys):
    pytest.importorskip("onnxruntime")
    from safetensors.torch import load_file, save_file

    run = tmp_path / "run"
    train_tiny_ot(tiny_train_inputs, run)
    weights = run / "checkpoints" / "epoch_001.safetensors"
    tensors = load_file(str(weights))
    save_file({k: v.fill_(float("nan")) if k.startswith("model.") and v.is_floating_point() else v
               for k, v in tensors.items()}, str(weights))
    err = error_of(["export", "--run", run, "--out", tmp_path / "export"], capsys)
    assert "not finite" in err and "no model was exported" in err and not (tmp_path / "export").exists()


def test_ctrl_c_and_a_full_disk_end_in_one_line(micro_world, micro_split, tmp_path, capsys, monkeypatch):
    import einet.online.map_store as store
    import einet.preprocess.run as run

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(run, "frame_record", interrupted)
    code = main(["preprocess", "--dataroot", str(micro_world), "--split", str(micro_split), "--out",
                 str(tmp_path / "c"), "--image-size", "96x64", "--workers", "0", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 130 and err == "einet preprocess: interrupted; nothing half-written was kept"

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "m" / "gen-000001.partial"))

    monkeypatch.setattr(store.np, "save", full)
    err = error_of(["map", "build", "--model", "scan_context_lidar", "--dataroot", micro_world, "--scenes",
                    _scenes(micro_world)[0], "--map", tmp_path / "m", "--quiet"], capsys, code=1)
    assert err.startswith("einet map: error: ") and "No space left on device" in err
    assert not (tmp_path / "m").exists()  # no .partial generation, no empty folder left behind


def test_values_that_cannot_be_right_are_refused(tiny_train_inputs, small_map, micro_world, tmp_path, capsys):
    world, split, cache = tiny_train_inputs
    train = ["train", "--dataroot", world, "--split", split, "--cache", cache, "--model", "ot", "--preset", "tiny",
             "--epochs", "1", "--steps-per-epoch", "1", "--no-validate", "--quiet", "--out", tmp_path / "r"]
    assert "'seed' must be >= 0, got -1" in error_of([*train, "--seed", "-1"], capsys)
    assert "descriptor_dim=0 out of range" in error_of([*train, "--override", "descriptor_dim=0"], capsys)
    assert "margin=-1 out of range" in error_of([*train, "--override", "margin=-1"], capsys)
    assert "--device 'mps': einet trains on cpu, cuda or cuda:N" in error_of([*train, "--device", "mps"], capsys)
    loc = ["localize", "--map", small_map, "--dataroot", micro_world, "--scene", _scenes(micro_world)[0], "--quiet"]
    assert "--k (0) and --sequence (1) must be at least 1" in error_of([*loc, "--k", "0"], capsys)
    for n in ("0", "-3"):
        assert f"--sequence ({n}) must be at least 1" in error_of([*loc, "--sequence", n], capsys)
    err = error_of(["map", "info", "--map", small_map / "manifest.json"], capsys)
    assert "a file, where a folder holding the map manifest was expected" in err


def test_forged_map_manifests_are_refused(small_map, tmp_path, capsys):
    import shutil

    from einet.online.map_store import content_hash

    for change, message in (({"index": {"kind": "annoy", "params": {}}}, "unknown index kind 'annoy'"),
                            ({"generation": "../.."}, "generation '../..' is not one einet writes")):
        forged = tmp_path / f"forged-{len(message)}"
        shutil.copytree(small_map, forged)
        manifest = {**json.loads((forged / "manifest.json").read_text()), **change}
        manifest["content_sha256"] = content_hash(manifest)
        (forged / "manifest.json").write_text(json.dumps(manifest))
        assert message in error_of(["map", "info", "--map", forged], capsys)


def test_run_epochs_sort_as_numbers_and_epoch_0_is_refused(tmp_path):
    from einet.runs import Run

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    for name in ("epoch_999.json", "epoch_1000.json", "epoch_best.json"):
        (run / "checkpoints" / name).write_text("{}")
    (run / "run.json").write_text('{"format": "einet-run/2", "model": "ot"}')
    assert Run(run).epochs() == [999, 1000] and Run(run).latest_epoch() == 1000
    with pytest.raises(EINetError, match="epoch 0: epochs count from 1"):
        Run(run).epoch_or_latest(0)
    with pytest.raises(EINetError, match="no checkpoint of epoch 7"):
        Run(run).epoch_or_latest(7)
    with pytest.raises(EINetError, match="nowhere: no such run folder"):  # a moved run is not told to train again
        Run(tmp_path / "nowhere").info()


def test_a_run_whose_cache_moved_says_so(tiny_train_inputs, tmp_path, capsys):
    world, split, cache = tiny_train_inputs
    run = tmp_path / "run"
    train_tiny_ot(tiny_train_inputs, run)
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps({**info, "cache": str(tmp_path / "moved-cache")}))
    err = error_of(["evaluate", "--dataroot", world, "--run", run, "--split", split], capsys)
    assert "moved-cache, is not there (moved or deleted)" in err and "the run itself is fine" in err


def test_no_frame_near_the_map_is_said_in_words(small_map, micro_world, capsys, monkeypatch):
    import einet.online.localize as localize

    monkeypatch.setattr(localize, "RADIUS", -1.0)  # no map entry is within a negative radius of any frame
    assert main(["localize", "--map", str(small_map), "--dataroot", str(micro_world), "--scene",
                 _scenes(micro_world)[1], "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "none of its" in out and "can be localized" in out and "nan" not in out


# Qdrant maps ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def qdrant_maps(micro_world, tmp_path_factory):
    pytest.importorskip("qdrant_client")
    root = tmp_path_factory.mktemp("qdrant")
    scenes = _scenes(micro_world)
    assert _build(micro_world, root / "a", scenes[:1], "--index", "qdrant") == 0
    assert _build(micro_world, root / "b", scenes[:2], "--index", "qdrant") == 0
    return root


def test_a_qdrant_map_extends_and_is_refused_without_its_collection(micro_world, qdrant_maps, tmp_path, capsys):
    import shutil

    from einet.online import PlaceMap

    grown = tmp_path / "grown"
    shutil.copytree(qdrant_maps / "a", grown)
    assert main(["map", "extend", "--map", str(grown), "--dataroot", str(micro_world), "--scenes",
                 _scenes(micro_world)[1], "--quiet"]) == 0
    assert len(PlaceMap.open(grown)) == len(PlaceMap.open(qdrant_maps / "b"))  # b holds the same two scenes
    capsys.readouterr()
    gone = tmp_path / "gone"
    shutil.copytree(qdrant_maps / "a", gone)
    generation = json.loads((gone / "manifest.json").read_text())["generation"]
    shutil.rmtree(gone / generation / "qdrant")
    assert "embedded Qdrant folder is missing" in error_of(["map", "info", "--map", gone], capsys)
    other = tmp_path / "other"
    shutil.copytree(qdrant_maps / "a", other)
    b_generation = json.loads((qdrant_maps / "b" / "manifest.json").read_text())["generation"]
    shutil.rmtree(other / generation / "qdrant")
    shutil.copytree(qdrant_maps / "b" / b_generation / "qdrant", other / generation / "qdrant")
    err = error_of(["map", "info", "--map", other], capsys)
    assert "points where the map holds" in err and "another map's collection" in err


def test_a_second_open_of_an_embedded_qdrant_map_is_one_line(qdrant_maps):
    from einet.online import PlaceMap

    first = PlaceMap.open(qdrant_maps / "a")
    try:
        with pytest.raises(EINetError, match="embedded Qdrant is open in another process"):
            PlaceMap.open(qdrant_maps / "a")
    finally:
        first.close()
    PlaceMap.open(qdrant_maps / "a").close()  # free again once the first is closed


def test_a_qdrant_server_that_does_not_answer_is_one_line(tmp_path):
    pytest.importorskip("qdrant_client")
    from einet.online.index import QdrantBackend

    with pytest.raises(EINetError, match="Qdrant at http://127.0.0.1:9: cannot reach collection 'einet'"):
        QdrantBackend.open(tmp_path, {"collection": "einet", "url": "http://127.0.0.1:9"}, 4)  # port 9: closed
