"""`einet experiments --budget` and `einet demo` on the tiny world with one-step schedules: every table of a
budget is written by the one machinery, a second call reuses what the first made, and nothing stale is
reused. The fast test puts the quickest models in the tables; the slow ones run the real method lists."""

import json
import shutil
from dataclasses import replace

import pytest

from einet.cli import main
from einet.errors import EINetError
from einet.experiments.budgets import BUDGETS, DEMO_WORLD, Budget, budget
from einet.experiments.run import Where, run_budget
from einet.experiments.workspace import Workspace
from einet.runs import Run
from einet.spec import ImageSize

ONE_STEP = dict(epochs=1, steps_per_epoch=1, lr=1e-4, lr_step=100)
NO_VALIDATION = {"recipe": "paper-common", "validate": False}


def tiny_budget(**changes) -> Budget:
    """Tables I, II, Fig. 3 and IV of the tiny world, one training step a row."""
    base = Budget("tiny", tables=("I", "II", "fig3", "IV"), world="tiny", train=NO_VALIDATION,
                  rows={"I": ("ot", "cvtnet"), "II": ("ot",), "fig3": ("ot",)}, untrained=("ot",),
                  schedules={m: dict(preset="tiny", **ONE_STEP) for m in ("ot", "cvtnet")},
                  floor=("scan_context_lidar",), runtime_preset="tiny")
    return replace(base, **changes)


def stamps(root) -> dict:
    return {p: p.stat().st_mtime_ns for p in root.rglob("results.json")}


def test_every_table_of_a_budget_is_written_reused_and_never_stale(tiny_world, tmp_path, monkeypatch):
    work = tmp_path / "work"
    shutil.copytree(tiny_world, work / "world")  # found identical: not generated again
    where = Where(work, tmp_path / "report", jobs=1, workers=0)
    result = run_budget(tiny_budget(), where, progress=False)
    report = tmp_path / "report"
    assert {p.name for p in report.iterdir()} >= {
        "learning.json", "learning.md", "learning-self-supervised.json", "learning-self-supervised-recall.png",
        "einet_runtime.json", "table4.md", "verdict.md", "report.md"}
    table = json.loads((report / "learning.json").read_text())
    assert [e["model"] for e in table["table"]] == ["ot", "cvtnet"]  # Tables I and II: each row trained once
    assert table["budget"] == "tiny" and table["world"]["preset"] == "tiny"
    text = (report / "learning.md").read_text()
    assert "| scan_context_lidar (training-free) |" in text and "| ot (untrained) |" in text
    curve = json.loads((report / "learning-self-supervised.json").read_text())["recall_curves"]["rows"]["ot"][0]
    assert len(curve) == 25 and curve == sorted(curve)  # AR@N grows with N
    runtime = json.loads((report / "einet_runtime.json").read_text())
    assert runtime["preset"] == "tiny" and runtime["runs"]["fp32"]["total"] > 0
    assert "Table IV" in result["sections"]["IV"] and "runtime (Table IV)" in result["sections"]["verdict"]
    ws = Workspace(work)
    checkpoint = Run(ws.run("ot", 0)).checkpoint_files(1)[0]
    assert Run(ws.run("ot", 0)).info()["train"]["preset"] == "tiny"

    # A second call reuses the splits, the caches, the runs and every score.
    before, stamp = stamps(work), checkpoint.stat().st_mtime_ns
    again = run_budget(tiny_budget(tables=("I",)), where, progress=False)
    assert stamps(work) == before and checkpoint.stat().st_mtime_ns == stamp
    scores = ("ar@1", "ar@5", "ar@10", "ar@20", "ar@1_by_condition")
    assert [{k: e[k] for k in scores} for e in again["payloads"]["I"]["table"]] == \
        [{k: e[k] for k in scores} for e in result["payloads"]["I"]["table"]]
    # A training-free model's scores are recomputed once the models' code has changed.
    floor = ws.floor / "scan_context_lidar-test" / "results.json"
    monkeypatch.setattr("einet.experiments.scores.code_fingerprint", lambda: "changed")
    run_budget(tiny_budget(tables=("I",)), where, progress=False)
    assert json.loads(floor.read_text())["model_code"] == "changed"
    monkeypatch.undo()
    # Changed settings for an existing run are refused instead of silently mixing them.
    faster = tiny_budget(tables=("I",), schedules={"ot": dict(preset="tiny", **ONE_STEP, weight_decay=0.1),
                                                    "cvtnet": dict(preset="tiny", **ONE_STEP)})
    with pytest.raises(EINetError, match="trained with other settings"):
        run_budget(faster, where, progress=False)

    # Another split written at the same path (other data, another config): the stored scores of the old one are
    # not reused, and a run trained on the old one is trained again.
    from einet.benchmark import SplitConfig, build
    from einet.benchmark.files import load_manifest
    from einet.experiments.rows import floor_scores

    old = json.loads(floor.read_text())["split_sha256"]
    build(str(ws.dataroot), ws.version, SplitConfig(protocol="paper", locations=(ws.location,)), ws.split)
    new = load_manifest(ws.split)["content_sha256"]
    assert new != old
    floor_scores(ws, "scan_context_lidar")
    assert json.loads(floor.read_text())["split_sha256"] == new  # scored again on the split that is there
    # The workspace puts its own split back (its config differs): the run, trained on neither, trains again.
    run = Run(ws.run("ot", 0))
    meta = json.loads((run.path / "run.json").read_text())
    (run.path / "run.json").write_text(json.dumps({**meta, "split_sha256": "0" * 64}))
    run_budget(tiny_budget(tables=("I",), rows={"I": ("ot",)}), where, progress=False)
    assert checkpoint.stat().st_mtime_ns != stamp
    assert json.loads((run.path / "run.json").read_text())["split_sha256"] == old


def test_every_budget_row_and_variant_resolves_and_builds():
    """A typo in a budget's rows or a variant's overrides would otherwise surface an hour into a run."""
    from einet.experiments.variants import VARIANTS, row
    from einet.models import config_fields, create_model

    for name, b in BUDGETS.items():
        for table, rows in b.rows.items():
            for r in (row(n, b) for n in rows):
                assert set(r.overrides) <= set(config_fields(r.model)), (name, table, r.name)
                if r.schedule["preset"] != "paper":  # paper presets load ImageNet weights (not in CI's cache)
                    assert sum(p.numel() for p in create_model(r.model, preset=r.schedule["preset"],
                                                               **r.overrides).parameters()) > 0
    for name in VARIANTS:
        r = row(name)
        assert sum(p.numel() for p in create_model(r.model, preset=r.schedule["preset"], **r.overrides)
                   .parameters()) > 0, name
    with pytest.raises(EINetError, match="unknown model or variant 'einet_huge'"):
        row("einet_huge")
    with pytest.raises(EINetError, match="unknown budget 'huge'"):
        budget("huge")
    with pytest.raises(EINetError, match=r"unknown table\(s\) \['V'\]"):
        budget("demo").with_tables(("I", "V"))


def test_experiments_cli_help_and_bad_input(capsys, tmp_path):
    with pytest.raises(SystemExit):
        main(["experiments", "--help"])
    out = capsys.readouterr().out
    assert "Table I" in out and "demo:" in out and "paper:" in out
    assert main(["experiments", "--budget", "demo", "--work", str(tmp_path), "--tables", "I,V"]) == 2
    assert "unknown table(s) ['V']" in capsys.readouterr().err
    assert main(["experiments", "--budget", "paper", "--work", str(tmp_path)]) == 2
    assert "--dataroot" in capsys.readouterr().err
    assert main(["experiments", "--budget", "demo", "--work", str(tmp_path), "--dataroot", str(tmp_path),
                 "--version", "v1.0-trainval"]) == 2
    assert "makes its own world" in capsys.readouterr().err
    assert main(["experiments", "--budget", "demo", "--work", str(tmp_path), "--override", "colum_pool=2"]) == 2
    assert "colum_pool" in capsys.readouterr().err
    assert not (tmp_path / "world").exists()  # refused before any work


def test_demo_world_is_the_small_worlds_boston_seaport():
    """The demo renders only the location its Table I uses, and the same drives as the full `small` world."""
    from einet.synth.generate import plan_world
    from einet.synth.presets import get_preset

    full, demo = plan_world(get_preset("small"), 0), plan_world(get_preset("small", **DEMO_WORLD), 0)
    assert budget("demo").tables == ("I",) and len(full) == 4 and len(demo) == 1  # Table I: boston-seaport alone

    def drives(logs):
        return [(log.date, [(s.name, s.sample_tokens) for s in log.scenes]) for log in logs]

    assert drives(demo[0][1]) == drives(full[0][1])


@pytest.mark.slow
def test_demo_pipeline_and_its_reuse(tmp_path, monkeypatch, capsys):
    demo = budget("demo")
    quick = {m: {**s, "steps_per_epoch": 1, "epochs": 1} for m, s in demo.schedules.items()}
    monkeypatch.setitem(BUDGETS, "demo", replace(demo, world="tiny", world_overrides={}, schedules=quick))
    assert main(["demo", "--out", str(tmp_path / "demo"), "--workers", "2", "--jobs", "1", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert all(f"| {m} |" in printed for m in ("ot", "lcpr", "einet", "einet_plus")) and "einet (untrained)" in printed
    assert all(f"{m} (training-free)" in printed for m in ("scan_context_lidar", "colour_layout_camera",
                                                           "handcrafted_fusion"))
    ws = Workspace(tmp_path / "demo")
    # the fusion models at the learning study's presets
    assert {m: Run(ws.run(m, 0)).info()["train"]["preset"] for m in ("ot", "lcpr", "einet", "einet_plus")} == {
        "ot": "tiny", "lcpr": "cpu", "einet": "cpu", "einet_plus": "cpu"}
    before = stamps(ws.root)
    assert main(["demo", "--out", str(tmp_path / "demo"), "--workers", "2", "--jobs", "1", "--quiet"]) == 0
    again = capsys.readouterr().out

    def table(text: str) -> str:  # what the demo prints, without the progress lines and the minutes
        return text[text.index("| method"):text.index("demo finished")]

    assert stamps(ws.root) == before and table(again) == table(printed)


@pytest.mark.slow
def test_paper_budget_method_lists_on_a_dataroot(tiny_world, tmp_path):
    """The paper budget on data it does not make (here the tiny world as --dataroot): its rows and order."""
    paper = budget("paper")
    quick = replace(paper, tables=("I", "II", "fig3"), protocol="strict", train=NO_VALIDATION,
                    cache_size=ImageSize(160, 96),  # EINet's tiny preset's: one cache for every row
                    schedules={m: dict(preset="tiny", **ONE_STEP) for m in paper.schedules})
    result = run_budget(quick, Where(tmp_path / "work", tmp_path / "report", tiny_world, jobs=1, workers=0),
                        progress=False)
    rows = [e["model"] for e in result["payloads"]["I"]["table"]]
    assert rows == ["netvlad", "mrnetvlad", "ot", "cvtnet", "adafusion", "lcpr", "einet", "einet_rl", "einet_rc"]
    assert [e["model"] for e in result["payloads"]["fig3"]["table"]] == ["adafusion", "lcpr", "einet"]
    assert not (tmp_path / "work" / "world").exists()  # the user's data, not a world of its own
