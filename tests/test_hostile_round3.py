"""The third hostile probe's cases (docs/reliability.md, "Third round"): no write through a link, no lost run,
world or export, no silent wrong score, one line for every mistake."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from einet.benchmark.files import load_set
from einet.cli import main
from einet.errors import EINetError
from einet.io import remove_locked, writer_lock
from einet.nuscenes import NuScenesReader

from .conftest import MICRO, train_tiny_ot
from .test_hostile_round2 import _build, _scenes, error_of

VERSION = "v1.0-trainval"


@pytest.fixture(scope="module")
def small_map(micro_world, tmp_path_factory):
    out = tmp_path_factory.mktemp("maps3") / "m"
    assert _build(micro_world, out, _scenes(micro_world)[:1]) == 0
    return out


def _rehash(split: Path) -> None:
    """Give a hand-edited split a matching content hash (as someone forging it would)."""
    manifest = json.loads((split / "manifest.json").read_text())
    digest = hashlib.sha256()
    for location in manifest["locations"]:
        folder = {"boston-seaport": "bs"}[location]
        for name in ("database", "train", "val", "test"):
            digest.update(f"{folder}/{name}.json\n".encode())
            digest.update((split / folder / f"{name}.json").read_bytes().removesuffix(b"\n"))
    manifest["content_sha256"] = digest.hexdigest()
    (split / "manifest.json").write_text(json.dumps(manifest))


# Data loss and escapes (1-5) ---------------------------------------------------------------------------------

def test_a_lock_file_that_is_a_link_is_never_written_through(micro_world, tmp_path, capsys):
    mine = tmp_path / "mine.txt"
    mine.write_text("my notes")
    out = tmp_path / "split"
    out.mkdir()
    (out / ".einet-lock").symlink_to(mine)
    err = error_of(["benchmark", "build", "--dataroot", micro_world, "--locations", "boston-seaport", "--out", out],
                   capsys)
    assert "a symbolic link" in err and mine.read_text() == "my notes"
    dangling = tmp_path / "map"
    dangling.mkdir()
    (dangling / ".einet-lock").symlink_to(tmp_path / "outside")
    with pytest.raises(EINetError, match="does not write through links"):
        with writer_lock(dangling, "einet map extend", wait=True):
            pass
    assert not (tmp_path / "outside").exists()


def test_log_csv_is_never_written_through_a_link_and_its_header_covers_every_row(tmp_path):
    from einet.runs import Run

    outside = tmp_path / "outside.csv"
    outside.write_text("keep,me\n")
    run = Run(tmp_path / "run")
    run.path.mkdir()
    run.append_log({"epoch": 1, "loss": 0.5})  # an epoch trained with --no-validate
    run.append_log({"epoch": 2, "loss": 0.4, "val_ar@1": 31.0})  # resumed with validation
    assert run.log() == [{"epoch": "1", "loss": "0.5", "val_ar@1": ""},
                         {"epoch": "2", "loss": "0.4", "val_ar@1": "31.0"}]
    (run.path / "log.csv").unlink()
    (run.path / "log.csv").symlink_to(outside)
    with pytest.raises(EINetError, match="not a regular file"):
        run.append_log({"epoch": 3, "loss": 0.3})
    assert outside.read_text() == "keep,me\n"
    (run.path / "log.csv").unlink()
    (run.path / "log.csv").write_text("epoch,loss\n1,0.5,31.0\n")  # what the old appender wrote
    with pytest.raises(EINetError, match="values under no column"):
        run.log()


def test_export_of_nan_weights_keeps_the_good_model_there(tiny_train_inputs, tmp_path, capsys):
    pytest.importorskip("onnxruntime")
    from safetensors.torch import load_file, save_file

    run, out = tmp_path / "run", tmp_path / "export"
    train_tiny_ot(tiny_train_inputs, run)
    assert main(["export", "--run", str(run), "--out", str(out)]) == 0
    [onnx] = out.glob("*.onnx")
    good = onnx.read_bytes()
    capsys.readouterr()
    weights = run / "checkpoints" / "epoch_001.safetensors"
    save_file({k: v.fill_(float("nan")) if k.startswith("model.") and v.is_floating_point() else v
               for k, v in load_file(str(weights)).items()}, str(weights))
    err = error_of(["export", "--run", run, "--out", out], capsys)
    assert "not finite" in err and "unchanged" in err and onnx.read_bytes() == good


def test_a_folder_holding_another_world_is_refused_not_replaced(tmp_path):
    from einet.experiments.workspace import Workspace, prepare
    from einet.synth import generate
    from einet.synth.generate import MANIFEST

    root = tmp_path / "work"
    generate(root / "world", "tiny", seed=3, metadata_only=True, progress=False, **MICRO)
    before = (root / "world" / MANIFEST).read_bytes()
    tables = sorted(p.name for p in (root / "world" / VERSION).iterdir())
    with pytest.raises(EINetError, match="holds another synthetic world .*nothing was changed"):
        prepare(Workspace(root), world="tiny", progress=False)  # the experiments' own, on a folder of another world
    assert sorted(p.name for p in (root / "world" / VERSION).iterdir()) == tables
    assert (root / "world" / MANIFEST).read_bytes() == before
    generate(root / "world", "tiny", seed=3, metadata_only=True, progress=False, **MICRO)  # the same: reused
    assert (root / "world" / MANIFEST).read_bytes() == before


def test_a_run_being_trained_is_never_deleted_and_a_lock_is_removed_by_its_holder_only(tmp_path):
    run = tmp_path / "runs" / "ot" / "seed0"
    with writer_lock(run, "einet train"):
        (run / "log.csv").write_text("epoch\n")
        with pytest.raises(EINetError, match="is being written by pid"):
            remove_locked(run, "einet study learning")
        assert (run / "log.csv").is_file()
    remove_locked(run, "einet study learning")  # no holder: removed
    assert not run.exists()
    # The first writer created the folder; someone removed it meanwhile and a second writer locks anew.
    with writer_lock(run, "einet study learning"):
        shutil.rmtree(run)
        run.mkdir()
        with open(run / ".einet-lock", "w") as second:
            fcntl.flock(second, fcntl.LOCK_EX | fcntl.LOCK_NB)
            second.write("pid 2 (einet train)")
            second.flush()
    assert (run / ".einet-lock").read_text() == "pid 2 (einet train)"  # the first left the second's lock alone


def test_a_map_manifest_naming_files_outside_the_map_is_refused(small_map, tmp_path, capsys):
    from einet.online.map_store import content_hash

    forged = tmp_path / "forged"
    shutil.copytree(small_map, forged)
    manifest = json.loads((forged / "manifest.json").read_text())
    manifest["files"]["../../../etc/hostname"] = {"bytes": 1, "sha256": "0" * 64}
    manifest["content_sha256"] = content_hash(manifest)
    (forged / "manifest.json").write_text(json.dumps(manifest))
    err = error_of(["map", "info", "--map", forged], capsys)
    assert "'../../../etc/hostname' leaves the map's generation folder" in err and "bytes" not in err


# Silent wrong results (6-11) ---------------------------------------------------------------------------------

def test_evaluation_refuses_a_cache_of_other_sizes_as_training_does(tiny_train_inputs, tmp_path):
    from einet.evaluate.run import Evaluation, evaluate_model
    from einet.models import create_model
    from einet.runs import RunData

    world, split, cache = tiny_train_inputs  # a cache at 96 x 64
    source = RunData(world, VERSION, split, cache).frames()
    with pytest.raises(EINetError, match=r"holds inputs for \[images 96x64.*but einet reads \[images 64x32"):
        evaluate_model(create_model("einet", preset="cpu"), "einet", source, split, tmp_path / "e",
                       Evaluation(figure=False))
    assert not (tmp_path / "e").exists()


def test_duplicate_seeds_and_models_are_refused(tmp_path, capsys):
    from einet.experiments.config import TableConfig

    for option, value in (("--seeds", "0,0"), ("--models", "ot,ot")):
        with pytest.raises(SystemExit) as stop:
            main(["study", "learning", "--work", str(tmp_path / "w"), option, value])
        assert stop.value.code == 2 and "more than once" in capsys.readouterr().err
    for kwargs in ({"seeds": (0, 1, 0)}, {"models": ("ot", "lcpr", "ot")}):
        with pytest.raises(EINetError, match="given more than once"):
            TableConfig(**kwargs)
    assert not (tmp_path / "w").exists()


def test_queries_that_are_not_finite_or_of_the_wrong_shape_are_refused_naming_the_key(small_map):
    from einet.online import PlaceMap, PlaceRecognizer

    place_map = PlaceMap.open(small_map)
    query = np.asarray(place_map.descriptors[:1])
    assert place_map.search(query, 3)[0][0].row == 0
    for k in (0, -1, 2.5, True):
        with pytest.raises(EINetError, match="k must be a whole number >= 1"):
            place_map.search(query, k)
    for bad in (np.full_like(query, np.nan), np.full_like(query, np.inf)):
        with pytest.raises(EINetError, match="query descriptor 0 is not finite"):
            place_map.search(bad)
    with pytest.raises(EINetError, match="real numbers"):
        place_map.search(query.astype(complex))
    ot = PlaceRecognizer.from_model("ot", "tiny")
    good = {"lidar_range": torch.zeros(1, 5, 32, 1056)}
    assert ot.describe(good).shape == (1, ot.model.cfg.descriptor_dim)
    cases = {"float64": (good["lidar_range"].double(), "expected a float32 tensor of shape \\(B, 5, 32, 1056\\)"),
             "shape": (torch.zeros(1, 5, 32, 900), "got torch.float32 \\(1, 5, 32, 900\\)"),
             "nan": (torch.full((1, 5, 32, 1056), float("nan")), "not finite")}
    for value, message in cases.values():
        with pytest.raises(EINetError, match="batch key 'lidar_range'.*" + message):
            ot.describe({"lidar_range": value})
    with pytest.raises(EINetError, match="batch key 'lidar_range' is missing"):
        ot.describe({"images": torch.zeros(1, 6, 3, 32, 64)})


def test_split_files_are_verified_and_their_indices_and_tokens_checked(tiny_train_inputs, tmp_path, capsys):
    world, tiny_split, _ = tiny_train_inputs
    split = tmp_path / "s"
    shutil.copytree(tiny_split, split)
    db = json.loads((split / "bs" / "database.json").read_text())
    edited = {**db, "timestamps": [t + 1 for t in db["timestamps"]]}
    (split / "bs" / "database.json").write_text(json.dumps(edited, separators=(",", ":")) + "\n")
    with pytest.raises(EINetError, match="changed since it was built"):
        load_set(split, "boston-seaport", "database")
    from einet.benchmark.files import load_manifest

    with pytest.raises(EINetError, match="changed since it was built"):
        load_manifest(split)
    (split / "bs" / "database.json").write_text(json.dumps(db, separators=(",", ":")) + "\n")
    rec = json.loads((split / "bs" / "test.json").read_text())
    rec["ground_truth"][0] = [len(db["tokens"]) + 5]
    (split / "bs" / "test.json").write_text(json.dumps(rec, separators=(",", ":")) + "\n")
    _rehash(split)
    with pytest.raises(EINetError, match="indexes outside the database's"):
        load_set(split, "boston-seaport", "test")
    forged = tmp_path / "s2"
    shutil.copytree(tiny_split, forged)
    db["tokens"][0] = "f" * 32  # well-formed, but no keyframe of this dataroot
    (forged / "bs" / "database.json").write_text(json.dumps(db, separators=(",", ":")) + "\n")
    _rehash(forged)
    err = error_of(["preprocess", "--dataroot", world, "--split", forged, "--out", tmp_path / "c",
                    "--image-size", "96x64", "--quiet"], capsys)
    assert "not keyframes of" in err and "'" + "f" * 32 + "'" in err


def test_the_input_spec_follows_range_overrides_and_every_source_matches_it(micro_world, tiny_train_inputs):
    from einet.data import CachedFrames
    from einet.models import create_model
    from einet.online.live import LiveFrames
    from einet.spec import BATCH_KEYS, FrameRequest, check_batch, request_for

    world, split, cache = tiny_train_inputs
    taller = create_model("ot", preset="tiny", lidar_height=64)
    assert taller.input_spec.lidar_range.height == 64
    assert request_for(taller).lidar_range.height == 64
    source = CachedFrames(NuScenesReader(world, VERSION), cache)
    with pytest.raises(EINetError, match="LiDAR range 64x1056"):
        source.check_model(taller, "ot")
    live = LiveFrames(NuScenesReader(world, VERSION))
    token = load_set(split, "boston-seaport", "database").tokens[0]
    batch = live.batch([token], request_for(taller))
    check_batch(batch, request_for(taller))
    assert batch["lidar_range"].shape == (1, 5, 64, 1056)  # rendered at the model's range image, not 32 rows
    assert BATCH_KEYS["occupancy"].dtype == "uint8"
    everything = FrameRequest(tuple(BATCH_KEYS), source.config.image)
    check_batch(source.batch([token], everything), everything)
    without_targets = FrameRequest(tuple(k for k in BATCH_KEYS if k != "sparse_depth"), source.config.image)
    check_batch(live.batch([token], without_targets), without_targets)


# Tracebacks, hangs, orphans (12-18) ---------------------------------------------------------------------------

@pytest.mark.parametrize("value", ["abc", "-1", "", " 2", "²", "999"])
def test_a_bad_einet_workers_is_one_line_and_help_still_works(value, micro_world, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("EINET_WORKERS", value)
    with pytest.raises(SystemExit) as stop:
        main(["map", "build", "--help"])
    assert stop.value.code == 0 and "EINET_WORKERS" in capsys.readouterr().out
    err = error_of(["map", "build", "--model", "scan_context_lidar", "--dataroot", micro_world, "--scenes",
                    _scenes(micro_world)[0], "--map", tmp_path / "m", "--quiet"], capsys)
    assert f"EINET_WORKERS={value!r}" in err


def test_einet_workers_is_read_when_a_command_runs_not_at_import():
    env = {**os.environ, "EINET_WORKERS": "abc"}
    shown = subprocess.run([sys.executable, "-m", "einet", "synth", "--help"], env=env, capture_output=True,
                           text=True, timeout=120)
    assert shown.returncode == 0 and "EINET_WORKERS='abc'" in shown.stdout, shown.stderr


class _Failing:
    """A frame source whose frame 5 fails as a bad sensor file would (or kills its loading process)."""

    def __init__(self, kill: bool = False):
        self.kill = kill

    def frame_inputs(self, token, request):
        if token == "t5":
            if self.kill:
                os.kill(os.getpid(), signal.SIGKILL)
            raise EINetError("samples/LIDAR_TOP/x.pcd.bin: empty LiDAR file (0 bytes)")
        return {"pose": torch.zeros(4, 4)}


@pytest.mark.parametrize("kill", [False, True])
def test_an_error_in_a_loading_process_is_one_line(kill):
    from einet.data.pipeline import FrameDataset, frame_loader
    from einet.spec import FrameRequest

    dataset = FrameDataset(_Failing(kill), [f"t{i}" for i in range(12)], FrameRequest(("pose",)))
    with pytest.raises(EINetError) as err:
        for _ in frame_loader(dataset, 2, workers=1, device=torch.device("cpu")):
            pass
    if kill:
        assert str(err.value).startswith("a loading process died") and "\n" not in str(err.value)
    else:
        assert str(err.value) == "samples/LIDAR_TOP/x.pcd.bin: empty LiDAR file (0 bytes)"


@pytest.fixture()
def record_cache(tiny_train_inputs, tmp_path):
    """A copy of the tiny cache's manifest and one frame, and a source reading it."""
    from einet.data import CachedFrames
    from einet.preprocess.cache import frame_path

    world, split, cache = tiny_train_inputs
    token = load_set(split, "boston-seaport", "database").tokens[0]
    copy = tmp_path / "cache"
    frame_path(copy, token).parent.mkdir(parents=True)
    shutil.copy(cache / "manifest.json", copy / "manifest.json")
    shutil.copy(frame_path(cache, token), frame_path(copy, token))
    return CachedFrames(NuScenesReader(world, VERSION), copy), token, frame_path(copy, token)


def _rewrite(path: Path, **changes) -> None:
    with np.load(path) as data:
        record = {k: data[k] for k in data.files}
    record.update(changes)
    np.savez(path, **{k: v for k, v in record.items() if v is not None})  # None: the array left out


def test_cache_records_are_checked_on_read(record_cache):
    from einet.preprocess.cache import views_from_record, working_size_jpegs
    from einet.spec import FrameRequest, ImageSize

    source, token, path = record_cache
    request = FrameRequest(("images", "lidar_range", "sparse_depth", "calib"), source.config.image)
    assert source.batch([token], request)["images"].shape[-2:] == (64, 96)
    with np.load(path) as data:
        good = {k: data[k] for k in data.files}
    jpeg, offsets = good["jpeg"], good["jpeg_offsets"]
    cases = [({"jpeg": None, "jpeg_offsets": None}, "views are missing"),
             ({"depth_index": np.array([10 ** 9], np.int32), "depth_value": np.ones(1, np.float16)},
              "'depth_index' points outside"),
             ({"range": np.full_like(good["range"], np.nan)}, "'range' holds values that are not finite"),
             ({"range": good["range"][:16]}, "'range' is \\(16, 1056\\)"),
             ({"jpeg": np.concatenate([np.zeros(offsets[1], np.uint8), jpeg[offsets[1]:]])},
              "cached view 0 does not decode")]
    smaller = working_size_jpegs(views_from_record(good), ImageSize(48, 32))
    cases.append((smaller, "cached view 0 is 48x32"))
    for changes, message in cases:
        _rewrite(path, **good)
        _rewrite(path, **changes)
        with pytest.raises(EINetError, match=message) as err:
            source.batch([token], request)
        assert str(path) in str(err.value)
    path.unlink()
    os.mkfifo(path)  # a FIFO would block the read for ever
    with pytest.raises(EINetError, match="not a regular file"):
        source.batch([token], request)


def test_the_studies_own_files_damaged_are_one_line(tmp_path, capsys):
    from einet.experiments.scores import reusable
    from einet.synth import generate

    report = tmp_path / "report"
    report.mkdir()
    for text in ('{"seeds": [0, 1', "[]"):
        (report / "attribution.json").write_text(text)
        err = error_of(["study", "attribution", "--work", tmp_path / "w", "--out", report], capsys)
        assert "attribution.json" in err and "attribution report" in err
    results = tmp_path / "results"
    results.mkdir()
    for text, message in (('{"curves": ', "damaged or truncated"), ('{"curves": 3}', "of the shape einet writes")):
        (results / "learning.json").write_text(text)
        err = error_of(["study", "figures", "--results", results, "--out", tmp_path / "png"], capsys)
        assert "learning.json" in err and message in err
    (tmp_path / "eval").mkdir()
    for text in ('{"locations": {"b', '{"locations": []}', "[1, 2]"):
        (tmp_path / "eval" / "results.json").write_text(text)
        assert reusable(tmp_path / "eval", tmp_path / "split", (1,), {}) is None  # scored again, no traceback
    world = tmp_path / "world"
    generate(world, "tiny", seed=3, metadata_only=True, progress=False, **MICRO)
    manifest = next(p for p in world.glob("*.json"))
    manifest.write_text(manifest.read_text()[:20])
    with pytest.raises(EINetError, match="synthetic world manifest is damaged or truncated"):
        generate(world, "tiny", seed=3, metadata_only=True, progress=False, **MICRO)


POOL_SCRIPT = textwrap.dedent("""
    import os, signal, sys, time
    from einet.cli import _terminated
    from einet.experiments.pool import run_in_pool

    def watch(parent):  # as a data loader's worker does: it exits when its parent is gone
        while os.getppid() == parent:
            time.sleep(0.1)

    def task(folder, i):
        import multiprocessing
        # A run starts processes of its own (its data loader's): a pool worker must be allowed children.
        child = multiprocessing.get_context("fork").Process(target=watch, args=(os.getpid(),), daemon=True)
        child.start()
        for pid in (os.getpid(), child.pid):
            open(os.path.join(folder, f"{pid}.pid"), "w").close()
        time.sleep(120)

    if __name__ == "__main__":
        signal.signal(signal.SIGTERM, _terminated)
        try:
            run_in_pool([(task, (sys.argv[1], i), i) for i in range(2)], 2, lambda key, result: None, False)
        except KeyboardInterrupt:
            sys.exit(143)
""")


def test_sigterm_to_a_study_stops_its_pool_and_waits_for_it(tmp_path):
    script = tmp_path / "pool.py"
    script.write_text(POOL_SCRIPT)
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)])
    deadline = time.monotonic() + 120
    while len(list(tmp_path.glob("*.pid"))) < 4 and time.monotonic() < deadline:
        time.sleep(0.2)
    children = [int(p.stem) for p in tmp_path.glob("*.pid")]
    assert len(children) == 4  # two pool workers, each with a process of its own
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    deadline = time.monotonic() + 10
    alive = children
    while alive and time.monotonic() < deadline:
        alive = [pid for pid in children if _alive(pid)]
        time.sleep(0.2)
    assert not alive  # the workers were waited for; their own processes noticed and left


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:  # a zombie (exited, not yet reaped by init) counts as gone
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_bad_jobs_and_split_seed_are_refused_before_any_work(micro_world, tmp_path, capsys):
    for command in (["study", "learning", "--work", str(tmp_path / "w")], ["demo", "--out", str(tmp_path / "w")]):
        with pytest.raises(SystemExit) as stop:  # refused by the parser: --jobs is one option everywhere
            main([*command, "--jobs", "-2"])
        assert stop.value.code == 2 and "--jobs: -2" in capsys.readouterr().err and not (tmp_path / "w").exists()
    err = error_of(["benchmark", "build", "--dataroot", micro_world, "--split-seed", "-1", "--out", tmp_path / "s"],
                   capsys)
    assert "'seed' must be a whole number >= 0, got -1" in err and not (tmp_path / "s").exists()


def test_messages_of_the_third_probe(micro_world, micro_split, small_map, tmp_path, capsys):
    from einet.evaluate.run import Evaluation, evaluate_model
    from einet.evaluate.swap import parse_swaps
    from einet.models import create_model
    from einet.online.live import LiveFrames
    from einet.preprocess.cache import FORMAT, CacheConfig
    from einet.preprocess.run import _claim
    from einet.spec import ImageSize

    for count in ("-5", "1000"):
        with pytest.raises(SystemExit):
            main(["evaluate", "--dataroot", str(micro_world), "--run", "r", "--split", "s", "--workers", count])
        assert "--workers" in capsys.readouterr().err
    with pytest.raises(EINetError, match="takes a finite number"):
        Evaluation(degrade="noise:inf")
    with pytest.raises(EINetError, match="given more than once"):
        Evaluation(degrade="dark:0.5,dark:0.2")
    with pytest.raises(EINetError, match="images named more than once"):
        parse_swaps("images,lidar_range,images")
    cache = tmp_path / "cache"
    cache.mkdir()
    with_views, without = (CacheConfig(ImageSize(96, 64), images=views).to_dict() for views in (True, False))
    (cache / "manifest.json").write_text(json.dumps({"format": FORMAT, "dataset_fingerprint": "x",
                                                     "config": with_views}))
    with pytest.raises(EINetError) as err:
        _claim(cache, {"format": FORMAT, "dataset_fingerprint": "x", "config": without})
    assert "with working-size views (--no-images)] there" in str(err.value)
    assert "without working-size views (--no-images)] asked" in str(err.value)
    err = error_of(["localize", "--map", small_map, "--dataroot", micro_world, "--scene", _scenes(micro_world)[0],
                    "--quiet", "--out", micro_split], capsys)
    assert "holds a split" in err
    out = tmp_path / "eval"
    source = LiveFrames(NuScenesReader(micro_world, VERSION))
    with writer_lock(out, "einet evaluate"):
        with pytest.raises(EINetError, match="is being written by"):
            evaluate_model(create_model("scan_context_lidar"), "sc", source, micro_split, out,
                           Evaluation(figure=False))
