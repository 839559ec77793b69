"""Scores reused from disk only while they are current: one rule for every experiment and study.

An evaluation folder's results.json is reused when it was made on the same split (its content hash), for the
same N of AR@N, by the same weights: for a run, the checkpoint's epoch and the sha256 of its weights file (a
run continued or retrained since scores anew); for an untrained or training-free model, the models' source
code and the seed (nothing is trained there, so a changed descriptor would otherwise keep its old scores).
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import torch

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


def run_scores(run: Run, epoch: int, data: tuple, ev: Evaluation, out: Path, known: dict | None = None,
               cache: Path | None = None) -> dict:
    """A run's checkpoint of `epoch` on `data` = (dataroot, version, split), reused while current; frames from
    `cache` (default: the run's own, which must hold the split's frames)."""
    dataroot, version, split = data
    old = reusable(out, split, ev.ns, {"epoch": epoch, "weights_sha256": run.weights_sha256(epoch)})
    if old is not None:
        return old
    frames = RunData(dataroot, version, split, cache or run.trained_cache())
    return evaluate_run(run.path, frames, ev, epoch, out, known)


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
