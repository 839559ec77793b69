"""Seeded draws without replacement (where the released scripts draw unseeded and with replacement)."""

from __future__ import annotations

import numpy as np


def choose(rng: np.random.Generator, candidates: np.ndarray, k: int) -> np.ndarray:
    """k distinct candidates (all of them, in random order, when fewer than k exist)."""
    if len(candidates) <= k:
        return rng.permutation(candidates)
    return rng.choice(candidates, size=k, replace=False)


def choose_far(rng: np.random.Generator, db_xy: np.ndarray, query_xy: np.ndarray, radius: float, k: int,
               tries: int = 8) -> np.ndarray:
    """k distinct database indices farther than `radius` from the query, drawn uniformly among those.

    Rejection sampling: almost every database frame is far from any one query, so a few draws suffice;
    when they do not (a small database), the far set is enumerated exactly.
    """
    n = len(db_xy)
    for _ in range(tries):
        cand = rng.choice(n, size=min(n, 4 * k), replace=False)
        far = cand[np.linalg.norm(db_xy[cand] - query_xy, axis=1) > radius]
        if len(far) >= k:
            return far[:k]
    every = np.flatnonzero(np.linalg.norm(db_xy - query_xy, axis=1) > radius)
    return choose(rng, every, k)
