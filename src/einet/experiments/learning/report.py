"""The learning study's report: the table of test AR@N over seeds, the verdicts on its targets, the learning
curves. Everything is computed from the payload (learning*.json), so a figure can be drawn again from a
committed result alone (`make docs`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...io import write_bytes, write_json
from ...nuscenes import CONDITIONS
from ...synth import GENERATOR_VERSION
from .config import FLOOR, LOCATION, NS, SCHEDULES, LearningConfig, scored_ns
from .runs import condition_recall, recall


def summarise(cfg: LearningConfig, done: dict, floor: dict) -> dict:
    """The payload of a finished study: done[(row, seed)] from `one_run`, floor[name] from `floor_scores`."""
    table = []
    for r in cfg.rows:
        ar = {n: [recall(done[r.name, s]["test"], n) for s in cfg.seeds] for n in NS}
        table.append({"model": r.name, "overrides": r.overrides, "preset": r.schedule["preset"], "steps": r.steps,
                      "warmup_steps": r.schedule.get("warmup_steps", 0),
                      "train_minutes": float(np.mean([done[r.name, s]["train_minutes"] for s in cfg.seeds])),
                      "run_minutes_this_invocation": [done[r.name, s]["minutes_this_invocation"] for s in cfg.seeds],
                      **{f"ar@{n}": ar[n] for n in NS},
                      "ar@1_by_condition": {c: [condition_recall(done[r.name, s]["test"], c) for s in cfg.seeds]
                                            for c in CONDITIONS}})
    curves = {r.name: [{k: done[r.name, s][k] for k in ("seed", "steps", "val_ar1")} for s in cfg.seeds]
              for r in cfg.rows}
    spread, targets = check_targets(table, recall(floor["handcrafted_fusion"]["test"], 1))
    queries = floor[FLOOR[0]]["test"]["locations"][LOCATION]
    curve_ns = scored_ns(cfg.scheme)
    # Fig. 3's test AR@N against N, per row and seed (and the floor's), where the scheme scores a curve.
    recall_curves = {} if curve_ns == NS else {
        "ns": list(curve_ns),
        "rows": {r.name: [[recall(done[r.name, s]["test"], n) for n in curve_ns] for s in cfg.seeds] for r in cfg.rows},
        "floor": {name: [recall(floor[name]["test"], n) for n in curve_ns] for name in FLOOR}}
    extra = {"recall_curves": recall_curves} if recall_curves else {}
    return {"seeds": list(cfg.seeds), "scheme": cfg.scheme, **extra,
            "schedules": {r.name: r.schedule for r in cfg.rows}, "table": table,
            "curves": curves if any(c["val_ar1"] for runs in curves.values() for c in runs) else {},
            "floor": {f"{n}/{q}": {str(k): recall(res, k) for k in NS}
                                        for n, sets in floor.items() for q, res in sets.items()},
            "floor_by_condition": {n: {c: condition_recall(sets["test"], c) for c in CONDITIONS}
                                   for n, sets in floor.items()},
            "queries": {k: queries[k] for k in ("queries", "queries_without_ground_truth")},
            "queries_by_condition": {c: v["queries"] for c, v in queries.get("by_condition", {}).items()},
            "world": {"preset": cfg.world, "generator": GENERATOR_VERSION},
            "spread_ar1": spread, "targets": targets}


def compared_rows(table: list[dict]) -> dict[str, dict]:
    """The row the targets compare for each model: its longest schedule in the table (`_xlong`, twice OT's
    steps; `_long`, OT's; else its own), so that a steps comparison compares every model on the same steps."""
    rows = {e["model"]: e for e in table}
    picked = {m: next((rows[r] for r in (f"{m}_xlong", f"{m}_long", m) if r in rows), None) for m in SCHEDULES}
    return {m: e for m, e in picked.items() if e is not None}


def check_targets(table: list[dict], fusion: float) -> tuple[dict, dict]:
    """The targets on the table's test AR@1 (seed spread = max - min); "not measured" where a model they
    compare is not in the table."""
    spread = {e["model"]: float(np.max(e["ar@1"]) - np.min(e["ar@1"])) for e in table}
    rows = compared_rows(table)
    mean1 = {m: float(np.mean(e["ar@1"])) for m, e in rows.items()}
    targets = {
        # One seed has no spread to judge: "not measured", not a pass.
        "seed spread of AR@1 <= 3 points": {e["model"]: spread[e["model"]] <= 3 if len(e["ar@1"]) > 1
                                            else "not measured (one seed)" for e in table},
        "EINet above LCPR and OT": (mean1["einet"] > max(mean1["lcpr"], mean1["ot"])
                                    if {"einet", "lcpr", "ot"} <= set(mean1) else "not measured"),
        "ablation order (EINet > EINet-rC > EINet-rL)": " > ".join(rows[m]["model"] for m in sorted(
            (m for m in ("einet", "einet_rc", "einet_rl") if m in mean1), key=lambda m: -mean1[m])),
        "EINet at or above the training-free fusion": mean1["einet"] >= fusion if "einet" in mean1 else "not measured",
        "EINet+ above LCPR and OT": (mean1["einet_plus"] > max(mean1["lcpr"], mean1["ot"])
                                     if {"einet_plus", "lcpr", "ot"} <= set(mean1) else "not measured"),
        "EINet+ seed spread of AR@1 <= 5 points": (spread[rows["einet_plus"]["model"]] <= 5
                                                   if "einet_plus" in rows and len(rows["einet_plus"]["ar@1"]) > 1
                                                   else "not measured"),
        "EINet+ at or above the training-free fusion": (mean1["einet_plus"] >= fusion if "einet_plus" in mean1
                                                         else "not measured"),
    }
    return spread, targets


def markdown(payload: dict) -> str:
    """The table (mean ± std over seeds) with the training-free rows, and the verdicts."""
    seeds = payload["seeds"]

    def cell(values: list[float]) -> str:
        return f"{np.mean(values):.1f} ± {np.std(values, ddof=1):.1f}" if len(values) > 1 else f"{values[0]:.1f}"

    def by(values) -> str:  # AR@1 of one condition's queries over seeds; "-" where none were scored
        values = [v for v in (values or []) if v is not None]
        return cell(values) if values else "-"

    header = ["method", "preset", "steps (warm-up + tuples)", "train min", *[f"AR@{n}" for n in NS],
              *[f"AR@1 {c}" for c in CONDITIONS]]
    rows = [[e["model"], e["preset"], f"{e['warmup_steps']} + {e['steps']}" if e["warmup_steps"] else e["steps"],
             f"{e['train_minutes']:.1f}", *[cell(e[f"ar@{n}"]) for n in NS],
             *[by(e.get("ar@1_by_condition", {}).get(c)) for c in CONDITIONS]] for e in payload["table"]]
    rows += [[f"{name} (training-free)", "", "", "", *[f"{payload['floor'][f'{name}/test'][str(n)]:.1f}" for n in NS],
              *[by([payload.get("floor_by_condition", {}).get(name, {}).get(c)]) for c in CONDITIONS]]
             for name in FLOOR]
    over = "mean ± std over seeds" if len(seeds) > 1 else "seed"
    q = payload.get("queries")  # absent from results made before the study recorded it
    counted = f"{q['queries']} test queries of {LOCATION} ({q['queries_without_ground_truth']} without a " \
              "database frame within 9 m)" if q else f"the test queries of {LOCATION}"
    world = payload.get("world")
    made = f"; world `{world['preset']}`, generator {world['generator']}" if world else ""
    scheme = payload.get("scheme", "supervised")
    title = f"Learning study ({scheme}): test AR@N (%), {over} {seeds}; {counted}{made}"
    lines = [title, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(str, r)) + " |" for r in rows]
    lines += ["", *[f"- {name}: {value}" for name, value in payload["targets"].items()]]
    return "\n".join(lines) + "\n"


def curve_figure(payload: dict, out: Path) -> Path:
    """Validation AR@1 against training steps per row (mean over seeds, min-max band), the floor as lines."""
    from ...io.figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for colour, (model, runs) in zip(colours, payload["curves"].items()):
        steps = np.array(runs[0]["steps"])
        values = np.array([r["val_ar1"] for r in runs])
        label = f"{model} (mean of {len(runs)} seeds)" if len(runs) > 1 else f"{model} (seed {runs[0]['seed']})"
        ax.plot(steps, values.mean(0), color=colour, marker="o", label=label)
        ax.fill_between(steps, values.min(0), values.max(0), color=colour, alpha=0.2)
    for style, name in zip(("--", ":", "-."), FLOOR):
        ax.axhline(payload["floor"][f"{name}/val"]["1"], color="grey", linestyle=style, label=f"{name} (training-free)")
    ax.set_xlabel("training steps (tuples of 1 query + 2 positives + 4 negatives)")
    ax.set_ylabel("validation AR@1 (%)")
    ax.set_title(f"Learning curves: medium world, {LOCATION}, strict protocol\n(band: min-max over seeds)", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))  # beside the axes: no curve hidden
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out, dpi=100)


def recall_figure(payload: dict, out: Path) -> Path:
    """Fig. 3: test AR@N against N per row (mean over seeds, min-max band), the floor as grey lines."""
    from ...io.figures import pyplot, save_figure

    curves = payload["recall_curves"]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8.5, 4.5))
    ns = np.array(curves["ns"])
    for model, runs in curves["rows"].items():
        values = np.array(runs)
        line, = ax.plot(ns, values.mean(0), marker=".", label=f"{model} (mean of {len(runs)} seeds)")
        ax.fill_between(ns, values.min(0), values.max(0), color=line.get_color(), alpha=0.2)
    for style, (name, values) in zip(("--", ":", "-."), curves["floor"].items()):
        ax.plot(ns, values, color="grey", linestyle=style, label=f"{name} (training-free)")
    ax.set_xlabel("N")
    ax.set_ylabel("test AR@N (%)")
    ax.set_title(f"Fig. 3: {payload.get('scheme', 'self-supervised')} scheme, medium world, {LOCATION}, strict "
                 "protocol\n(band: min-max over seeds)", fontsize=10)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out, dpi=100)


def figures(payload: dict, out: Path, name: str) -> list[Path]:
    """OUT/NAME.png (the learning curves, where the split validates) and, for a scheme scored at AR@1..25,
    OUT/NAME-recall.png (Fig. 3)."""
    drawn = [curve_figure(payload, Path(out) / f"{name}.png")] if payload["curves"] else []
    if "recall_curves" in payload:
        drawn.append(recall_figure(payload, Path(out) / f"{name}-recall.png"))
    return drawn


def write_report(payload: dict, out: Path, name: str) -> list[Path]:
    """OUT/NAME.json, NAME.md and the figures."""
    out = Path(out)
    write_json(out / f"{name}.json", payload)
    write_bytes(out / f"{name}.md", markdown(payload).encode())
    return [out / f"{name}.json", out / f"{name}.md", *figures(payload, out, name)]
