"""Test AR@1 per drive (`einet study logs`): how much of a condition's AR@1 is which drives it has.

The test queries come from a few drives (the medium world's test set holds 18 logs: 13 by day, 2 at night, 3 in
rain), and a drive's own streets, traffic and parked cars move its AR@1 far more than its light: a night
scan is byte for byte the scan the same drive gives by day (tests/test_conditions.py), yet scan context's
day logs alone range over tens of points. A condition's AR@1 is then read against the spread of its logs, and,
for a descriptor whose input the condition leaves unchanged (a LiDAR one at night), against the draws: which
drives were driven at night is then a draw, every other choice of as many drives is as likely, and the gap
over those choices (`gap_draws`) is the scale the measured gap is read against.
The scores are computed from the descriptors a study already wrote (RUN/eval-test, WORK/floor/NAME-test).
"""

from __future__ import annotations

from itertools import combinations
from math import comb
from pathlib import Path

import numpy as np

from ...benchmark.evaluate import load_descriptors
from ...benchmark.files import load_set
from ...benchmark.metrics import evaluate_descriptors
from ...errors import EINetError
from ...evaluate.run import Evaluation
from ...nuscenes import CONDITIONS, NuScenesReader
from ...runs import Run
from ..budgets import FLOOR
from ..workspace import Workspace


def descriptors_of(ws: Workspace, name: str, seed: int) -> Path:
    """The test descriptors of a training-free descriptor (WORK/floor) or of a row's run of `seed`."""
    path = ws.floor / f"{name}-test" / "descriptors.npz" if name in FLOOR else \
        Run(ws.run(name, seed)).eval_dir(Evaluation("test").folder()) / "descriptors.npz"
    if not path.is_file():
        raise EINetError(f"{path}: not there; run `einet study learning --work {ws.root}` for {name!r} first")
    return path


def per_log(ws: Workspace, descriptors: Path) -> list[dict]:
    """One row per test drive, by date: its log token, condition, date, queries and AR@1."""
    table = load_descriptors(descriptors)  # token -> descriptor
    db, test = load_set(ws.split, ws.location, "database"), load_set(ws.split, ws.location, "test")
    missing = next((t for t in [*db.tokens, *test.tokens] if t not in table), None)
    if missing is not None:
        raise EINetError(f"{descriptors}: no descriptor of split token {missing!r} (of another split?)")
    frames = {f.sample_token: f for f in NuScenesReader(ws.dataroot, ws.version).frames()}
    logs = [frames[t].log_token for t in test.tokens]
    # AR@1 per drive: evaluate_descriptors' per-group scores, grouped by log instead of by condition.
    result = evaluate_descriptors(np.stack([table[t] for t in db.tokens]), np.stack([table[t] for t in test.tokens]),
                                  test.ground_truth, (1,), conditions=logs)
    first = {log: frames[t] for t, log in reversed(list(zip(test.tokens, logs)))}
    rows = [{"log": log, "condition": first[log].condition, "date": first[log].date, "queries": queries,
             "ar@1": float(recall[1])} for log, (queries, recall) in result.by_condition.items()]
    return sorted(rows, key=lambda r: r["date"])


def spread_by_condition(rows: list[dict]) -> dict:
    """condition -> {logs, mean over its logs, min, max} of the drives' AR@1."""
    out = {}
    for condition in CONDITIONS:
        values = [r["ar@1"] for r in rows if r["condition"] == condition]
        if values:
            out[condition] = {"logs": len(values), "mean_of_logs": float(np.mean(values)),
                              "min": float(np.min(values)), "max": float(np.max(values))}
    return out


MAX_DRAWS = 20000  # beyond this many choices of drives, a seeded sample of them


def gap_draws(rows: list[dict], condition: str = "night", reference: str = "day", within: float = 5.0) -> dict:
    """The AR@1 gap (`reference` minus `condition`, each pooled over its drives' queries) as measured, and over
    every choice of as many drives among both conditions' drives (a seeded sample of MAX_DRAWS where there are
    more): the choices' count, their mean gap, the share of them within `within` points and above it. Empty
    where either condition has no drive."""
    pool = [r for r in rows if r["condition"] in (condition, reference)]
    chosen = tuple(i for i, r in enumerate(pool) if r["condition"] == condition)
    if not chosen or len(chosen) == len(pool):
        return {}
    counts = np.array([r["queries"] for r in pool])
    hits = np.array([r["ar@1"] for r in pool]) * counts / 100

    def gap(group) -> float:
        inside = np.isin(np.arange(len(pool)), group)
        return float(100 * (hits[~inside].sum() / counts[~inside].sum() - hits[inside].sum() / counts[inside].sum()))

    k = len(chosen)
    if comb(len(pool), k) <= MAX_DRAWS:
        choices = combinations(range(len(pool)), k)
    else:
        rng = np.random.default_rng(0)
        choices = (rng.choice(len(pool), k, replace=False) for _ in range(MAX_DRAWS))
    gaps = np.array([gap(list(c)) for c in choices])
    return {"condition": condition, "reference": reference, "drives": k, "of": len(pool), "measured": gap(chosen),
            "draws": len(gaps), "mean": float(gaps.mean()), "within": within,
            "share_within": float(np.mean(np.abs(gaps) <= within)), "share_above": float(np.mean(gaps > within))}


def markdown(name: str, rows: list[dict]) -> str:
    lines = [f"{name}: test AR@1 (%) per drive", "", "| date | log | condition | queries | AR@1 |",
             "|---|---|---|---|---|"]
    lines += [f"| {r['date']} | {r['log'][:8]} | {r['condition']} | {r['queries']} | {r['ar@1']:.1f} |" for r in rows]
    lines += ["", "| condition | logs | mean of logs | min | max |", "|---|---|---|---|---|"]
    lines += [f"| {c} | {s['logs']} | {s['mean_of_logs']:.1f} | {s['min']:.1f} | {s['max']:.1f} |"
              for c, s in spread_by_condition(rows).items()]
    for condition in ("night", "rain"):
        d = gap_draws(rows, condition)
        if d:
            lines += ["", f"{d['reference']} minus {condition} AR@1: {d['measured']:.1f} ({d['drives']} {condition} "
                      f"drives of {d['of']}); with any {d['drives']} of those drives as the {condition} ones "
                      f"({d['draws']} choices): mean {d['mean']:.1f}, within {d['within']:g} points in "
                      f"{100 * d['share_within']:.0f} %, above it in {100 * d['share_above']:.0f} % (a draw only "
                      f"where the {condition} leaves the descriptor's input unchanged)"]
    return "\n".join(lines) + "\n"
