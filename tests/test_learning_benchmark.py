"""The learning benchmark's verdicts on its targets (the training itself is too long for the suite)."""

from pathlib import Path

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


def test_each_row_gets_a_cache_at_its_models_working_resolution():
    from einet.models import create_model

    learning = import_benchmark("learning")
    height, width = learning.CACHE_SIZE
    assert create_model("einet", preset="cpu").image_size == (width, height)  # the benchmark's cache fits EINet
    assert learning.cache_size_of("einet") == learning.cache_size_of("ot") == learning.CACHE_SIZE
    assert learning.cache_size_of("einet_96x64") == (64, 96)
    assert learning.cache_dir(Path("w"), (64, 96)).name == "cache-96x64"
