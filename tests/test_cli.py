"""The `einet` command: help, version, errors with exit code 2, and the benchmark steps end to end."""

import json

import numpy as np
import pytest

from einet import __version__
from einet.cli import main
from einet.nuscenes import NuScenesReader


def test_help_and_version(capsys):
    assert main([]) == 0
    assert "synth" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        main(["-V"])
    assert exit_.value.code == 0 and __version__ in capsys.readouterr().out
    for cmd, options in ((["synth", "--help"], ("--out", "--preset", "--workers")),
                         (["benchmark", "build", "--help"], ("--dataroot", "--protocol", "--positives")),
                         (["show", "--help"], ("--token", "--out"))):
        with pytest.raises(SystemExit) as exit_:
            main(cmd)
        out = capsys.readouterr().out
        assert exit_.value.code == 0 and out.startswith(f"usage: einet {' '.join(cmd[:-1])}")
        assert all(option in out for option in options), (cmd, out)


def test_bad_dataroot_exits_2_with_the_path(tmp_path, capsys):
    assert main(["info", "--dataroot", str(tmp_path / "nowhere")]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_info_and_show(micro_world, tmp_path, capsys):
    assert main(["info", "--dataroot", str(micro_world)]) == 0
    assert "boston-seaport" in capsys.readouterr().out
    out = tmp_path / "frames"
    assert main(["show", "--dataroot", str(micro_world), "--token", "#7", "--out", str(out)]) == 0
    token = NuScenesReader(micro_world).frames()[7].sample_token
    assert (out / f"{token}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["show", "--dataroot", str(micro_world), "--token", "f" * 32, "--out", str(out)]) == 2
    # --out is a folder in every command: a file name (einet's spelling before) is refused, naming the folder.
    capsys.readouterr()
    assert main(["show", "--dataroot", str(micro_world), "--out", str(tmp_path / "frame.png")]) == 2
    assert f"give --out {tmp_path}" in capsys.readouterr().err and not (tmp_path / "frame.png").exists()


def test_benchmark_build_stats_evaluate(tables_world, tmp_path, capsys):
    split = tmp_path / "split"
    assert main(["benchmark", "build", "--dataroot", str(tables_world), "--locations", "boston-seaport",
                 "--out", str(split)]) == 0
    assert "| boston-seaport |" in capsys.readouterr().out
    assert main(["benchmark", "stats", "--split", str(split), "--out", str(tmp_path / "maps")]) == 0
    assert (tmp_path / "maps" / "boston-seaport.png").stat().st_size > 10000
    # An oracle descriptor (the true position) finds the place; noise makes it worse, never better.
    reader = NuScenesReader(tables_world)
    tokens = np.array(reader.sample_tokens)
    oracle = tmp_path / "oracle.npz"
    np.savez(oracle, tokens=tokens, descriptors=reader.positions[:, :2].astype(np.float32))
    result = tmp_path / "scores" / "results.json"
    assert main(["benchmark", "evaluate", "--split", str(split), "--descriptors", str(oracle),
                 "--out", str(result.parent)]) == 0
    assert "AR@1" in capsys.readouterr().out
    r = json.loads(result.read_text())["locations"]["boston-seaport"]
    assert r["recall_at"]["1"] == 100.0 and r["f1_max"] > 0.9
    noisy = tmp_path / "noisy.npz"
    rng = np.random.default_rng(0)
    np.savez(noisy, tokens=tokens, descriptors=(reader.positions[:, :2] + rng.normal(0, 30, (len(tokens), 2)))
             .astype(np.float32))
    assert main(["benchmark", "evaluate", "--split", str(split), "--descriptors", str(noisy), "--out",
                 str(result.parent)]) == 0
    assert json.loads(result.read_text())["locations"]["boston-seaport"]["recall_at"]["1"] < 60
    partial = tmp_path / "partial.npz"
    np.savez(partial, tokens=tokens[:10], descriptors=np.zeros((10, 2), np.float32))
    capsys.readouterr()
    assert main(["benchmark", "evaluate", "--split", str(split), "--descriptors", str(partial)]) == 2
    assert "no descriptor for" in capsys.readouterr().err


def test_model_list_and_summary(capsys):
    assert main(["model", "list"]) == 0
    names = capsys.readouterr().out.split()
    assert {"einet", "einet_rl", "einet_rc", "scan_context_lidar"} <= set(names)
    assert main(["model", "summary", "einet", "--preset", "tiny"]) == 0
    out = capsys.readouterr().out
    assert "camera" in out and "posenet" in out and "1x64" in out
    assert main(["model", "summary", "nope"]) == 2
