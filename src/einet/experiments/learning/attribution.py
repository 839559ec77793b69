"""Modality attribution (`einet study attribution`): which inputs the learning study's trained runs use.

Each run's last checkpoint scores the test queries again with one input of every query taken from a frame at
least 100 m away (`einet evaluate --swap`: the input's distribution kept, its information removed), the
database unchanged: the AR@1 a swap costs is what the descriptor took from that input. An input a model does
not read is not swapped ("-" in the table). The database descriptors come from the run's clean test pass
(RUN/eval-test), so a swap describes only the queries; each swap's scores stay in RUN/eval-test-swap-<keys>
and are reused while the checkpoint is the same. A model of several branch descriptors (EINet+'s, joined
late) also scores each branch's descriptor alone, database and queries (RUN/eval-test-branch-<branch>).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from ...benchmark.files import load_set
from ...errors import EINetError
from ...evaluate.run import Evaluation, evaluate_model
from ...evaluate.swap import check_swaps
from ...runs import Run, RunData
from ..rows import recall, scored_run
from ..scores import reusable, run_identity, run_scores, stored_descriptors
from ..workspace import Workspace

# column -> the keys swapped together
SWAPS = {
    "LiDAR range": ("lidar_range:range",),
    "pseudo range": ("pseudo_range",),  # the camera path's geometry (EINet's intermediate)
    "rendered colours": ("lidar_range:rgb", "lidar_range:visible"),
    "appearance path": ("appearance",),  # EINet+'s
    "images": ("images",),  # every way the images reach the descriptor
    "LiDAR range + BEV layers": ("range_bev",),  # CVTNet's LiDAR input
    "LiDAR occupancy": ("occupancy",),  # AdaFusion's LiDAR input
}


def reads(model, keys: tuple[str, ...]) -> bool:
    try:
        check_swaps(model, keys)
    except EINetError:
        return False
    return True


def columns(model) -> list[str]:
    """The SWAPS columns a model reads. EINet's images reach its descriptor only through the pseudo range, so
    its "images" column would repeat "pseudo range" (up to the partner's calibration) and is left out."""
    read = [c for c, keys in SWAPS.items() if reads(model, keys)]
    one_path = "pseudo range" in read and "appearance path" not in read
    return [c for c in read if not (one_path and c == "images")]


def attribute_run(ws: Workspace, name: str, seed: int, workers: int = -1, only: tuple[str, ...] = ()) -> dict:
    """{"model", "seed", "clean": AR@1, "swapped": {column: AR@1}, "branches": {branch: AR@1 alone}} for one
    trained run; `only`: these SWAPS columns (of those the model reads), not all."""
    run, epoch, clean = scored_run(ws, name, seed)
    model, _ = run.load_model(epoch)
    known = stored_descriptors(run, Evaluation("test", ns=ws.ns))
    swapped = {}
    for column in (c for c in columns(model) if not only or c in only):
        ev = Evaluation("test", ns=ws.ns, swap=SWAPS[column], figure=False, workers=workers)
        swapped[column] = recall(run_scores(run, epoch, ws.run_data(), ev, known=known), 1)
    row = {"model": name, "seed": seed, "clean": recall(clean, 1), "swapped": swapped,
           "branches": {b: branch_alone(ws, run, epoch, b) for b in branches(model)}}
    if getattr(model, "gate", None) is not None:
        row["gate"] = gate_by_condition(ws, run, model)
    return row


def branches(model) -> tuple[str, ...]:
    """The branch descriptors a model joins, where there are several (EINet+'s); () otherwise."""
    found = getattr(getattr(model, "cfg", None), "branches", ())
    return tuple(found) if len(found) > 1 else ()


def branch_alone(ws: Workspace, run: Run, epoch: int, branch: str) -> float:
    """Test AR@1 of one branch's descriptor of the checkpoint alone (its database described again)."""
    identity = {**run_identity(run, epoch), "output_branch": branch}
    ev = Evaluation("test", ns=ws.ns, figure=False)
    out = run.eval_dir(ev.folder(f"branch-{branch}"))
    result = reusable(out, ws.split, ws.ns, identity)
    if result is None:
        model, _ = run.load_model(epoch)
        model.cfg = replace(model.cfg, output_branch=branch)
        result = evaluate_model(model, f"{run.info()['model']} ({branch} alone)", source(ws, run),
                                ws.split, out, ev, info=identity)
    return recall(result, 1)


def gate_by_condition(ws: Workspace, run: Run, model) -> dict[str, dict[str, float]]:
    """A gated model's mean weight of each branch over the test queries of each condition: what its gate
    learnt (a night frame should turn its appearance branch down)."""
    test = load_set(ws.split, ws.location, "test")
    frames, found = source(ws, run), {}
    model.eval()
    with torch.no_grad():
        for start in range(0, len(test.tokens), 64):
            weights = model.gate(frames.batch_for(model, test.tokens[start:start + 64])["images"])
            for condition, w in zip(test.conditions[start:start + 64], weights):
                found.setdefault(condition, []).append(w)
    return {c: dict(zip(model.cfg.branches, torch.stack(w).mean(0).tolist())) for c, w in sorted(found.items())}


def source(ws: Workspace, run: Run):
    """The frames of the cache the run was trained from."""
    return RunData(ws.dataroot, ws.version, ws.split, run.trained_cache()).frames()


def attribution(ws: Workspace, models: tuple[str, ...], seeds: tuple[int, ...], workers: int = -1,
                only: tuple[str, ...] = ()) -> dict:
    """The payload: every run's row, and per model the mean and spread over seeds of each column."""
    unknown = sorted(set(only) - set(SWAPS))
    if unknown:
        raise EINetError(f"attribution: unknown swap column(s) {unknown}; choose among {', '.join(SWAPS)}")
    return payload([attribute_run(ws, m, s, workers, only) for m in models for s in seeds], seeds)


def payload(runs: list[dict], seeds) -> dict:
    """The runs' rows and per model (in the runs' order) the mean and spread over its seeds of each column."""
    summary = {}
    for m in dict.fromkeys(r["model"] for r in runs):
        mine = [r for r in runs if r["model"] == m]
        columns = {"clean": [r["clean"] for r in mine],
                   **{c: [r["swapped"][c] for r in mine] for c in SWAPS if c in mine[0]["swapped"]},
                   **{f"{b} alone": [r["branches"][b] for r in mine] for b in mine[0].get("branches", {})}}
        summary[m] = {c: {"mean": float(np.mean(v)), "min": float(np.min(v)), "max": float(np.max(v))}
                      for c, v in columns.items()}
        if "gate" in mine[0]:  # the mean over seeds of each branch's weight by condition
            summary[m]["gate"] = {c: {b: float(np.mean([r["gate"][c][b] for r in mine])) for b in weights}
                                  for c, weights in mine[0]["gate"].items()}
    return {"seeds": list(seeds), "swaps": {c: list(k) for c, k in SWAPS.items()}, "runs": runs, "summary": summary}


def joined(previous: dict | None, new: dict) -> dict:
    """An earlier report (`previous`) with `new`'s rows: a table grows over calls (`--models lcpr`, later
    `--models einet`); a model in both has `new`'s rows in its earlier place, new models come last. Reports of
    other seeds do not join (their spreads would not compare): `new` alone then."""
    if previous is None or previous["seeds"] != new["seeds"]:
        return new
    runs = [r for r in previous["runs"] if r["model"] not in new["summary"]] + new["runs"]
    order = dict.fromkeys([*previous["summary"], *new["summary"]])
    return payload([r for m in order for r in runs if r["model"] == m], new["seeds"])


def markdown(payload: dict) -> str:
    """Test AR@1 clean and with each input swapped: mean [min, max] over the seeds."""
    alone = [c for c in dict.fromkeys(c for cells in payload["summary"].values() for c in cells)
             if c.endswith(" alone")]
    gated = {m: cells["gate"] for m, cells in payload["summary"].items() if "gate" in cells}
    columns = ["clean", *payload["swaps"], *alone]
    lines = [f"Modality attribution: test AR@1 (%) with one input of every query taken from a frame at least "
             f"100 m away, mean [min, max] over seeds {payload['seeds']}; - where the model does not read it; "
             "'B alone': the branch descriptor B of a late-fused model scored by itself", "",
             "| model | " + " | ".join(columns) + " |", "|" + "---|" * (len(columns) + 1)]
    for model, cells in payload["summary"].items():
        lines.append(f"| {model} | " + " | ".join(
            f"{cells[c]['mean']:.1f} [{cells[c]['min']:.1f}, {cells[c]['max']:.1f}]" if c in cells else "-"
            for c in columns) + " |")
    if gated:
        lines += ["", "Gated models: the mean weight of each branch over the test queries of each condition "
                  "(1 at initialisation), mean over seeds", "", "| model | condition | weights |", "|---|---|---|"]
        lines += [f"| {m} | {c} | " + ", ".join(f"{b} {w:.2f}" for b, w in weights.items()) + " |"
                  for m, gate in gated.items() for c, weights in gate.items()]
    return "\n".join(lines) + "\n"
