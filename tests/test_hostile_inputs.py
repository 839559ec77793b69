"""A hostile but fair user: tokens that try to escape the cache, caches of mixed settings, damaged files,
mistyped options and garbage descriptors all get a one-line error naming the culprit (exit 2), and nothing is
written where it must not be. The kill -9 fault tests (slow) check that preprocessing and training resume to
byte-identical results and that preprocessing workers die with their parent.

Cases that live in their area's test file: table errors, escaping sensor file names, truncated scans and
JPEGs (test_reader.py); damaged cache files (test_preprocess.py); foreign and damaged checkpoints, splits and
caches of other data (test_train.py)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from einet.cli import main
from einet.errors import DatasetError, EINetError
from einet.nuscenes import NuScenesReader
from einet.preprocess.cache import CacheConfig, frame_path
from einet.preprocess.run import preprocess
from einet.spec import ImageSize

VERSION = "v1.0-trainval"


def _edit(root: Path, table: str, change) -> None:
    path = root / VERSION / f"{table}.json"
    rows = json.loads(path.read_text())
    change(rows)
    path.write_text(json.dumps(rows))


def error_of(argv, capsys) -> str:
    """The stderr of a command that must fail with exit 2 and a one-line message (no traceback)."""
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


@pytest.fixture()
def split(micro_split):
    return micro_split


# 1. A sample token must never become a path outside the cache.

@pytest.mark.parametrize("bad", ["../../../../escaped/x", "/abs/dir/x", "a/b", ".hidden", ""])
def test_tokens_that_are_paths_are_refused_where_they_are_read(micro_tables, bad):
    _edit(micro_tables, "sample", lambda rows: rows[3].update(token=bad))
    with pytest.raises(DatasetError) as err:
        NuScenesReader(micro_tables, VERSION)
    assert "sample.json" in str(err.value) and "not a token" in str(err.value) and repr(bad) in str(err.value)


def test_the_cache_never_names_a_file_after_a_path(tmp_path):
    with pytest.raises(DatasetError, match="not a token"):
        frame_path(tmp_path, "../../x")
    assert frame_path(tmp_path, "ab" + "0" * 30).parent.parent == tmp_path / "frames"
    assert frame_path(tmp_path, "scene-1_token").is_relative_to(tmp_path)  # other datasets' ids stay inside


# 2. No mixed cache: the settings are written before the first frame.

def test_an_interrupted_cache_refuses_other_settings(micro_world, split, tmp_path, monkeypatch):
    from einet.preprocess import run as run_module

    calls = {"n": 0}
    real = run_module.frame_record

    def dies_after_five(*args):
        calls["n"] += 1
        if calls["n"] > 5:
            raise KeyboardInterrupt  # as a Ctrl-C or a kill would, before the run ends
        return real(*args)

    monkeypatch.setattr(run_module, "frame_record", dies_after_five)
    cache = tmp_path / "cache"
    with pytest.raises(KeyboardInterrupt):
        preprocess(micro_world, VERSION, split, cache, CacheConfig(ImageSize(96, 64)), workers=1, progress=False)
    monkeypatch.undo()
    assert len(list((cache / "frames").rglob("*.npz"))) == 5
    with pytest.raises(EINetError, match="other settings") as err:
        preprocess(micro_world, VERSION, split, cache, CacheConfig(ImageSize(64, 32)), workers=1, progress=False)
    assert "[inputs for images 96x64, LiDAR range" in str(err.value) and "[inputs for images 64x32" in str(err.value)
    assert len(list((cache / "frames").rglob("*.npz"))) == 5  # nothing of the other settings added
    (cache / "manifest.json").unlink()  # frames of unknown settings
    with pytest.raises(EINetError, match="no manifest.json"):
        preprocess(micro_world, VERSION, split, cache, CacheConfig(ImageSize(96, 64)), workers=1, progress=False)


# 3. Tracebacks where a user made a mistake.

@pytest.fixture(scope="module")
def cache(micro_world, micro_split, tmp_path_factory):
    out = tmp_path_factory.mktemp("cache") / "c"
    preprocess(micro_world, VERSION, micro_split, out, CacheConfig(ImageSize(96, 64)), workers=1, progress=False)
    return out


def train_argv(world, split, cache, out, *extra) -> list[str]:
    return [str(a) for a in ["train", "--dataroot", world, "--split", split, "--cache", cache, "--out", out,
                             "--model", "ot", "--preset", "tiny", "--epochs", "1", "--steps-per-epoch", "1",
                             "--no-validate", "--quiet", *extra]]


def test_cache_and_run_files_missing_or_truncated_are_named(micro_world, split, cache, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "manifest.json: cache manifest is missing" in error_of(train_argv(micro_world, split, empty,
                                                                              tmp_path / "r0"), capsys)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "manifest.json").write_bytes((cache / "manifest.json").read_bytes()[:40])
    assert "manifest.json: cache manifest is damaged or truncated" in error_of(
        train_argv(micro_world, split, broken, tmp_path / "r1"), capsys)
    run = tmp_path / "run"
    assert main(train_argv(micro_world, split, cache, run)) == 0
    capsys.readouterr()
    epoch_json = run / "checkpoints" / "epoch_001.json"
    good = epoch_json.read_bytes()
    epoch_json.write_bytes(good[:30])
    err = error_of(["evaluate", "--dataroot", micro_world, "--run", run, "--split", split], capsys)
    assert "epoch_001.json: checkpoint record is damaged or truncated" in err
    epoch_json.write_bytes(good)
    (run / "run.json").write_bytes((run / "run.json").read_bytes()[:25])
    err = error_of(["evaluate", "--dataroot", micro_world, "--run", run, "--split", split], capsys)
    assert "run.json: run record is damaged or truncated" in err


def test_evaluate_from_another_folder_finds_the_cache(micro_world, split, cache, tmp_path, monkeypatch, capsys):
    """run.json stores the cache resolved, so a run trained with a relative --cache evaluates from anywhere."""
    (tmp_path / "a").mkdir()
    monkeypatch.chdir(cache.parent)
    assert main(train_argv(micro_world, split, cache.name, tmp_path / "run")) == 0
    monkeypatch.chdir(tmp_path / "a")
    assert main(["evaluate", "--dataroot", str(micro_world), "--run", str(tmp_path / "run"), "--split",
                 str(split)]) == 0
    assert json.loads((tmp_path / "run" / "run.json").read_text())["cache"] == str(cache.resolve())


@pytest.mark.parametrize("extra, message", [
    (["--model", "nosuch"], "unknown model 'nosuch'; registered: "),
    (["--model", "scan_context_lidar"], "is training-free"),
    (["--preset", "huge"], "has presets paper, tiny, not 'huge'"),
])
def test_training_mistakes(micro_world, split, cache, tmp_path, capsys, extra, message):
    assert message in error_of(train_argv(micro_world, split, cache, tmp_path / "run", *extra), capsys)


@pytest.mark.skipif(torch.cuda.is_available(), reason="needs a machine without a GPU")
def test_cuda_without_a_gpu(micro_world, split, cache, tmp_path, capsys):
    err = error_of(train_argv(micro_world, split, cache, tmp_path / "run", "--device", "cuda"), capsys)
    assert "--device cuda: no CUDA GPU is available here" in err


@pytest.mark.parametrize("token", ["#99999", "#abc", "#-1", "#"])
def test_show_refuses_keyframe_numbers_it_does_not_have(micro_world, tmp_path, capsys, token):
    err = error_of(["show", "--dataroot", micro_world, "--token", token, "--out", tmp_path / "x"], capsys)
    assert f"--token {token!r}" in err and "keyframe number from 0 to" in err
    assert not (tmp_path / "x").exists()


# 4. Garbage: descriptor files and option values that cannot be right.

def _descriptor_files(folder: Path, tokens: list[str]) -> dict[str, tuple[Path, str]]:
    n = len(tokens)
    cases = {}

    def npz(name, message, **arrays):
        np.savez(folder / f"{name}.npz", **arrays)
        cases[name] = (folder / f"{name}.npz", message)

    npz("no_columns", "D >= 1", tokens=np.array(tokens), descriptors=np.zeros((n, 0), np.float32))
    npz("overflow", "not finite in float32", tokens=np.array(tokens), descriptors=np.full((n, 4), 1e300))
    npz("complex", "must hold real numbers", tokens=np.array(tokens), descriptors=np.ones((n, 4)) * 1j)
    npz("strings", "must hold real numbers", tokens=np.array(tokens), descriptors=np.full((n, 4), "x"))
    npz("duplicates", "appears 2 times", tokens=np.array(tokens[:1] * 2 + tokens[2:]),
        descriptors=np.ones((n, 4), np.float32))
    good = folder / "no_columns.npz"
    (folder / "truncated.npz").write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    cases["truncated"] = (folder / "truncated.npz", "not a complete, plain .npz")
    np.save(folder / "single.npy", np.zeros((n, 4), np.float32))
    cases["single"] = (folder / "single.npy", "a single array (.npy)")
    (folder / "folder.npz").mkdir()
    cases["folder"] = (folder / "folder.npz", "a folder, not an .npz")
    return cases


def test_benchmark_evaluate_refuses_garbage_descriptors(split, tmp_path, capsys):
    from einet.benchmark.files import load_set

    tokens = sorted(set(load_set(split, "boston-seaport", "database").tokens)
                    | set(load_set(split, "boston-seaport", "test").tokens))
    for name, (path, message) in _descriptor_files(tmp_path, tokens).items():
        err = error_of(["benchmark", "evaluate", "--split", split, "--descriptors", path], capsys)
        assert str(path) in err and message in err, (name, err)


def test_pickled_payloads_are_never_loaded(split, cache, tmp_path, capsys):
    """Object arrays in an .npz are pickles: refused in descriptors and in cache frames alike."""
    from einet.preprocess.cache import load_record

    np.savez(tmp_path / "pickled.npz", tokens=np.array(["a"], dtype=object), descriptors=np.ones((1, 4)))
    err = error_of(["benchmark", "evaluate", "--split", split, "--descriptors", tmp_path / "pickled.npz"], capsys)
    assert "pickled.npz" in err and "allow_pickle" in err
    token = next(p.stem for p in (cache / "frames").rglob("*.npz"))
    record = dict(np.load(frame_path(cache, token)))
    np.savez(frame_path(cache, token), **{**record, "range": np.array([object()], dtype=object)})
    with pytest.raises(EINetError, match="damaged cache file"):
        load_record(cache, token)
    np.savez(frame_path(cache, token), **record)


def test_an_empty_scan_is_refused(tmp_path):
    from einet.errors import SensorFileError
    from einet.nuscenes import read_lidar

    (tmp_path / "empty.pcd.bin").write_bytes(b"")
    with pytest.raises(SensorFileError, match=r"empty.pcd.bin: empty LiDAR file \(0 bytes\)"):
        read_lidar(tmp_path / "empty.pcd.bin")


def test_option_values_that_cannot_be_right(micro_world, tables_world, split, tmp_path, capsys):
    err = error_of(["preprocess", "--dataroot", micro_world, "--split", split, "--out", tmp_path / "c",
                    "--image-size", "0x0"], capsys)
    assert "--image-size must look like 640x352 (width x height, positive), got '0x0'" in err
    assert not (tmp_path / "c").exists()
    err = error_of(["benchmark", "build", "--dataroot", tables_world, "--out", tmp_path / "s",
                    "--date-threshold", "bs=-5"], capsys)
    assert "date_thresholds" in err and "-5" in err and not (tmp_path / "s").exists()
    err = error_of(["experiments", "--budget", "paper", "--dataroot", tables_world, "--work", tmp_path / "r",
                    "--pretrained", "none", "--override", "colum_pool=2"], capsys)
    assert "colum_pool" in err and not (tmp_path / "r").exists()  # refused before any split is written


# 6. Resume bookkeeping.

def test_resume_keeps_one_row_per_epoch_and_refuses_changed_settings(micro_world, split, cache, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(train_argv(micro_world, split, cache, run, "--epochs", "2")) == 0
    for suffix in (".json", ".safetensors"):  # died after writing epoch 2's log row, before its checkpoint
        (run / "checkpoints" / f"epoch_002{suffix}").unlink()
    assert main(train_argv(micro_world, split, cache, run, "--epochs", "2", "--resume")) == 0
    capsys.readouterr()
    assert [line.split(",")[0] for line in (run / "log.csv").read_text().splitlines()] == ["epoch", "1", "2"]
    before = (run / "run.json").read_bytes()
    for extra, setting in ((["--seed", "3"], "seed: 0 -> 3"), (["--lr", "0.5"], "lr: 5e-06 -> 0.5"),
                           (["--steps-per-epoch", "4"], "steps_per_epoch: 1 -> 4")):
        argv = train_argv(micro_world, split, cache, run, "--epochs", "3", "--resume", *extra)  # the last value wins
        assert setting in error_of(argv, capsys)
    assert (run / "run.json").read_bytes() == before


# 5 and the fault tests: kill -9, then resume.

def _einet(*argv) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "einet", *map(str, argv)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _children(pid: int) -> list[int]:
    kids = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            fields = dict(line.split(":\t", 1) for line in status.read_text().splitlines() if ":\t" in line)
        except OSError:
            continue
        if fields.get("PPid", "").strip() == str(pid):
            kids.append(int(status.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text().split("State:\t", 1)[1][0]
    except (OSError, IndexError):
        return False
    return state not in "ZX"


def _wait_for(condition, seconds: float) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.1)
    return condition()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc to find the workers")
def test_a_preprocessing_worker_exits_when_its_parent_is_killed():
    """A worker busy with a long task (a minute) still exits within seconds of its parent's kill -9."""
    code = ("import os, time\n"
            "from concurrent.futures import ProcessPoolExecutor\n"
            "from einet.preprocess.run import _exit_with_parent\n"
            "with ProcessPoolExecutor(1, initializer=_exit_with_parent, initargs=(os.getpid(),)) as pool:\n"
            "    pool.submit(time.sleep, 60)\n"
            "    time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code])
    assert _wait_for(lambda: _children(proc.pid), 30)
    workers = _children(proc.pid)
    time.sleep(0.5)  # the worker has taken its task
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 5), "the worker outlived its parent"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc to find the workers")
def test_kill_9_during_preprocess_then_resume_is_byte_identical(micro_world, split, tmp_path):
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    argv = ["preprocess", "--dataroot", micro_world, "--split", split, "--image-size", "96x64", "--quiet"]
    assert main([*map(str, argv), "--out", str(straight), "--workers", "1"]) == 0
    proc = _einet(*argv, "--out", killed, "--workers", "2")
    assert _wait_for(lambda: len(list(killed.glob("frames/*/*.npz"))) >= 20, 120)
    workers = _children(proc.pid)
    assert workers
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 5), "workers outlived their parent"
    assert list(killed.rglob(".*.tmp")) == []  # no half-written frame
    assert main([*map(str, argv), "--out", str(killed), "--workers", "2"]) == 0
    names = sorted(p.relative_to(straight) for p in straight.rglob("*.npz"))
    assert names == sorted(p.relative_to(killed) for p in killed.rglob("*.npz"))
    assert all((straight / n).read_bytes() == (killed / n).read_bytes() for n in names)


@pytest.mark.slow
def test_kill_9_during_training_then_resume_is_byte_identical(micro_world, split, cache, tmp_path):
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    argv = [*train_argv(micro_world, split, cache, straight), "--epochs", "4", "--steps-per-epoch", "3"]
    assert main(argv) == 0
    argv[argv.index(str(straight))] = str(killed)
    proc = _einet(*argv)
    assert _wait_for(lambda: (killed / "checkpoints" / "epoch_002.json").exists(), 300)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert main([*argv, "--resume"]) == 0
    final = Path("checkpoints") / "epoch_004.safetensors"
    assert (straight / final).read_bytes() == (killed / final).read_bytes()
    assert [r.split(",")[0] for r in (killed / "log.csv").read_text().splitlines()] == ["epoch", "1", "2", "3", "4"]
    assert list(killed.rglob(".*.tmp")) == []  # no stray temporary file
