"""The learning benchmark's verdicts on its targets (the training itself is too long for the suite)."""

from pathlib import Path

import pytest

from einet.spec import ImageSize

from .conftest import import_benchmark


def row(model, ar1):
    return {"model": model, "ar@1": ar1}


def test_targets_compare_only_models_that_were_trained():
    learning = import_benchmark("learning")
    spread, targets = learning.check_targets([row("einet", [30, 31, 33]), row("einet_sum", [20, 28, 21])], 80.0)
    assert spread == {"einet": 3.0, "einet_sum": 8.0}
    assert targets["seed spread of AR@1 <= 3 points"] == {"einet": True, "einet_sum": False}
    assert targets["EINet above LCPR and OT"] == "not measured"  # a variant comparison: no LCPR, no OT
    assert targets["EINet at or above the training-free fusion"] is False
    _, targets = learning.check_targets([row("einet", [30]), row("einet_lr3e-4", [23])], 80.0)
    one_seed = "not measured (one seed)"
    assert targets["seed spread of AR@1 <= 3 points"] == {"einet": one_seed, "einet_lr3e-4": one_seed}
    table = [row("ot", [40, 41, 42]), row("lcpr", [20, 21, 22]), row("einet", [45, 44, 46]),
             row("einet_rl", [30, 30, 30]), row("einet_rc", [35, 35, 35])]
    _, targets = learning.check_targets(table, 44.0)
    assert targets["EINet above LCPR and OT"] is True
    assert targets["ablation order (EINet > EINet-rC > EINet-rL)"] == "einet > einet_rc > einet_rl"
    assert targets["EINet at or above the training-free fusion"] is True


def test_the_steps_comparison_compares_the_models_on_ots_schedule():
    learning = import_benchmark("learning")
    assert learning.schedule_of("einet_long")["epochs"] * learning.schedule_of("einet_long")["steps_per_epoch"] == (
        learning.SCHEDULES["ot"]["epochs"] * learning.SCHEDULES["ot"]["steps_per_epoch"])
    table = [row("ot", [40, 41, 42]), row("lcpr_long", [43, 43, 43]), row("einet", [45, 44, 46]),
             row("einet_long", [42, 42, 42]), row("einet_rl_long", [30, 30, 30])]
    _, targets = learning.check_targets(table, 80.0)
    assert targets["EINet above LCPR and OT"] is False  # einet_long's 42 against lcpr_long's 43, not einet's 45
    assert targets["ablation order (EINet > EINet-rC > EINet-rL)"] == "einet_long > einet_rl_long"
    table = [row("ot_xlong", [40, 41, 42]), row("lcpr_xlong", [43, 43, 43]), row("einet_xlong", [44, 45, 46])]
    _, targets = learning.check_targets(table, 80.0)
    assert targets["EINet above LCPR and OT"] is True  # twice OT's steps: the _xlong rows are compared


def test_each_row_gets_a_cache_at_its_models_working_resolution():
    from einet.models import create_model

    learning = import_benchmark("learning")
    height, width = learning.CACHE_SIZE
    # the benchmark's cache fits EINet
    assert create_model("einet", preset="cpu").input_spec.image == ImageSize(width, height)
    assert learning.cache_size_of("einet") == learning.cache_size_of("ot") == learning.CACHE_SIZE
    assert learning.cache_size_of("einet_96x64") == (64, 96)
    assert learning.cache_dir(Path("w"), (64, 96)).name == "cache-96x64"


def test_a_continued_row_shares_its_bases_schedule_up_to_the_bases_last_epoch():
    learning = import_benchmark("learning")
    for name, base in learning.CONTINUES.items():
        assert learning.model_of(name) == learning.model_of(base)
        longer, shorter = learning.schedule_of(name), learning.schedule_of(base)
        assert longer["epochs"] > shorter["epochs"]
        assert {**longer, "epochs": 0} == {**shorter, "epochs": 0}


def test_continuing_copies_the_bases_training_and_fills_its_last_validation(tmp_path):
    import json

    learning = import_benchmark("learning")
    base, run = tmp_path / "einet_long" / "seed0", tmp_path / "einet_xlong" / "seed0"
    (base / "checkpoints").mkdir(parents=True)
    (base / "checkpoints" / "epoch_002.json").write_text("{}")
    (base / "run.json").write_text('{"model": "einet"}')
    (base / "log.csv").write_text("epoch,loss,lr,seconds,val_ar@1,val_ar@5,val_ar@10,val_ar@20\n"
                                  "1,1.0,0.0001,10,20,40,50,60\n2,0.8,5e-05,10\n")
    run.parent.mkdir()
    with pytest.raises(SystemExit, match="einet_long"):
        learning.continue_from(base, run)  # a base that was never scored
    assert not run.exists()
    (base / "eval-val").mkdir()
    recall_at = {"1": 30.0, "5": 55.0, "10": 65.0, "20": 75.0}
    (base / "eval-val" / "results.json").write_text(json.dumps({"locations": {learning.LOCATION: {
        "recall_at": recall_at}}}))
    (base / "eval-test").mkdir()  # the base's scores are not the continued run's
    learning.continue_from(base, run)
    assert sorted(p.name for p in run.iterdir()) == ["checkpoints", "log.csv", "run.json"]
    assert (run / "checkpoints" / "epoch_002.json").is_file()
    rows = learning.read_log(run)
    assert [r["epoch"] for r in rows] == ["1", "2"]
    assert [float(rows[1][f"val_ar@{n}"]) for n in learning.NS] == [30.0, 55.0, 65.0, 75.0]
