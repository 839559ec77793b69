"""Online hard-negative mining (`einet train --negatives mined`), after LCPR's and NetVLAD's training.

NUSC-PR pre-samples 4 random negatives per training query (`--negatives fixed`: the paper's protocol and its
common recipe; LCPR's and NetVLAD's own recipes mine). Random frames 18 m away soon lie far from the query in
descriptor space too, their hinges are zero and the tuple teaches little. Mining replaces them, step by
step, with database frames beyond the split's negative distance that the model still confuses with the query:

- at the start of every epoch the database is described once, in eval mode (LCPR rebuilds its feature
  cache over the database each epoch the same way);
- at each step the query is described with the current weights; `candidates` random far database frames
  are ranked by their distance to it in that cache, and the negatives are drawn at random among the
  `hardest` nearest (why the current query and not the epoch-start one, and why drawing: docs/baselines.md).

Unlike LCPR's code there is no cache of past negatives and a tuple is never skipped, so every step keeps the
fixed batch of 1 + positives + negatives. Positives stay the split's. The draws come from a generator seeded
by (seed, epoch, step), and the cache from the weights at the start of the epoch, so `--resume` continues
exactly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..benchmark.files import load_manifest, load_set
from ..data import FrameSource
from ..errors import EINetError
from ..runs import describe


class NegativeMiner:
    def __init__(self, split: str | Path, locations, negatives: int, candidates: int, hardest: int):
        manifest = load_manifest(split)
        if manifest["scheme"] != "supervised":
            raise EINetError(f"{split}: mined negatives need the positions of a supervised split; this one is "
                             f"{manifest['scheme']} (use --negatives fixed)")
        self.distance = manifest["config"]["negative_distance"]
        self.negatives, self.candidates, self.hardest = negatives, candidates, max(hardest, negatives)
        self.database, self.query_at, self.cache = {}, {}, {}
        for loc in locations:
            db, train = load_set(split, loc, "database"), load_set(split, loc, "train")
            self.database[loc] = (db.tokens, db.positions[:, :2])
            self.query_at.update({t: (loc, xy) for t, xy in zip(train.tokens, train.positions[:, :2])})

    def refresh(self, model, source: FrameSource, workers: int = -1, progress: bool = False) -> None:
        """Describe every database frame with the current weights (once per epoch)."""
        self.cache = {loc: describe(model, source, tokens, progress=f"mining cache {loc}" if progress else None,
                                    workers=workers)
                      for loc, (tokens, _) in self.database.items()}

    def mine(self, model, query_batch: dict, query: str, rng: np.random.Generator) -> list[str]:
        """Tokens of `negatives` database frames beyond the negative distance, hard for the current model;
        `query_batch` holds the query's inputs (one frame, on the model's device), which the training process
        already has: the query is described from it, not read again."""
        if query not in self.query_at:
            raise EINetError(f"mined negatives: {query} is not a training query of the split")
        loc, xy = self.query_at[query]
        tokens, db_xy = self.database[loc]
        far = np.flatnonzero(np.linalg.norm(db_xy - xy, axis=1) > self.distance)
        if len(far) < self.negatives:
            raise EINetError(f"mined negatives: query {query} has {len(far)} database frames beyond "
                             f"{self.distance} m, fewer than {self.negatives}")
        picked = rng.choice(far, min(len(far), self.candidates), replace=False)
        descriptor = query_descriptor(model, query_batch)
        distance = ((self.cache[loc][picked] - descriptor) ** 2).sum(1)
        hardest = picked[np.argsort(distance, kind="stable")[:self.hardest]]
        return [tokens[i] for i in rng.choice(hardest, self.negatives, replace=False)]


def query_descriptor(model, batch: dict) -> np.ndarray:
    """The descriptor of a one-frame batch in eval mode, as `describe` gives it."""
    was_training = model.training
    model.eval()
    with torch.no_grad():
        descriptor = model(batch)["descriptor"][0].float().cpu().numpy()
    model.train(was_training)
    return descriptor
