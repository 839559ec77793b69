"""`einet evaluate`: descriptors of database and queries from a run's checkpoint, AR@N and F1max, a figure.

Writes RUN/eval-<set>/results.json, results.md, descriptors.npz (tokens -> vectors, which
`einet benchmark evaluate` also reads) and retrievals.png (a few queries with their top retrievals).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..benchmark.evaluate import evaluate_split, markdown_table
from ..benchmark.files import load_manifest, load_set
from ..benchmark.metrics import DEFAULT_NS, retrieve
from ..data import CachedFrames, FrameSource, check_same_data
from ..errors import EINetError
from ..io import write_bytes, write_json
from ..io.figures import pyplot, save_figure
from ..models import create_model, random_init
from ..nuscenes import NuScenesReader, read_image
from ..train.checkpoint import latest_epoch, load_checkpoint
from ..train.descriptors import describe
from ..train.loop import run_info
from .degrade import DegradedFrames, parse_degradations


def evaluate_model(model, name: str, source: FrameSource, split: str | Path, out: str | Path,
                   query_set: str = "test", ns=DEFAULT_NS, figure: bool = True, info: dict | None = None,
                   locations=None, degrade: str = "", known: dict | None = None, workers: int = -1) -> dict:
    """Descriptors of the database and queries of `locations` (default: all of the split's) ->
    OUT/results.json (with `info`), results.md, descriptors.npz and (figure=True) retrievals.png.
    `degrade` (degrade.py) changes the queries' sensors; the database stays clean. `known` (token -> vector,
    from the same model: another query set's descriptors.npz) is reused, not described again
    (clean sensors only: with `degrade` every frame is described)."""
    split, out = Path(split), Path(out)
    locations = list(locations or load_manifest(split)["config"]["locations"])
    tokens = sorted({t for loc in locations for set_name in ("database", query_set)
                     for t in load_set(split, loc, set_name).tokens})
    if degrade:
        degraded = DegradedFrames(source, parse_degradations(degrade))
        queries = sorted({t for loc in locations for t in load_set(split, loc, query_set).tokens})
        database = [t for t in tokens if t not in set(queries)]
        vectors = np.concatenate([describe(model, source, database, workers=workers),
                                  describe(model, degraded, queries, workers=workers)])
        tokens = database + queries
        info = {**(info or {}), "degrade": degrade}
    else:
        known = known or {}
        missing = [t for t in tokens if t not in known]
        described = dict(zip(missing, describe(model, source, missing, workers=workers))) if missing else {}
        vectors = np.stack([known[t] if t in known else described[t] for t in tokens])
    table = dict(zip(tokens, vectors))
    result = evaluate_split(split, table, query_set, ns, locations=locations)
    result.update(model=name, **(info or {}))
    write_json(out / "results.json", result)
    write_bytes(out / "results.md", (markdown_table(result) + "\n").encode())
    buf = io.BytesIO()
    np.savez(buf, tokens=np.array(tokens), descriptors=vectors.astype(np.float32))
    write_bytes(out / "descriptors.npz", buf.getvalue())
    if figure:
        retrieval_figure(source.reader, split, locations[0], query_set, table, out / "retrievals.png")
    return result


def default_eval_dir(run: str | Path, query_set: str) -> Path:
    """Where `evaluate_run` writes without an explicit `out`: RUN/eval-<set>."""
    return Path(run) / f"eval-{query_set}"


def evaluate_run(run: str | Path, split: str | Path, dataroot: str | Path, version: str, query_set: str = "test",
                 epoch: int | None = None, out: str | Path | None = None, ns=DEFAULT_NS,
                 figure: bool = True, locations=None, degrade: str = "", known: dict | None = None,
                 workers: int = -1) -> dict:
    """A run's checkpoint (the latest by default) on a split; writes to OUT (default RUN/eval-<set>).
    `known`: descriptors of this checkpoint to reuse (evaluate_model)."""
    run, split = Path(run), Path(split)
    if not (run / "run.json").is_file():
        raise EINetError(f"{run}: not a training run (no run.json)")
    meta = run_info(run)
    epoch = epoch or latest_epoch(run)
    if epoch is None:
        raise EINetError(f"{run}: no checkpoint to evaluate")
    # The checkpoint replaces every weight: no ImageNet initialisation first.
    model = create_model(meta["model"], preset=meta["preset"], **{**meta.get("overrides", {}),
                                                                  **random_init(meta["model"])})
    load_checkpoint(run, epoch, model, expect={"model": meta["model"], "preset": meta["preset"]})
    reader = NuScenesReader(dataroot, version)
    check_same_data(reader, split, meta["cache"])
    return evaluate_model(model, meta["model"], CachedFrames(reader, meta["cache"]), split,
                          out or default_eval_dir(run, query_set), query_set, ns, figure,
                          info={"run": str(run), "epoch": epoch, "preset": meta["preset"]}, locations=locations,
                          degrade=degrade, known=known, workers=workers)


def retrieval_figure(reader: NuScenesReader, split: Path, location: str, query_set: str, table: dict, out: Path,
                     queries: int = 4, top: int = 3) -> Path:
    """CAM_FRONT of a few queries and of their top retrievals: green frame = in the ground truth, red = not."""
    db, qs = load_set(split, location, "database"), load_set(split, location, query_set)
    plt = pyplot()
    fig, axes = plt.subplots(queries, top + 1, figsize=(3 * (top + 1), 1.9 * queries), squeeze=False)
    frames = {f.sample_token: f for f in reader.frames([location])}
    if len(qs) and len(db):
        picks = np.linspace(0, len(qs) - 1, min(queries, len(qs))).astype(int)
        _, idx = retrieve(np.stack([table[t] for t in db.tokens]), np.stack([table[qs.tokens[i]] for i in picks]), top)
        for row, (q, ranked) in enumerate(zip(picks, idx)):
            cells = [(qs.tokens[q], "query", "black")]
            cells += [(db.tokens[j], f"top {k + 1}", "green" if j in set(qs.ground_truth[q].tolist()) else "red")
                      for k, j in enumerate(ranked)]
            for col, (token, label, colour) in enumerate(cells):
                ax = axes[row, col]
                ax.imshow(read_image(reader.path(frames[token].cameras[0])))
                ax.set_title(label, fontsize=8, color=colour)
                for spine in ax.spines.values():
                    spine.set_edgecolor(colour)
                    spine.set_linewidth(3)
                ax.set_xticks([])
                ax.set_yticks([])
    fig.suptitle(f"{location}: {query_set} queries and their retrievals (CAM_FRONT)")
    fig.tight_layout()
    return save_figure(fig, out)
