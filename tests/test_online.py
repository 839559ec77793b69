"""Online place recognition: the map database, queries from sensor files, live replay, bad input."""

import json

import numpy as np
import pytest

from einet.benchmark.files import load_set
from einet.cli import main
from einet.data import CachedFrames
from einet.errors import EINetError
from einet.nuscenes import NuScenesReader
from einet.online import FrameSelection, PlaceMap, PlaceRecognizer
from einet.runs import describe

VERSION = "v1.0-trainval"
LOCATION = "boston-seaport"


@pytest.fixture(scope="module")
def world(tiny_train_inputs):
    return tiny_train_inputs


@pytest.fixture(scope="module")
def ot():
    return PlaceRecognizer.from_model("ot", "tiny", seed=1)


@pytest.fixture(scope="module")
def ot_map(world, ot, tmp_path_factory):
    root, split, _ = world
    tokens = load_set(split, LOCATION, "database").tokens[:120]
    out = tmp_path_factory.mktemp("maps") / "ot"
    return ot.build_map(root, VERSION, out, FrameSelection(tokens=list(tokens)), progress=False)


def test_live_inputs_equal_the_cache_and_the_map_answers_like_brute_force(world, ot, ot_map):
    root, split, cache = world
    reader = NuScenesReader(root, VERSION)
    queries = list(load_set(split, LOCATION, "test").tokens[:6])
    frames = {f.sample_token: f for f in reader.frames()}
    live = ot.describe_frames(reader, [frames[t] for t in queries])
    cached = describe(ot.model, CachedFrames(reader, cache), queries)
    np.testing.assert_allclose(live, cached, atol=1e-5)  # sensor files -> the same inputs as training had
    d = ((np.asarray(ot_map.descriptors)[None] - live[:, None]) ** 2).sum(-1)
    hits = ot_map.search(live, k=3)
    assert [h[0].row for h in hits] == d.argmin(1).tolist()
    np.testing.assert_allclose([h[0].distance for h in hits], np.sqrt(d.min(1)), rtol=1e-4)
    first = ot.query(ot_map, frames[queries[0]], k=3, reader=reader)
    assert first[0].token == hits[0][0].token and first[0].location == LOCATION
    assert ot_map.manifest["model"]["name"] == "ot" and len(ot_map) == 120 and ot_map.dim == 64


@pytest.mark.parametrize("kind", ["hnsw", pytest.param("ivfpq", marks=pytest.mark.slow), "qdrant"])
def test_other_indexes_agree_with_exact_search(world, ot, ot_map, tmp_path, kind):
    root, split, _ = world
    tokens = [t.decode() for t in ot_map.tokens]
    other = ot.build_map(root, VERSION, tmp_path / kind, FrameSelection(tokens=tokens), index=kind, progress=False)
    np.testing.assert_array_equal(np.asarray(other.descriptors), np.asarray(ot_map.descriptors))
    queries = np.asarray(ot_map.descriptors[::7]) + 0.01
    exact = [[m.row for m in ms] for ms in ot_map.search(queries, 5)]
    found = [[m.row for m in ms] for ms in other.search(queries, 5)]
    top1 = np.mean([a[0] == b[0] for a, b in zip(exact, found)])
    assert top1 >= 0.95, (kind, top1)
    if kind == "qdrant":
        assert found == exact  # Qdrant's local mode is exact too: the same top-k
    assert other.manifest["index"]["kind"] == kind and other.manifest["index"]["params"]


def test_extend_is_incremental_and_atomic(world, ot, tmp_path, monkeypatch):
    root, split, _ = world
    tokens = list(load_set(split, LOCATION, "database").tokens[:60])
    whole = ot.build_map(root, VERSION, tmp_path / "whole", FrameSelection(tokens=tokens), "hnsw", progress=False)
    part = ot.build_map(root, VERSION, tmp_path / "part", FrameSelection(tokens=tokens[:40]), "hnsw", progress=False)
    grown = ot.extend(tmp_path / "part", root, VERSION, FrameSelection(tokens=tokens), progress=False)
    assert len(grown) == 60 and [t for t in grown.tokens] == [t for t in whole.tokens]
    np.testing.assert_allclose(np.asarray(grown.descriptors), np.asarray(whole.descriptors), atol=1e-6)
    assert grown.manifest["generation"] != part.manifest["generation"]
    assert [p.name for p in (tmp_path / "part").glob("gen-*")] == [grown.manifest["generation"]]

    import einet.online.index as index

    def crash(self, vectors, all_vectors):
        raise KeyboardInterrupt  # the process dies while the new generation is written

    monkeypatch.setattr(index.FaissBackend, "add", crash)
    more = list(load_set(split, LOCATION, "database").tokens[60:70])
    with pytest.raises(KeyboardInterrupt):
        ot.extend(tmp_path / "part", root, VERSION, FrameSelection(tokens=more), progress=False)
    monkeypatch.undo()
    again = PlaceMap.open(tmp_path / "part")  # the previous map, intact and verified
    assert len(again) == 60 and again.manifest["generation"] == grown.manifest["generation"]


def test_bad_maps_are_refused_naming_the_problem(world, ot, ot_map, tmp_path):
    import shutil

    root, _, _ = world
    other = PlaceRecognizer.from_model("ot", "tiny", seed=2)  # same model, other weights
    with pytest.raises(EINetError, match="built by another model \\(weights_sha256"):
        other.open_map(ot_map.path)
    fusion = PlaceRecognizer.from_model("scan_context_lidar")
    with pytest.raises(EINetError, match="name: map 'ot', model 'scan_context_lidar'"):
        fusion.query(ot_map, np.zeros((1, 64), np.float32))
    copy = tmp_path / "copy"
    shutil.copytree(ot_map.path, copy)
    descriptors = copy / ot_map.manifest["generation"] / "descriptors.npy"
    data = bytearray(descriptors.read_bytes())
    data[-4:] = b"\x00\x00\x80\x7f"  # one value edited in place
    descriptors.write_bytes(bytes(data))
    with pytest.raises(EINetError, match="descriptors.npy: content changed"):
        PlaceMap.open(copy)
    descriptors.write_bytes(bytes(data[:-400]))
    with pytest.raises(EINetError, match="descriptors.npy: missing or truncated"):
        PlaceMap.open(copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest["count"] = 7
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(EINetError, match="manifest.json: edited"):
        PlaceMap.open(copy)
    with pytest.raises(EINetError, match="no frames selected"):
        ot.build_map(root, VERSION, tmp_path / "empty", FrameSelection(tokens=[]), progress=False)
    with pytest.raises(EINetError, match="no sample token\\(s\\) \\['nope'\\]"):
        ot.build_map(root, VERSION, tmp_path / "bad", FrameSelection(tokens=["nope"]), progress=False)
    with pytest.raises(EINetError, match="query descriptors are 3-d, the map's 64-d"):
        ot_map.search(np.zeros(3))


def test_a_query_frame_without_its_sensor_file_names_the_file(world, ot, ot_map, tmp_path):
    import shutil

    root, split, _ = world
    copy = tmp_path / "world"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("CAM_*"))  # LiDAR only
    reader = NuScenesReader(copy, VERSION)
    frame = reader.frames()[0]
    fusion = PlaceRecognizer.from_model("handcrafted_fusion")
    with pytest.raises(EINetError, match="CAM_FRONT.*camera image not found"):
        fusion.describe_frames(reader, [frame])
    # OT reads the range channel alone: no camera file is opened for it.
    assert ot.query(ot_map, frame, k=1, reader=reader)[0].location == LOCATION
    lidar_only = PlaceRecognizer.from_model("scan_context_lidar")
    vector = lidar_only.describe_frames(reader, [frame])  # a LiDAR-only model needs no camera file
    assert vector.shape[0] == 1 and vector.shape[1] > 0 and np.isfinite(vector).all()


def test_cli_map_build_localize_single_and_sequence(world, tmp_path, capsys):
    root, _, _ = world
    reader = NuScenesReader(root, VERSION)
    scenes = sorted({f.scene_name for f in reader.frames()})
    out = tmp_path / "map"
    assert main(["map", "build", "--model", "scan_context_lidar", "--dataroot", str(root), "--scenes",
                 ",".join(scenes[:8]), "--map", str(out), "--quiet"]) == 0
    assert main(["map", "info", "--map", str(out)]) == 0
    assert '"count": 320' in capsys.readouterr().out
    assert main(["localize", "--map", str(out), "--dataroot", str(root), "--scene", scenes[-1], "--sequence", "3",
                 "--compare", "--out", str(tmp_path / "loc"), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "(single frame)" in printed and "(sequence of 3)" in printed and "| total |" in printed
    result = json.loads((tmp_path / "loc" / "localize.json").read_text())
    assert result["frames"] == 40 and result["sequence"] == 3 and "single_frame" in result
    for stage in ("decode", "preprocess", "model", "search", "total"):
        assert 0 < result["latency_ms"][stage]["p50"] <= result["latency_ms"][stage]["p99"]
    rows = result["rows"]
    assert sum(r["map_entry_nearby"] for r in rows) == result["localized"]["frames_with_map_entry"]
    assert all(r["error_m"] <= 9.0 for r in rows if r["localized"])
    assert (tmp_path / "loc" / "trajectory.png").stat().st_size > 10_000
    code = main(["localize", "--map", str(out), "--dataroot", str(root), "--scene", "scene-9999", "--quiet"])
    assert code == 2 and "no scene 'scene-9999'" in capsys.readouterr().err


def test_sequence_matching_resolves_an_aliased_place():
    from einet.online.sequence import SequenceMatcher

    rng = np.random.default_rng(0)
    # A straight road, an entry every 2 m heading +x; place 40 looks exactly like place 10 (aliasing).
    poses = np.array([[2.0 * i, 0.0, 0.0, 0.0] for i in range(60)])
    descriptors = rng.standard_normal((60, 16)).astype(np.float32)
    descriptors[40] = descriptors[10]
    matcher = SequenceMatcher(poses, descriptors, length=4, radius=1.5)
    # The drive passes places 37..40 again (its own odometry frame is shifted and rotated: only motion counts).
    yaw0 = 0.7
    for step, place in enumerate(range(37, 41)):
        x, y = 5 + 2.0 * step * np.cos(yaw0), -3 + 2.0 * step * np.sin(yaw0)
        matcher.push(descriptors[place] + 0.01 * rng.standard_normal(16).astype(np.float32), (x, y, yaw0))
    query = descriptors[40]
    d = np.sqrt(((descriptors - query) ** 2).sum(1))
    order = np.argsort(d, kind="stable")
    assert set(order[:2]) == {10, 40} and order[0] == 10  # a single frame picks the alias first
    row, _ = matcher.best(order, d[order])
    assert row == 40  # the window of the last 4 frames picks the right one


def test_a_frame_selection_parses_dates_as_dates_and_refuses_a_lone_name():
    assert FrameSelection(location="boston-seaport", before="2018-09-01").before == "2018-09-01"
    for bad in ("2018-9-1", "garbage", "2018-13-45"):  # as text, "2018-9-1" would sort after October
        with pytest.raises(EINetError, match=f"--before {bad!r}: not a date; write YYYY-MM-DD"):
            FrameSelection(location="boston-seaport", before=bad)
    with pytest.raises(EINetError, match="'scenes' takes a list of names, got the string 'scene-0001'"):
        FrameSelection(scenes="scene-0001")
    assert FrameSelection(tokens=["a", "b"]).tokens == ("a", "b")
