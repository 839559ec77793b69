"""`einet evaluate`: describe a split's database and queries with a model, score them (AR@N, F1max), write.

Writes OUT/results.json, results.md, descriptors.npz (tokens -> vectors, which `einet benchmark evaluate`
also reads) and retrievals.png (a few queries with their top retrievals); for a run, OUT defaults to
RUN/eval-<query set>.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..benchmark.evaluate import evaluate_split, markdown_table
from ..benchmark.files import load_manifest, load_set
from ..benchmark.metrics import DEFAULT_NS
from ..data import FrameSource
from ..io import check_output, write_bytes, write_json, writer_lock
from ..runs import Run, RunData, describe
from ..spec import request_for
from .degrade import DegradedFrames, parse_degradations
from .figure import retrieval_figure
from .swap import check_swaps, far_partners, swapped


@dataclass(frozen=True)
class Evaluation:
    """What to score: the queries of `query_set` of `locations` (default: all of the split's) against their
    database, AR@N for `ns`; `degrade` (degrade.py) changes the queries' sensors (the database stays clean)."""

    query_set: str = "test"
    locations: tuple[str, ...] = ()
    ns: tuple[int, ...] = DEFAULT_NS
    degrade: str = ""
    swap: tuple[str, ...] = ()  # inputs of every query taken from a frame 100 m away (swap.py)
    figure: bool = True
    workers: int = -1  # loading processes (einet.data.pipeline)

    def __post_init__(self):
        parse_degradations(self.degrade)  # a bad item is refused before any work

    def folder(self, tag: str = "") -> str:
        """The evaluation's folder name inside a run (RUN/eval-<folder>): the query set, its degradation, its
        swapped inputs, and `tag` (another split or setting: zero-shot, paper-protocol, branch-appearance)."""
        parts = [self.query_set]
        if self.degrade:
            parts.append(self.degrade.replace(",", "+").replace(":", ""))
        if self.swap:
            parts.append("swap-" + "+".join(self.swap).replace(":", "_"))
        return "-".join(parts + ([tag] if tag else []))


def describe_split(model, source: FrameSource, split: Path, ev: Evaluation, known: dict | None = None
                   ) -> dict[str, np.ndarray]:
    """token -> descriptor of every database and query frame, the queries described as queries (a model may
    describe a frame otherwise as a query: models/base.py); a frame in both sets is scored as a query.
    `known` (token -> vector from the same model, e.g. another query set's descriptors.npz) is reused for
    clean frames, not described again: all of them, or the database's when the queries are degraded or
    swapped."""
    database = sorted({t for loc in ev.locations for t in load_set(split, loc, "database").tokens})
    queries = sorted({t for loc in ev.locations for t in load_set(split, loc, ev.query_set).tokens})
    clean = not (ev.degrade or ev.swap)
    if clean and not getattr(model, "query_descriptors", False):  # one pass: a frame is the same in both roles
        return described_clean(model, source, sorted(set(database) | set(queries)), known, ev.workers)
    database = [t for t in database if t not in set(queries)]
    table = described_clean(model, source, database, known, ev.workers)
    if clean:
        return {**table, **described_clean(model, source, queries, known, ev.workers, role="query")}
    changed, net = source, model  # the queries changed
    if ev.degrade:
        changed = DegradedFrames(changed, parse_degradations(ev.degrade))
    if ev.swap:
        net, changed = swapped(model, changed, ev.swap, far_partners(split, ev.locations, ev.query_set))
    return {**table, **dict(zip(queries, describe(net, changed, queries, workers=ev.workers,
                                                  request=request_for(model), role="query")))}


def described_clean(model, source: FrameSource, tokens: list[str], known: dict | None, workers: int,
                    role: str = "database") -> dict[str, np.ndarray]:
    """token -> descriptor of clean frames in `role`, taken from `known` where it has them."""
    known = known or {}
    missing = [t for t in tokens if t not in known]
    described = dict(zip(missing, describe(model, source, missing, workers=workers, role=role))) if missing else {}
    return {t: known[t] if t in known else described[t] for t in tokens}


def write_evaluation(out: Path, result: dict, table: dict[str, np.ndarray]) -> None:
    """OUT/results.json, results.md and descriptors.npz."""
    write_json(out / "results.json", result)
    write_bytes(out / "results.md", (markdown_table(result) + "\n").encode())
    buf = io.BytesIO()
    np.savez(buf, tokens=np.array(list(table)), descriptors=np.stack(list(table.values())).astype(np.float32))
    write_bytes(out / "descriptors.npz", buf.getvalue())


def evaluate_model(model, name: str, source: FrameSource, split: str | Path, out: str | Path,
                   ev: Evaluation = Evaluation(), info: dict | None = None, known: dict | None = None) -> dict:
    """Describe, score and write (OUT/...) one model on a split; the result dict (with `info`)."""
    split, out = Path(split), check_output(out, "evaluation")
    ev = replace(ev, locations=tuple(ev.locations or load_manifest(split)["config"]["locations"]))
    if ev.swap:
        check_swaps(model, ev.swap)  # before any frame is described
    if hasattr(source, "check_model"):  # a cache of other sizes is refused here as in training
        source.check_model(model, name)
    with writer_lock(out, "einet evaluate"):  # a second evaluation into OUT is refused, naming this one
        table = describe_split(model, source, split, ev, known)
        result = evaluate_split(split, table, ev.query_set, ev.ns, locations=list(ev.locations))
        result.update(model=name, **(info or {}), **({"degrade": ev.degrade} if ev.degrade else {}),
                      **({"swap": list(ev.swap)} if ev.swap else {}))
        write_evaluation(out, result, table)
        if ev.figure:
            retrieval_figure(source.reader, split, ev.locations[0], ev.query_set, table, out / "retrievals.png")
    return result


def evaluate_run(run: str | Path, data: RunData, ev: Evaluation = Evaluation(), epoch: int | None = None,
                 out: str | Path | None = None, known: dict | None = None) -> dict:
    """A run's checkpoint (the latest by default) on `data`'s split; writes to OUT (default
    RUN/eval-<Evaluation.folder()>). `data.cache` is the run's own (`Run.trained_cache`) or another dataroot's,
    preprocessed with the same settings (the model refuses others). `known`: descriptors of this checkpoint to
    reuse (describe_split)."""
    run = Run(run)
    model, epoch = run.load_model(epoch)
    info = run.info()
    return evaluate_model(model, info["model"], data.frames(), data.split, out or run.eval_dir(ev.folder()), ev,
                          info={"run": str(run.path), "epoch": epoch, "preset": info["preset"],
                                "weights_sha256": run.weights_sha256(epoch)}, known=known)
