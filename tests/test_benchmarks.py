"""benchmarks/ holds speed and memory against a reference, on one harness: every script is run by run_all,
imports no other script but the harness, and its committed result follows the harness's schema."""

import json
from pathlib import Path

from .conftest import import_benchmark

FOLDER = Path(__file__).resolve().parents[1] / "benchmarks"


def test_run_all_runs_every_benchmark_and_refuses_unknown_names(capsys):
    run_all = import_benchmark("run_all")
    scripts = {p.stem for p in FOLDER.glob("*.py")} - {"harness", "run_all"}
    assert set(run_all.BENCHMARKS) == scripts
    try:
        run_all.main(["--only", "no_such_benchmark"])
    except SystemExit as exit_:
        assert exit_.code == 2
    assert "unknown benchmark(s) ['no_such_benchmark']" in capsys.readouterr().err


def test_scripts_share_the_harness_and_nothing_else():
    scripts = {p.stem for p in FOLDER.glob("*.py")}
    for path in FOLDER.glob("*.py"):
        text = path.read_text()
        assert "sys.path" not in text, path.name
        imported = {line.split()[1] for line in text.splitlines() if line.startswith(("from ", "import "))}
        assert imported & scripts <= {"harness", "preprocess_end_to_end"}, path.name  # the latter: its world


def test_committed_results_follow_the_schema():
    harness = import_benchmark("harness")
    for path in sorted((FOLDER / "results").glob("*.json")):
        result = json.loads(path.read_text())
        assert result["schema"] == harness.SCHEMA and result["benchmark"] == path.stem, path.name
        assert set(harness.MACHINE_KEYS) <= set(result["machine"]), path.name
        assert (FOLDER / f"{path.stem}.py").is_file(), f"{path.name}: no benchmark of that name"


def test_timing_counts_each_call_after_the_warm_up():
    harness = import_benchmark("harness")
    calls, syncs = [], []
    times = harness.timed(lambda: calls.append(1), repeat=3, warmup=2, sync=lambda: syncs.append(1))
    assert len(calls) == 5 and len(times) == 3 and len(syncs) == 6  # synchronised before and after each timed call
    with harness.stopwatch() as clock:
        sum(range(1000))
    assert clock["seconds"] > 0
