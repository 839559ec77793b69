"""The learning study's rows, verdicts and continuation (the training itself is too long for the suite: its
results are docs/results/learning*.json, made by `einet study learning`)."""

import json

import pytest

from einet.errors import EINetError
from einet.experiments.budgets import CACHE_SIZE, SCHEDULES
from einet.experiments.config import TableConfig
from einet.experiments.rows import continue_from
from einet.experiments.table_report import check_targets, curve_figure, markdown
from einet.experiments.variants import CONTINUES, NS, row
from einet.experiments.workspace import Workspace
from einet.runs import Run
from einet.spec import ImageSize


def entry(model, ar1):
    return {"model": model, "ar@1": ar1}


def test_targets_compare_only_models_that_were_trained():
    spread, targets = check_targets([entry("einet", [30, 31, 33]), entry("einet_sum", [20, 28, 21])], 80.0)
    assert spread == {"einet": 3.0, "einet_sum": 8.0}
    assert targets["seed spread of AR@1 <= 3 points"] == {"einet": True, "einet_sum": False}
    assert targets["EINet above LCPR and OT"] == "not measured"  # a variant comparison: no LCPR, no OT
    assert targets["EINet at or above the training-free fusion"] is False
    _, targets = check_targets([entry("einet", [30]), entry("einet_lr3e-4", [23])], 80.0)
    one_seed = "not measured (one seed)"
    assert targets["seed spread of AR@1 <= 3 points"] == {"einet": one_seed, "einet_lr3e-4": one_seed}
    table = [entry("ot", [40, 41, 42]), entry("lcpr", [20, 21, 22]), entry("einet", [45, 44, 46]),
             entry("einet_rl", [30, 30, 30]), entry("einet_rc", [35, 35, 35])]
    _, targets = check_targets(table, 44.0)
    assert targets["EINet above LCPR and OT"] is True
    assert targets["ablation order (EINet > EINet-rC > EINet-rL)"] == "einet > einet_rc > einet_rl"
    assert targets["EINet at or above the training-free fusion"] is True
    assert targets["EINet+ above LCPR and OT"] == "not measured"
    _, targets = check_targets([*table, entry("einet_plus", [41, 43, 47])], 44.0)
    assert targets["EINet+ above LCPR and OT"] is True  # 43.7 against OT's 41
    assert targets["EINet+ seed spread of AR@1 <= 5 points"] is False  # 6 points
    assert targets["EINet+ at or above the training-free fusion"] is False


def test_a_row_whose_held_out_score_did_not_rise_is_named():
    def runs(*curves):
        return [{"seed": s, "steps": list(range(len(c))), "val_ar1": list(c)} for s, c in enumerate(curves)]

    curves = {"ot": runs([30, 40, 45], [32, 38, 44]), "lcpr": runs([30, 25, 28], [31, 33, 29]),
              "einet": runs([20], [22])}
    _, targets = check_targets([entry(m, [30, 31]) for m in curves], 80.0, curves)
    rose = targets["validation AR@1 higher at the last validation than at the first (mean over seeds)"]
    assert rose == {"ot": True, "lcpr": False, "einet": "not measured (one validation)"}
    _, targets = check_targets([entry("ot", [30, 31])], 80.0, {"ot": runs([], [])})  # a run without validation
    assert not any(name.startswith("validation AR@1") for name in targets)


def test_the_steps_comparison_compares_the_models_on_ots_schedule():
    assert row("einet_long").steps == row("ot").steps
    table = [entry("ot", [40, 41, 42]), entry("lcpr_long", [43, 43, 43]), entry("einet", [45, 44, 46]),
             entry("einet_long", [42, 42, 42]), entry("einet_rl_long", [30, 30, 30])]
    _, targets = check_targets(table, 80.0)
    assert targets["EINet above LCPR and OT"] is False  # einet_long's 42 against lcpr_long's 43, not einet's 45
    assert targets["ablation order (EINet > EINet-rC > EINet-rL)"] == "einet_long > einet_rl_long"
    table = [entry("ot_xlong", [40, 41, 42]), entry("lcpr_xlong", [43, 43, 43]), entry("einet_xlong", [44, 45, 46])]
    _, targets = check_targets(table, 80.0)
    assert targets["EINet above LCPR and OT"] is True  # twice OT's steps: the _xlong rows are compared


def test_each_row_gets_a_cache_at_its_models_working_resolution(tmp_path):
    from einet.models import create_model

    assert create_model("einet", preset="cpu").input_spec.image == CACHE_SIZE  # the study's cache fits EINet
    assert row("einet").cache_size == row("ot").cache_size == CACHE_SIZE
    assert row("einet_96x64").cache_size == ImageSize(96, 64)
    assert Workspace(tmp_path).cache(ImageSize(96, 64)).name == "cache-96x64"


def test_the_config_names_its_axes_and_refuses_unknown_rows():
    cfg = TableConfig(seeds=(0, 1), models=("ot", "einet_sum"), tag="loss")
    assert [r.name for r in cfg.rows] == ["ot", "einet_sum"] and cfg.name == "learning-loss"
    assert cfg.rows[1].overrides == {"depth_reduction": "sum", "reprojection_reduction": "sum"}
    with pytest.raises(EINetError, match="unknown model or variant 'einet_huge'"):
        TableConfig(models=("einet_huge",))
    with pytest.raises(EINetError, match="at least one seed"):
        TableConfig(seeds=())


def test_a_continued_row_shares_its_bases_schedule_up_to_the_bases_last_epoch():
    for name, base in CONTINUES.items():
        longer, shorter = row(name), row(base)
        assert (longer.model, longer.overrides) == (shorter.model, shorter.overrides)
        assert longer.schedule["epochs"] > shorter.schedule["epochs"]
        assert {**longer.schedule, "epochs": 0} == {**shorter.schedule, "epochs": 0}


def _fake_run(path, epoch: int = 2) -> Run:
    (path / "checkpoints").mkdir(parents=True)
    (path / "checkpoints" / f"epoch_{epoch:03d}.json").write_text("{}")
    (path / "checkpoints" / f"epoch_{epoch:03d}.safetensors").write_bytes(b"weights")
    (path / "run.json").write_text('{"format": "einet-run/2", "model": "einet"}')
    (path / "log.csv").write_text("epoch,loss,lr,seconds,val_ar@1,val_ar@5,val_ar@10,val_ar@20\n"
                                  "1,1.0,0.0001,10,20,40,50,60\n2,0.8,5e-05,10\n")
    return Run(path)


def test_continuing_forks_the_base_and_fills_its_last_validation(tmp_path):
    ws = Workspace(tmp_path)
    base = _fake_run(ws.run("einet_long", 0))
    dest = ws.run("einet_xlong", 0)
    dest.parent.mkdir(parents=True)
    with pytest.raises(EINetError, match="einet_long"):
        continue_from(base, dest, ws)  # a base that was never scored
    assert not dest.exists()
    recall_at = {"1": 30.0, "5": 55.0, "10": 65.0, "20": 75.0}
    scored = {"split": str(ws.split), "epoch": 2, "weights_sha256": base.weights_sha256(2),
              "locations": {"boston-seaport": {"recall_at": recall_at}}}
    base.eval_dir("val").mkdir()
    (base.eval_dir("val") / "results.json").write_text(json.dumps({**scored, "weights_sha256": "stale"}))
    with pytest.raises(EINetError, match="train and score that run first"):
        continue_from(base, dest, ws)  # scores of other weights are not the base's
    (base.eval_dir("val") / "results.json").write_text(json.dumps(scored))
    run = continue_from(base, dest, ws)
    assert sorted(p.name for p in run.path.iterdir()) == ["checkpoints", "log.csv", "run.json"]  # no eval-*
    assert run.epochs() == [2] and run.weights_sha256(2) == base.weights_sha256(2)
    rows = run.log()
    assert [r["epoch"] for r in rows] == ["1", "2"]
    assert [float(rows[1][f"val_ar@{n}"]) for n in NS] == [30.0, 55.0, 65.0, 75.0]


def test_the_committed_results_draw_and_tabulate(tmp_path):
    """docs/results/learning.json (what `make docs` draws) still has everything the report reads."""
    from pathlib import Path

    payload = json.loads((Path(__file__).resolve().parents[1] / "docs" / "results" / "learning.json").read_text())
    assert set(SCHEDULES) <= {e["model"] for e in payload["table"]}
    assert curve_figure(payload, tmp_path / "curves.png").stat().st_size > 10_000
    text = markdown(payload)
    assert "| ot | tiny |" in text and "handcrafted_fusion (training-free)" in text
    from einet.experiments import generalisation

    results = Path(__file__).resolve().parents[1] / "docs" / "results"
    zero_shot = json.loads((results / "generalisation.json").read_text())
    assert generalisation.figure(zero_shot, tmp_path / "table3.png").stat().st_size > 10_000
    table3 = generalisation.markdown(zero_shot)
    assert all(f"| {m} | " in table3 for m in zero_shot["summary"]) and "| SON (" in table3


@pytest.mark.slow
def test_the_study_runs_end_to_end_and_a_second_call_reuses_everything(tiny_world, tmp_path, monkeypatch):
    """The whole study on the tiny world with two-step schedules: OT, and OT continued by ot_xlong."""
    import shutil

    from einet.experiments import budgets, variants
    from einet.experiments.table import run_learning

    monkeypatch.setitem(budgets.SCHEDULES, "ot", dict(preset="tiny", epochs=2, steps_per_epoch=2, lr=1e-4, lr_step=2))
    monkeypatch.setitem(variants.VARIANTS, "ot_xlong", ("ot", {}, {"epochs": 3}))
    shutil.copytree(tiny_world, tmp_path / "work" / "world")  # found identical: not generated again
    cfg = TableConfig(seeds=(0,), models=("ot", "ot_xlong"), jobs=1, workers=0, world="tiny")
    payload = run_learning(tmp_path / "work", tmp_path / "report", cfg, progress=False)
    assert [e["model"] for e in payload["table"]] == ["ot", "ot_xlong"]
    curves = payload["curves"]
    assert curves["ot"][0]["steps"] == [2, 4] and curves["ot_xlong"][0]["steps"] == [2, 4, 6]
    assert curves["ot_xlong"][0]["val_ar1"][:2] == curves["ot"][0]["val_ar1"]  # the continued row's first epochs
    assert {p.name for p in (tmp_path / "report").iterdir()} == {"learning.json", "learning.md", "learning.png"}
    assert payload["machine"]["cpu_capability"] in {"DEFAULT", "AVX2", "AVX512", "NO AVX", "ZVECTOR", "VSX"}
    ws = Workspace(tmp_path / "work")
    from einet.runs import Run

    # Trained once (the last epoch not validated in the loop): its validation, scored after, completes the log.
    last = Run(ws.run("ot", 0)).log()[-1]
    assert last["epoch"] == "2" and float(last["val_ar@1"]) == curves["ot"][0]["val_ar1"][-1]
    stamps = {p: p.stat().st_mtime_ns for p in ws.root.rglob("results.json")}
    again = run_learning(tmp_path / "work", tmp_path / "report", cfg, progress=False)
    assert again["table"][0]["ar@1"] == payload["table"][0]["ar@1"]
    assert {p: p.stat().st_mtime_ns for p in ws.root.rglob("results.json")} == stamps  # nothing scored again
    from einet.experiments.learning.attribution import attribution

    swaps = attribution(ws, ("ot",), (0,), workers=0)
    assert swaps["runs"][0]["clean"] == payload["table"][0]["ar@1"][0]
    assert list(swaps["runs"][0]["swapped"]) == ["LiDAR range"]  # the one input OT reads
    assert (ws.run("ot", 0) / "eval-test-swap-lidar_range_range" / "results.json").is_file()
    stamps = {p: p.stat().st_mtime_ns for p in ws.root.rglob("results.json")}
    from einet.cli import main

    assert main(["study", "attribution", "--work", str(ws.root), "--models", "ot", "--seeds", "0"]) == 0
    assert json.loads((ws.root / "report" / "attribution.json").read_text()) == swaps  # the default --out: WORK/report
    assert {p: p.stat().st_mtime_ns for p in ws.root.rglob("results.json")} == stamps  # reused, not scored again
    # The paper's protocol (a query's own drive in the database) and Table III, by `einet experiments` at the
    # study's budget (here reduced to OT on the tiny world): the same run scores at least as high under the
    # paper's protocol, and is scored zero-shot on a world of the three Singapore locations (a micro one).
    from dataclasses import replace

    from einet.experiments.budgets import BUDGETS
    from einet.synth.presets import PRESETS

    monkeypatch.setitem(PRESETS, "medium-singapore", replace(
        PRESETS["medium-singapore"], logs_per_location=(4, 4, 4), scenes_per_location=(4, 4, 4), image_width=64,
        image_height=36, scene_seconds=6.0, vehicles_per_km=0.0, pedestrians_per_km=0.0))
    monkeypatch.setitem(BUDGETS, "study", replace(BUDGETS["study"], world="tiny", seeds=(0,),
                                                  rows={"I": ("ot",), "III": ("ot",), "protocol": ("ot",)}))
    command = ["experiments", "--budget", "study", "--work", str(ws.root), "--tables", "protocol,III", "--jobs", "1",
               "--workers", "0", "--quiet"]
    assert main(command) == 0
    leak = json.loads((ws.root / "report" / "protocol.json").read_text())
    assert leak["runs"][0]["strict"] == payload["table"][0]["ar@1"][0]
    assert json.loads((ws.root / "split-paper" / "manifest.json").read_text())["config"]["protocol"] == "paper"
    assert leak["floor"]["scan_context_lidar"]["paper"] > leak["floor"]["scan_context_lidar"]["strict"]
    assert (ws.run("ot", 0) / "eval-test-paper-protocol" / "results.json").is_file()
    assert set(leak["runs"][0]["paper_by_condition"]) == {"day", "night", "rain"}
    assert leak["runs"][0]["paper_by_condition"]["day"] is not None
    assert "| paper: day / night / rain |" in (ws.root / "report" / "protocol.md").read_text()
    zero_shot = json.loads((ws.root / "report" / "generalisation.json").read_text())
    assert zero_shot["runs"][0]["trained"] == payload["table"][0]["ar@1"][0]
    singapore = ["singapore-onenorth", "singapore-queenstown", "singapore-hollandvillage"]
    assert list(zero_shot["runs"][0]["locations"]) == singapore
    assert all(zero_shot["queries"][loc] > 0 for loc in singapore)
    split = json.loads((ws.root / "zero-shot" / "split" / "manifest.json").read_text())
    assert split["config"]["locations"] == singapore
    assert "| ot | " in (ws.root / "report" / "generalisation.md").read_text()
    assert (ws.run("ot", 0) / "eval-test-zero-shot" / "results.json").is_file()
    stamps = {p: p.stat().st_mtime_ns for p in ws.root.rglob("results.json")}
    assert main(command) == 0
    assert {p: p.stat().st_mtime_ns for p in ws.root.rglob("results.json")} == stamps  # reused, not scored again


def test_attribution_swaps_what_each_model_reads_and_tabulates_the_seeds(tmp_path, capsys):
    from einet.cli import main
    from einet.experiments.learning.attribution import SWAPS, columns, markdown
    from einet.models import create_model

    readable = {name: columns(create_model(name, preset="tiny")) for name in ("ot", "lcpr", "einet", "einet_rc",
                                                                                "einet_plus", "cvtnet", "adafusion")}
    assert readable == {"ot": ["LiDAR range"], "lcpr": ["LiDAR range", "images"],
                        "einet": ["LiDAR range", "pseudo range", "rendered colours"],  # images: the pseudo range
                        "einet_rc": ["LiDAR range", "pseudo range"],
                        "einet_plus": ["LiDAR range", "pseudo range", "rendered colours", "appearance path", "images"],
                        "cvtnet": ["LiDAR range + BEV layers"], "adafusion": ["images", "LiDAR occupancy"]}
    cells = {"clean": {"mean": 30.0, "min": 28.0, "max": 32.0}, "LiDAR range": {"mean": 1.0, "min": 0.5, "max": 1.5}}
    text = markdown({"seeds": [0, 1], "swaps": SWAPS, "summary": {"ot": cells}})
    assert "| ot | 30.0 [28.0, 32.0] | 1.0 [0.5, 1.5] | - | - | - | - | - | - |" in text
    assert main(["study", "attribution", "--work", str(tmp_path), "--models", "ot", "--seeds", "0"]) != 0
    assert "einet study learning" in capsys.readouterr().err  # the command that makes the missing run


def test_attribution_reports_of_two_calls_join_model_by_model():
    from einet.experiments.learning.attribution import joined, payload

    def run(model, seed, clean, swapped):
        return {"model": model, "seed": seed, "clean": clean, "swapped": {"LiDAR range": swapped}}

    first = payload([run("ot", 0, 40.0, 1.0), run("ot", 1, 50.0, 3.0), run("lcpr", 0, 30.0, 2.0),
                     run("lcpr", 1, 30.0, 2.0)], (0, 1))
    second = payload([run("lcpr", 0, 20.0, 0.0), run("lcpr", 1, 24.0, 1.0), run("einet", 0, 35.0, 0.5),
                      run("einet", 1, 33.0, 0.5)], (0, 1))
    both = joined(first, second)
    assert list(both["summary"]) == ["ot", "lcpr", "einet"]  # the earlier order, new models last
    assert both["summary"]["ot"]["clean"] == {"mean": 45.0, "min": 40.0, "max": 50.0}  # kept from the first
    assert both["summary"]["lcpr"]["clean"]["mean"] == 22.0  # the second call's rows replace the first's
    assert len(both["runs"]) == 6
    assert joined(None, second) == second
    assert joined(payload(first["runs"][:1], (0,)), second) == second  # other seeds: no join


def test_stored_scores_are_found_by_the_splits_content_however_its_path_is_spelled(tmp_path, monkeypatch):
    import hashlib

    from einet.benchmark.files import FORMAT
    from einet.experiments.scores import reusable

    split = tmp_path / "work" / "split"
    split.mkdir(parents=True)
    empty = hashlib.sha256().hexdigest()  # the content hash of a split without locations
    (split / "manifest.json").write_text(json.dumps({"format": FORMAT, "locations": {}, "content_sha256": empty}))
    out = tmp_path / "eval"
    out.mkdir()
    result = {"split": str(split), "split_sha256": empty, "epoch": 3,
              "locations": {"boston-seaport": {"recall_at": {"1": 30.0}}}}
    (out / "results.json").write_text(json.dumps(result))
    monkeypatch.chdir(tmp_path)
    assert reusable(out, "work/split", (1,), {"epoch": 3}) == result
    assert reusable(out, "work/split", (1,), {"epoch": 4}) is None  # other weights
    assert reusable(out, "other/split", (1,), {"epoch": 3}) is None
    # Stored with a path relative to one folder, read from another (a study run from a git worktree).
    (out / "results.json").write_text(json.dumps({**result, "split": "work/split"}))
    monkeypatch.chdir(split)
    assert reusable(out, ".", (1,), {"epoch": 3})["epoch"] == 3
    monkeypatch.chdir(tmp_path)
    (out / "results.json").write_text(json.dumps({**result, "split_sha256": "0" * 64}))
    assert reusable(out, "work/split", (1,), {"epoch": 3}) is None  # the split was rebuilt in place since


def test_the_self_supervised_scheme_has_runs_floor_and_report_of_its_own(tiny_world, tmp_path, monkeypatch):
    """`--scheme self-supervised` (Fig. 3): the rows train on the self-supervised split, into runs and a floor
    beside the supervised ones, scored at AR@1..25; the report is learning-self-supervised with the curve."""
    import shutil

    from einet.benchmark.files import load_manifest
    from einet.experiments import budgets
    from einet.experiments.table import run_learning

    monkeypatch.setitem(budgets.SCHEDULES, "ot", dict(preset="tiny", epochs=2, steps_per_epoch=2, lr=1e-4, lr_step=2))
    shutil.copytree(tiny_world, tmp_path / "work" / "world")
    cfg = TableConfig(seeds=(0,), models=("ot",), jobs=1, workers=0, world="tiny", scheme="self-supervised")
    payload = run_learning(tmp_path / "work", tmp_path / "report", cfg, progress=False)
    ws = Workspace(tmp_path / "work", "self-supervised")
    assert load_manifest(ws.split)["config"]["scheme"] == "self-supervised"
    assert not (tmp_path / "work" / "runs").exists() and (ws.run("ot", 0) / "run.json").is_file()
    assert json.loads((ws.run("ot", 0) / "run.json").read_text())["split"] == str(ws.split.resolve())
    curves = payload["recall_curves"]
    assert curves["ns"] == list(range(1, 26)) and len(curves["rows"]["ot"][0]) == 25
    assert all(a <= b for a, b in zip(curves["rows"]["ot"][0], curves["rows"]["ot"][0][1:]))  # AR@N grows with N
    assert curves["rows"]["ot"][0][0] == payload["table"][0]["ar@1"][0]
    assert (ws.floor / "scan_context_lidar-test" / "results.json").is_file()
    assert payload["curves"] == {}  # the self-supervised split has no validation queries: no learning curve
    assert {p.name for p in (tmp_path / "report").iterdir()} == {
        "learning-self-supervised.json", "learning-self-supervised.md", "learning-self-supervised-recall.png"}
    assert "Learning study (self-supervised)" in (tmp_path / "report" / "learning-self-supervised.md").read_text()
    with pytest.raises(EINetError, match="scheme"):
        TableConfig(scheme="unsupervised")
    # AR@1 per test drive (`einet study logs`): the drives' queries weighted back give the total.
    from einet.experiments.learning.logs import descriptors_of, gap_draws, per_log, spread_by_condition

    rows = per_log(ws, descriptors_of(ws, "scan_context_lidar", 0))
    total = json.loads((ws.floor / "scan_context_lidar-test" / "results.json").read_text())
    location = total["locations"]["boston-seaport"]
    assert sum(r["queries"] for r in rows) == location["queries"] and len(rows) > 1
    weighted = sum(r["queries"] * r["ar@1"] for r in rows) / location["queries"]
    assert weighted == pytest.approx(location["recall_at"]["1"])
    assert [r["date"] for r in rows] == sorted(r["date"] for r in rows)
    assert sum(s["logs"] for s in spread_by_condition(rows).values()) == len(rows)
    if len({r["condition"] for r in rows}) > 1:  # a condition's gap, as measured, is one of its draws
        condition = next(r["condition"] for r in rows if r["condition"] != "day")
        draws = gap_draws(rows, condition)
        assert draws["draws"] >= 1 and draws["of"] == sum(r["condition"] in ("day", condition) for r in rows)
    with pytest.raises(EINetError, match="einet study learning"):
        descriptors_of(ws, "einet", 0)  # a row never trained here


def test_a_conditions_gap_is_read_against_every_choice_of_as_many_drives():
    from einet.experiments.learning.logs import gap_draws

    rows = [{"condition": c, "queries": 10, "ar@1": a}
            for c, a in [("night", 20.0), ("day", 80.0), ("day", 60.0), ("day", 40.0), ("rain", 0.0)]]
    draws = gap_draws(rows, "night")
    assert (draws["draws"], draws["of"], draws["drives"]) == (4, 4, 1)  # the rain drive is not drawn
    assert draws["measured"] == pytest.approx(60 - 20)
    gaps = [(200 - a) / 3 - a for a in (20, 80, 60, 40)]  # each drive as the night one against the other three
    assert draws["mean"] == pytest.approx(sum(gaps) / 4)
    assert draws["share_within"] == pytest.approx(sum(abs(g) <= 5 for g in gaps) / 4)
    assert draws["share_above"] == pytest.approx(sum(g > 5 for g in gaps) / 4)
    assert gap_draws(rows, "fog") == {} and gap_draws(rows[:1], "night") == {}
    # Too many choices to list (10 of 40 drives): a seeded sample of MAX_DRAWS, the same on every call.
    from einet.experiments.learning import logs

    many = [{"condition": "night" if i < 10 else "day", "queries": 10, "ar@1": float(i)} for i in range(40)]
    sampled = gap_draws(many, "night")
    assert sampled["draws"] == logs.MAX_DRAWS and sampled == gap_draws(many, "night")
    assert sampled["measured"] == pytest.approx(sum(range(10, 40)) / 30 - sum(range(10)) / 10)
