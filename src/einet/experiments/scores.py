"""Scores reused from disk only while they are current: one rule for every experiment and study.

A run's evaluations live in RUN/eval-<Evaluation.folder(tag)>; this module names them, writes them and reads
them back. A folder's results.json is reused when it was made on the same split (its content hash), for the
same N of AR@N, by the same weights: for a run, the checkpoint's epoch and the sha256 of its weights file (a
run continued or retrained since scores anew); for an untrained or training-free model, the models' source
code and the seed (nothing is trained there, so a changed descriptor would otherwise keep its old scores).
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import torch

from ..benchmark.evaluate import load_descriptors
from ..benchmark.files import load_manifest
from ..data import FrameSource
from ..errors import EINetError
from ..evaluate.run import Evaluation, evaluate_model, evaluate_run
from ..models import code_fingerprint
from ..runs import Run, RunData
from ..train.initialise import initialise


def reusable(out: Path, split: Path, ns, identity: dict) -> dict | None:
    """OUT/results.json when it scored this split, these N and this `identity` (every key equal), else None."""
    found = Path(out) / "results.json"
    if not found.is_file():
        return None
    try:
        old = msgspec.json.decode(found.read_bytes())
        first = next(iter(old.get("locations", {}).values()), {})
        same_ns = list(first.get("recall_at", {})) == [str(n) for n in ns]
        current = all(old.get(k) == v for k, v in msgspec.json.decode(msgspec.json.encode(identity)).items())
        # The split's content, not its path: a split rebuilt in place (new data, another config) makes old scores
        # stale, and the same split reached by another path (relative to another folder, moved) keeps them.
        same_split = old.get("split_sha256") == _content_hash(split)
    except (msgspec.DecodeError, AttributeError, TypeError):
        return None  # truncated or of another shape: scored again (and rewritten), as if it were not there
    return old if same_split and same_ns and current else None


def _content_hash(split: Path) -> str | None:
    try:
        return load_manifest(split)["content_sha256"]
    except EINetError:  # no split there (yet): nothing stored can be its scores
        return None


def run_identity(run: Run, epoch: int) -> dict:
    """What makes a run's stored scores its own: the epoch and the sha256 of that checkpoint's weights."""
    return {"epoch": epoch, "weights_sha256": run.weights_sha256(epoch)}


def stored_run_scores(run: Run, epoch: int, split: Path, ev: Evaluation, tag: str = "") -> dict | None:
    """The run's stored scores of `ev` (RUN/eval-<folder>) while current, else None."""
    return reusable(run.eval_dir(ev.folder(tag)), split, ev.ns, run_identity(run, epoch))


def stored_descriptors(run: Run, ev: Evaluation, tag: str = "") -> dict:
    """token -> descriptor of a stored evaluation of the run (its database too): what another query set of the
    same checkpoint reuses instead of describing the database again."""
    return load_descriptors(run.eval_dir(ev.folder(tag)) / "descriptors.npz")


def run_scores(run: Run, epoch: int, data: RunData, ev: Evaluation, tag: str = "", known: dict | None = None
               ) -> dict:
    """A run's checkpoint of `epoch` on `data` (its cache None: the run's own, which must hold the split's
    frames), into RUN/eval-<ev.folder(tag)>, reused while current."""
    old = stored_run_scores(run, epoch, Path(data.split), ev, tag)
    if old is not None:
        return old
    frames = RunData(data.dataroot, data.version, data.split, data.cache or run.trained_cache())
    return evaluate_run(run.path, frames, ev, epoch, run.eval_dir(ev.folder(tag)), known)


def model_scores(make_model, name: str, source: FrameSource, split: Path, ev: Evaluation, out: Path,
                 seed: int | None = None, known: dict | None = None) -> dict:
    """`make_model()` on a split, reused while the models' code is the same. With `seed`, a learned model at
    its initialisation (torch seeded, then its data-dependent initialisation, as `einet train` starts it)."""
    identity = {"model_code": code_fingerprint(), "seed": seed}
    old = reusable(out, split, ev.ns, identity)
    if old is not None:
        return old
    if seed is not None:
        torch.manual_seed(seed)
    model = make_model()
    if seed is not None:
        source.check_model(model, name)
        initialise(model, source, split, seed)
    return evaluate_model(model, name, source, split, out, ev, info=identity, known=known)
