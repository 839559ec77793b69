"""A table's report (Tables I and II, Fig. 3, a variant comparison): the table of test AR@N over seeds, the
verdicts on its targets, the learning curves. Everything is computed from the payload (learning*.json), so a
figure can be drawn again from a committed result alone (`make docs`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import write_bytes, write_json
from ..nuscenes import CONDITIONS
from ..synth import GENERATOR_VERSION
from .budgets import SCHEDULES
from .config import TableConfig
from .rows import condition_recall as _condition_recall
from .rows import recall as _recall
from .variants import NS, scored_ns
from .workspace import Workspace


def summarise(cfg: TableConfig, ws: Workspace, found: dict) -> dict:
    """The payload of a finished table: found["runs"][(row, seed)] from `one_run`, found["floor"][name] from
    `floor_scores`, found["untrained"][row] from `init_scores`."""
    done, loc = found["runs"], ws.location
    # In the budget's order, not the order the pool finished them in (the report must not depend on timing).
    floor = {name: found["floor"][name] for name in cfg.budget.floor if name in found["floor"]}

    def recall(result: dict, n: int) -> float:
        return _recall(result, n, loc)

    def condition_recall(result: dict, c: str) -> float | None:
        return _condition_recall(result, c, location=loc)

    table = []
    for r in cfg.rows:
        ar = {n: [recall(done[r.name, s]["test"], n) for s in cfg.seeds] for n in NS}
        table.append({"model": r.name, "overrides": r.overrides, "preset": r.schedule["preset"], "steps": r.steps,
                      "epochs": r.schedule.get("epochs"),
                      "warmup_steps": r.schedule.get("warmup_steps", 0),
                      "train_minutes": float(np.mean([done[r.name, s]["train_minutes"] for s in cfg.seeds])),
                      "run_minutes_this_invocation": [done[r.name, s]["minutes_this_invocation"] for s in cfg.seeds],
                      **{f"ar@{n}": ar[n] for n in NS},
                      "ar@1_by_condition": {c: [condition_recall(done[r.name, s]["test"], c) for s in cfg.seeds]
                                            for c in CONDITIONS}})
    curves = {r.name: [{k: done[r.name, s][k] for k in ("seed", "steps", "val_ar1")} for s in cfg.seeds]
              for r in cfg.rows}
    fusion = recall(floor["handcrafted_fusion"]["test"], 1) if "handcrafted_fusion" in floor else None
    spread, targets = check_targets(table, fusion, curves)
    queries = next(iter(floor.values()))["test"]["locations"][loc] if floor else {}
    curve_ns = scored_ns(cfg.scheme)
    # Fig. 3's test AR@N against N, per row and seed (and the floor's), where the scheme scores a curve.
    recall_curves = {} if curve_ns == NS else {
        "ns": list(curve_ns),
        "rows": {r.name: [[recall(done[r.name, s]["test"], n) for n in curve_ns] for s in cfg.seeds] for r in cfg.rows},
        "floor": {name: [recall(floor[name]["test"], n) for n in curve_ns] for name in floor}}
    extra = {"recall_curves": recall_curves} if recall_curves else {}
    untrained = {r.name: {str(n): recall(found["untrained"][r.name], n) for n in NS} for r in cfg.rows
                 if r.name in found["untrained"]}
    extra.update({"untrained": untrained} if untrained else {})
    return {"seeds": list(cfg.seeds), "scheme": cfg.scheme, **extra, "budget": cfg.budget.name, "location": loc,
            "protocol": ws.protocol,
            "schedules": {r.name: r.schedule for r in cfg.rows}, "table": table,
            "curves": curves if any(c["val_ar1"] for runs in curves.values() for c in runs) else {},
            "floor": {f"{n}/{q}": {str(k): recall(res, k) for k in NS}
                                        for n, sets in floor.items() for q, res in sets.items()},
            "floor_by_condition": {n: {c: condition_recall(sets["test"], c) for c in CONDITIONS}
                                   for n, sets in floor.items()},
            "queries": {k: queries[k] for k in ("queries", "queries_without_ground_truth", "database") if k in queries},
            "queries_by_condition": {c: v["queries"] for c, v in queries.get("by_condition", {}).items()},
            "world": ({"preset": cfg.world, "generator": GENERATOR_VERSION} if cfg.world
                      else {"dataroot": str(ws.dataroot)}),
            "spread_ar1": spread, "targets": targets}


def compared_rows(table: list[dict]) -> dict[str, dict]:
    """The row the targets compare for each model: its longest schedule in the table (`_xlong`, twice OT's
    steps; `_long`, OT's; else its own), so that a steps comparison compares every model on the same steps."""
    rows = {e["model"]: e for e in table}
    picked = {m: next((rows[r] for r in (f"{m}_xlong", f"{m}_long", m) if r in rows), None) for m in SCHEDULES}
    return {m: e for m, e in picked.items() if e is not None}


def check_targets(table: list[dict], fusion: float | None, curves: dict | None = None) -> tuple[dict, dict]:
    """The targets on the table's test AR@1 (seed spread = max - min); "not measured" where a model they
    compare is not in the table. `curves` (row -> each seed's validation AR@1 per epoch): whether each row's
    held-out score rose while it trained, so that a row that learnt nothing is named, not left out."""
    spread = {e["model"]: float(np.max(e["ar@1"]) - np.min(e["ar@1"])) for e in table}
    rows = compared_rows(table)
    mean1 = {m: float(np.mean(e["ar@1"])) for m, e in rows.items()}

    def above_fusion(m: str):
        return mean1[m] >= fusion if m in mean1 and fusion is not None else "not measured"

    targets = {
        # One seed has no spread to judge: "not measured", not a pass.
        "seed spread of AR@1 <= 3 points": {e["model"]: spread[e["model"]] <= 3 if len(e["ar@1"]) > 1
                                            else "not measured (one seed)" for e in table},
        "EINet above LCPR and OT": (mean1["einet"] > max(mean1["lcpr"], mean1["ot"])
                                    if {"einet", "lcpr", "ot"} <= set(mean1) else "not measured"),
        "ablation order (EINet > EINet-rC > EINet-rL)": " > ".join(rows[m]["model"] for m in sorted(
            (m for m in ("einet", "einet_rc", "einet_rl") if m in mean1), key=lambda m: -mean1[m])),
        "EINet at or above the training-free fusion": above_fusion("einet"),
        "EINet+ above LCPR and OT": (mean1["einet_plus"] > max(mean1["lcpr"], mean1["ot"])
                                     if {"einet_plus", "lcpr", "ot"} <= set(mean1) else "not measured"),
        "EINet+ seed spread of AR@1 <= 5 points": (spread[rows["einet_plus"]["model"]] <= 5
                                                   if "einet_plus" in rows and len(rows["einet_plus"]["ar@1"]) > 1
                                                   else "not measured"),
        "EINet+ at or above the training-free fusion": above_fusion("einet_plus"),
    }
    rose = {m: learnt(runs) for m, runs in (curves or {}).items()}
    if any(v is not None for v in rose.values()):
        targets["validation AR@1 higher at the last validation than at the first (mean over seeds)"] = {
            m: v if v is not None else "not measured (one validation)" for m, v in rose.items()}
    return spread, targets


def learnt(runs: list[dict]) -> bool | None:
    """Whether the seeds' mean validation AR@1 is higher at the last validation than at the first (None with
    fewer than two validations)."""
    curves = [r["val_ar1"] for r in runs if len(r.get("val_ar1") or []) > 1]
    if not curves:
        return None
    return bool(np.mean([c[-1] for c in curves]) > np.mean([c[0] for c in curves]))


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
    rows = [[e["model"], e["preset"],
             f"{e['warmup_steps']} + {e['steps']}" if e["warmup_steps"] else e["steps"] or _epochs(e),
             f"{e['train_minutes']:.1f}", *[cell(e[f"ar@{n}"]) for n in NS],
             *[by(e.get("ar@1_by_condition", {}).get(c)) for c in CONDITIONS]] for e in payload["table"]]
    rows += [[f"{name} (training-free)", "", "", "", *[f"{payload['floor'][f'{name}/test'][str(n)]:.1f}" for n in NS],
              *[by([payload.get("floor_by_condition", {}).get(name, {}).get(c)]) for c in CONDITIONS]]
             for name in _floor_names(payload)]
    rows += [[f"{name} (untrained)", "", "0", "", *[f"{ar[str(n)]:.1f}" for n in NS], "", "", ""]
             for name, ar in payload.get("untrained", {}).items()]
    over = "mean ± std over seeds" if len(seeds) > 1 else "seed"
    q = payload.get("queries")  # absent from results made before the study recorded it
    loc = payload.get("location", "boston-seaport")
    counted = f"{q['queries']} test queries of {loc} ({q['queries_without_ground_truth']} without a " \
              "database frame within 9 m)" if q else f"the test queries of {loc}"
    world = payload.get("world") or {}
    made = f"; world `{world['preset']}`, generator {world['generator']}" if "preset" in world else \
        (f"; dataroot {world['dataroot']}" if world else "")
    scheme = payload.get("scheme", "supervised")
    budget = payload.get("budget", "study")
    study = "Learning study" if budget == "study" else f"`{budget}` budget"
    protocol = payload.get("protocol", "strict")
    title = f"{study} ({scheme}{'' if protocol == 'strict' else ', paper protocol'}): test AR@N (%), {over} " \
            f"{seeds}; {counted}{made}"
    lines = [title, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(str, r)) + " |" for r in rows]
    lines += ["", *[f"- {name}: {value}" for name, value in payload["targets"].items()]]
    return "\n".join(lines) + "\n"


def _epochs(entry: dict) -> str:
    """A schedule without a step budget: every training tuple once an epoch, for its epochs (or the recipe's)."""
    return f"{entry['epochs']} epochs of every tuple" if entry.get("epochs") else "the recipe's epochs"


def _floor_names(payload: dict) -> list[str]:
    return list(dict.fromkeys(key.split("/")[0] for key in payload["floor"]))


def _where(payload: dict) -> str:
    """'medium world, boston-seaport, strict protocol' (results from before these were recorded: the study's)."""
    world = payload.get("world") or {"preset": "medium"}
    data = f"{world['preset']} world" if "preset" in world else world["dataroot"]
    return f"{data}, {payload.get('location', 'boston-seaport')}, {payload.get('protocol', 'strict')} protocol"


def curve_figure(payload: dict, out: Path) -> Path:
    """Validation AR@1 against training steps per row (mean over seeds, min-max band), the floor as lines."""
    from ..io.figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for colour, (model, runs) in zip(colours, payload["curves"].items()):
        steps = np.array(runs[0]["steps"])
        values = np.array([r["val_ar1"] for r in runs])
        label = f"{model} (mean of {len(runs)} seeds)" if len(runs) > 1 else f"{model} (seed {runs[0]['seed']})"
        ax.plot(steps, values.mean(0), color=colour, marker="o", label=label)
        ax.fill_between(steps, values.min(0), values.max(0), color=colour, alpha=0.2)
    for style, name in zip(("--", ":", "-."), [n for n in _floor_names(payload) if f"{n}/val" in payload["floor"]]):
        ax.axhline(payload["floor"][f"{name}/val"]["1"], color="grey", linestyle=style, label=f"{name} (training-free)")
    ax.set_xlabel("training steps (tuples of 1 query + 2 positives + 4 negatives)")
    ax.set_ylabel("validation AR@1 (%)")
    ax.set_title(f"Learning curves: {_where(payload)}\n(band: min-max over seeds)", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))  # beside the axes: no curve hidden
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out, dpi=100)


def recall_figure(payload: dict, out: Path) -> Path:
    """Fig. 3: test AR@N against N per row (mean over seeds, min-max band), the floor as grey lines."""
    from ..io.figures import pyplot, save_figure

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
    ax.set_title(f"Fig. 3: {payload.get('scheme', 'self-supervised')} scheme, {_where(payload)}\n(band: min-max "
                 "over seeds)", fontsize=10)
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
