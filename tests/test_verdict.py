"""`einet study verdict`: each of the paper's claims holds, fails or lies inside the seed spread, from results."""

import json

from einet.cli import main
from einet.experiments.verdict import PAPER_TABLE1, order, verdicts


def table(values: dict) -> dict:
    return {"table": [{"model": m, "ar@1": v} for m, v in values.items()]}


def test_an_order_holds_only_when_the_seed_ranges_part():
    assert order([50, 52, 51], [40, 45, 44]) == "holds"
    assert order([40, 45, 44], [50, 52, 51]) == "fails"
    assert order([50, 52, 41], [40, 45, 44]) == "inside the seed spread"  # means apart, ranges overlap


def test_the_verdicts_read_the_table_the_curve_and_the_runtime():
    ranked = sorted(PAPER_TABLE1, key=lambda m: -PAPER_TABLE1[m])
    paper_order = table({m: [90 - 5 * i, 91 - 5 * i] for i, m in enumerate(ranked)} |
                        {"einet_rc": [80, 81], "einet_rl": [70, 71]})
    curves = {"recall_curves": {"ns": [1, 2], "rows": {"einet": [[60, 70], [62, 71]], "lcpr": [[50, 65], [52, 66]],
                                                          "adafusion": [[40, 66], [41, 67]]}}}
    runtime = {"device": "cpu", "preset": "paper", "runs": {"fp32": {
        "image encoder": 30.0, "image decoder (CVT + decoder)": 90.0, "pseudo depth -> range image": 200.0,
        "OT-C": 5.0, "OT-L": 4.0, "cross-modal transformer": 6.0, "total": 335.0}}}
    rows = {r["claim"].split(" (")[0]: r["verdict"] for r in verdicts(paper_order, curves, runtime)}
    assert rows["supervised ranking"] == "holds" and rows["EINet above every baseline"] == "holds"
    assert rows["ablation"] == "holds"
    assert rows["self-supervised"] == "inside the seed spread"  # AdaFusion above LCPR at N = 2
    assert rows["runtime"] == "holds"  # the transform is slower, but is not one of the five modules
    assert rows["generalisation"] == "not measured"
    locations = ("singapore-onenorth", "singapore-queenstown")

    def zero_shot(scores):  # model -> per-seed AR@1 on each unseen location
        return {"summary": {m: {"trained": {"per_seed": [0.0]}, **{loc: {"per_seed": v, "mean": sum(v) / len(v)}
                                                                   for loc in locations}} for m, v in scores.items()}}

    ranked_zero_shot = zero_shot({"einet": [70, 72], "lcpr": [60, 61], "adafusion": [50, 52]})
    row = verdicts(paper_order, curves, runtime, ranked_zero_shot)[4]
    assert row["verdict"] == "holds" and "SON: einet 71.0, lcpr 60.5, adafusion 51.0" in row["measured"]
    lcpr_first = zero_shot({"einet": [40, 41], "lcpr": [60, 61], "adafusion": [50, 52]})
    assert verdicts(paper_order, curves, runtime, lcpr_first)[4]["verdict"] == "fails"
    swapped = table({**{m: v for m, v in zip(ranked, [[30, 31]] + [[90 - 5 * i, 91 - 5 * i] for i in range(1, 7)])}})
    rows = {r["claim"].split(" (")[0]: r["verdict"] for r in verdicts(swapped, None, None)}
    assert rows["EINet above every baseline"] == "fails" and rows["supervised ranking"] == "fails"
    assert rows["ablation"] == rows["self-supervised"] == rows["runtime"] == "not measured"


def test_the_command_writes_the_table_beside_the_results(tmp_path, capsys):
    (tmp_path / "learning.json").write_text(json.dumps(table({"einet": [30.0, 32.0], "ot": [45.0, 50.0]})))
    assert main(["study", "verdict", "--results", str(tmp_path), "--runtime", str(tmp_path / "none.json")]) == 0
    text = (tmp_path / "verdict.md").read_text()
    assert "| EINet above every baseline (Table I) |" in text and "| fails |" in text
    assert "not measured" in capsys.readouterr().out
