"""Validation during training: AR@N on the split's validation queries after every epoch."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..benchmark.files import load_manifest, load_set
from ..benchmark.metrics import evaluate_descriptors
from ..data import FrameSource
from ..runs import describe


def validate(model, source: FrameSource, split: Path, locations=(), workers: int = -1) -> dict:
    """AR@N on the validation queries of the split's locations (all by default; micro-averaged)."""
    results, weights = [], []
    for location in locations or load_manifest(split)["config"]["locations"]:
        val, db = load_set(split, location, "val"), load_set(split, location, "database")
        if len(val) == 0 or len(db) == 0:
            continue
        r = evaluate_descriptors(describe(model, source, db.tokens, workers=workers),
                                 describe(model, source, val.tokens, workers=workers, role="query"), val.ground_truth)
        results.append(r.recall_at)
        weights.append(r.queries)
    if not results:
        return {}
    return {f"val_ar@{n}": float(np.average([r[n] for r in results], weights=weights)) for n in results[0]}
