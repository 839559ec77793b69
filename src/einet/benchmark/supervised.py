"""NUSC-PR supervised scheme (paper Alg. 1), as the released scripts do it, seeded.

paper protocol: a greedy 1 m database over all frames in scene order; frames before the location's date
threshold that are not in the database are training queries; after it, 25 % validation and 75 % test
queries; ground truth = database frames within 9 m (2-D); each training query gets 2 positives within 9 m
and 4 negatives beyond 18 m.
strict protocol: the database holds only frames from before the threshold, so a test query can never be
matched by a frame of its own drive; a training query's positives come from other drives (logs) than its
own, so training matches across drives as testing does (without that most positives are frames of the
query's own scene seconds apart, which teach nothing about change over months); and every frame before
the threshold is a training query, database frames included, as the printed Alg. 1 loops over the
database set A. The released scripts' training queries are only the frames within 1 m of a database
frame, on a driving car mostly the ones where it stood still: 77 usable tuples on the small synthetic
world's boston-seaport, 362 with the database frames. Queries with fewer than 2 positives are counted in
the manifest and skipped by training.
"""

from __future__ import annotations

import numpy as np

from .config import SplitConfig
from .database import greedy_database
from .frames import LocationFrames
from .sampling import choose, choose_far
from .split import LocationSplit, QuerySet, radius_ground_truth

_VAL, _POS, _NEG = 1, 2, 3  # independent random streams: another seed changes only the draws


def build_supervised(frames: LocationFrames, cfg: SplitConfig, location_number: int) -> LocationSplit:
    def stream(purpose: int) -> np.random.Generator:
        return np.random.default_rng([cfg.seed, location_number, purpose])

    flags = []
    xy = frames.positions[:, :2]
    before = frames.days < cfg.date_thresholds[frames.location] if len(frames) else np.zeros(0, bool)
    pool = np.arange(len(frames)) if cfg.protocol == "paper" else np.flatnonzero(before)
    database = pool[greedy_database(xy[pool], cfg.distance_interval)] if len(pool) else np.zeros(0, np.int64)
    in_db = np.zeros(len(frames), bool)
    in_db[database] = True
    strict = cfg.protocol == "strict" and len(frames) > 0
    train = np.flatnonzero(before if strict else before & ~in_db)
    later = np.flatnonzero(~before & ~in_db)
    order = stream(_VAL).permutation(len(later))
    n_val = int(len(later) * cfg.val_ratio)
    val, test = np.sort(later[order[:n_val]]), np.sort(later[order[n_val:]])

    db_xy = xy[database]
    positives, negatives = [], []
    pos_rng, neg_rng = stream(_POS), stream(_NEG)
    near = radius_ground_truth(db_xy, xy[train], cfg.positive_distance)
    log_of = np.unique(frames.log_tokens, return_inverse=True)[1][frames.scene] if strict else None
    for q, candidates in zip(train, near):
        if strict:
            candidates = candidates[log_of[database[candidates]] != log_of[q]]
        positives.append(database[choose(pos_rng, candidates, cfg.n_positives)])
        negatives.append(database[choose_far(neg_rng, db_xy, xy[q], cfg.negative_distance, cfg.n_negatives)]
                         if len(database) else np.zeros(0, np.int64))
    split = LocationSplit(frames, database,
                          QuerySet(train, positives=positives, negatives=negatives),
                          QuerySet(val, radius_ground_truth(db_xy, xy[val], cfg.positive_distance)),
                          QuerySet(test, radius_ground_truth(db_xy, xy[test], cfg.positive_distance)), flags,
                          cfg.n_positives)
    if len(frames) == 0:
        flags.append("no frames at this location")
    if len(later) == 0 and len(frames):
        flags.append(f"no frames on or after the {cfg.date_thresholds[frames.location]:g}-day threshold: "
                     "empty validation and test sets")
    if len(train) == 0 and len(frames):
        flags.append("no training queries before the date threshold")
    return split
