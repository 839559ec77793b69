"""`einet experiments` and `einet demo` on the tiny world with one-step budgets: every table is written with
the paper's rows and columns, and a second run reuses what the first one made. The fast test puts the
quickest model (OT) in every table; the slow ones run the real method lists."""

import json
from dataclasses import replace

import pytest

from einet.cli import main
from einet.errors import EINetError
from einet.experiments import ExperimentConfig, run_experiments
from einet.experiments.demo import DEMO, DEMO_WORLD, run_demo
from einet.runs import Run
from einet.train.config import TrainConfig

ONE_STEP = dict(preset="tiny", train=TrainConfig(epochs=1, steps_per_epoch=1, lr=1e-4, validate=False))


def test_every_table_is_written(tiny_world, tmp_path, monkeypatch):
    cfg = ExperimentConfig(**ONE_STEP, table1=("ot", "cvtnet"), fig3=("ot",), table2=("ot",), table3=("ot",),
                           floor=("scan_context_lidar",))
    result = run_experiments(tiny_world, "v1.0-trainval", tmp_path / "report", cfg, progress=False)
    root = tmp_path / "report"
    for name in ("table1", "fig3", "table2", "table3", "table4"):
        assert (root / f"{name}.md").is_file() and (root / f"{name}.csv").is_file()
    assert (root / "fig3.png").stat().st_size > 1000
    table1 = (root / "table1.csv").read_text().splitlines()
    assert table1[0] == "Method,Modality,AR@1,AR@5,AR@10,AR@20"
    assert [r.split(",")[0] for r in table1[1:]] == ["ot", "cvtnet", "*training-free floor*", "scan_context_lidar"]
    assert "paper protocol" in (root / "table1.md").read_text()
    fig3 = (root / "fig3.csv").read_text().splitlines()
    assert fig3[0].split(",")[1:] == [f"AR@{n}" for n in range(1, 26)]
    values = [float(v) for v in fig3[1].split(",")[1:]]
    assert values == sorted(values)  # AR@x can only grow with x
    assert "no location besides boston-seaport" in (root / "table3.md").read_text()
    table4 = (root / "table4.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in table4[1:]][-1] == "total"
    report = json.loads((root / "report.json").read_text())
    assert set(report["results"]) == {"I", "fig3", "II", "III", "IV"}
    assert "Table I" in result["markdown"] and "Table IV" in result["markdown"]

    # A second run reuses the splits, the cache and the runs: no new checkpoint, the same numbers.
    run = root / "runs" / "supervised" / "ot" / "checkpoints" / "epoch_001.safetensors"
    floor = next((root / "scores").glob("*/scan_context_lidar/results.json"))
    stamp, floor_stamp = run.stat().st_mtime_ns, floor.stat().st_mtime_ns
    again = run_experiments(tiny_world, "v1.0-trainval", root, replace(cfg, tables=("I",)), progress=False)
    assert run.stat().st_mtime_ns == stamp and floor.stat().st_mtime_ns == floor_stamp
    assert again["results"]["I"]["ot"]["locations"] == result["results"]["I"]["ot"]["locations"]
    # Scores of a training-free model are recomputed once the models' code has changed.
    monkeypatch.setattr("einet.experiments.scores.code_fingerprint", lambda: "changed")
    run_experiments(tiny_world, "v1.0-trainval", root, replace(cfg, tables=("I",)), progress=False)
    assert floor.stat().st_mtime_ns != floor_stamp and json.loads(floor.read_text())["model_code"] == "changed"
    # A run trained on an earlier version of a split the workspace has since rebuilt is trained again.
    meta_path = root / "runs" / "supervised" / "ot" / "run.json"
    meta = json.loads(meta_path.read_text())
    current = meta["split_sha256"]
    meta_path.write_text(json.dumps({**meta, "split_sha256": "0" * 64}))
    run_experiments(tiny_world, "v1.0-trainval", root, replace(cfg, tables=("I",)), progress=False)
    assert run.stat().st_mtime_ns != stamp and json.loads(meta_path.read_text())["split_sha256"] == current
    # A run of another run format is refused (and kept), never guessed at.
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({k: v for k, v in meta.items() if k != "format"}))
    with pytest.raises(EINetError, match="run format 'einet-run/1', this einet reads 'einet-run/2'"):
        run_experiments(tiny_world, "v1.0-trainval", root, replace(cfg, tables=("I",)), progress=False)
    meta_path.write_text(json.dumps(meta))
    stamp = run.stat().st_mtime_ns
    run_experiments(tiny_world, "v1.0-trainval", root, replace(cfg, tables=("I",)), progress=False)
    assert run.stat().st_mtime_ns == stamp  # reused as it is
    # Changed settings for an existing run are refused instead of silently mixing them.
    with pytest.raises(EINetError, match="trained with other settings"):
        faster = replace(cfg.train, lr=1e-3)
        run_experiments(tiny_world, "v1.0-trainval", root, replace(cfg, tables=("I",), train=faster), progress=False)
    with pytest.raises(EINetError, match="trained with other settings"):
        mined = replace(cfg.train, negatives="mined")
        run_experiments(tiny_world, "v1.0-trainval", root, replace(cfg, tables=("I",), train=mined), progress=False)
    with pytest.raises(EINetError, match=r"unknown budget key\(s\) \['epoch'\]"):
        ExperimentConfig(budgets={"ot": {"epoch": 2}})


def test_a_model_may_train_at_its_own_preset():
    cfg = ExperimentConfig(preset="tiny", presets={"einet": "cpu"}, table1=("ot", "einet"), tables=("I",))
    assert cfg.train_config("einet").preset == "cpu" and cfg.train_config("ot").preset == "tiny"
    assert cfg.preset_note() == "preset tiny (einet cpu)"
    with pytest.raises(EINetError, match=r"presets for model\(s\) \['cvtnet'\] that no table trains"):
        ExperimentConfig(presets={"cvtnet": "cpu"}, table1=("ot",))


@pytest.mark.slow
def test_paper_method_lists(tiny_world, tmp_path):
    cfg = ExperimentConfig(**ONE_STEP, tables=("I", "fig3", "II"))
    run_experiments(tiny_world, "v1.0-trainval", tmp_path, cfg, progress=False)
    rows = [line.split(",")[0] for line in (tmp_path / "table1.csv").read_text().splitlines()[1:]]
    assert rows[:7] == ["netvlad", "mrnetvlad", "ot", "cvtnet", "adafusion", "lcpr", "einet"]
    assert [r.split(",")[0] for r in (tmp_path / "table2.csv").read_text().splitlines()[1:]] == list(cfg.table2)
    assert [r.split(",")[0] for r in (tmp_path / "fig3.csv").read_text().splitlines()[1:]] == list(cfg.fig3)


@pytest.mark.slow
def test_demo_pipeline_and_its_reuse(tmp_path, capsys):
    cfg = replace(DEMO, train=replace(DEMO.train, steps_per_epoch=1), budgets={})
    first = run_demo(tmp_path / "demo", workers=2, progress=False, cfg=cfg, world_preset="tiny")
    rows = [line.split(",")[0] for line in (tmp_path / "demo" / "report" / "table1.csv").read_text().splitlines()]
    assert rows[1:6] == ["ot", "lcpr", "einet", "einet_plus", "einet (untrained)"]
    assert {"scan_context_lidar", "colour_layout_camera", "handcrafted_fusion"} <= set(rows)
    runs = tmp_path / "demo" / "report" / "runs" / "supervised"
    # the fusion models at the learning study's presets
    assert {m: Run(runs / m).info()["train"]["preset"] for m in ("ot", "lcpr", "einet", "einet_plus")} == {
        "ot": "tiny", "lcpr": "cpu", "einet": "cpu", "einet_plus": "cpu"}
    second = run_demo(tmp_path / "demo", workers=2, progress=False, cfg=cfg, world_preset="tiny")
    assert second["results"]["I"]["einet"]["locations"] == first["results"]["I"]["einet"]["locations"]


def test_experiments_cli_help_and_bad_table(capsys):
    with pytest.raises(SystemExit):
        main(["experiments", "--help"])
    assert "Table I" in capsys.readouterr().out
    assert main(["experiments", "--dataroot", "x", "--version", "v1.0-trainval", "--out", "y", "--tables", "I,V"]) == 2
    assert "unknown table(s) ['V']" in capsys.readouterr().err


def test_demo_world_is_the_small_worlds_boston_seaport():
    """The demo renders only the location its Table I uses, and the same drives as the full `small` world."""
    from einet.synth.generate import plan_world
    from einet.synth.presets import get_preset

    full, demo = plan_world(get_preset("small"), 0), plan_world(get_preset("small", **DEMO_WORLD), 0)
    assert DEMO.tables == ("I",) and len(full) == 4 and len(demo) == 1  # Table I: boston-seaport alone

    def drives(logs):
        return [(log.date, [(s.name, s.sample_tokens) for s in log.scenes]) for log in logs]

    assert drives(demo[0][1]) == drives(full[0][1])
