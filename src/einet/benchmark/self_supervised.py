"""NUSC-PR self-supervised scheme (paper Alg. 2), as the released scripts do it, seeded.

Scenes are split into old and new: by date (scenes starting at or after the threshold are new; days from
the earliest scene of the whole dataroot, as released) or by a seeded random draw of 150/850 of the
scenes (the released default). Training tuples are temporal: for keyframe j of an old scene, the positives
are keyframes j-1 .. j-n_pos and the negatives n_neg distinct keyframes drawn from range(0, j - n_pos -
sigma_neg) of the same scene (the released `range(0, j-2-6)`); j starts at n_pos + n_neg + sigma_neg.
The database is every keyframe of the old scenes; test queries are the keyframes of the new scenes with
ground truth = database frames within 9 m in 3-D. The released scheme has no validation set.
strict protocol: additionally, no database frame comes from a drive (log) that has test scenes.
"""

from __future__ import annotations

import numpy as np

from .config import SplitConfig
from .frames import DAY_US, LocationFrames
from .sampling import choose
from .split import LocationSplit, QuerySet, radius_ground_truth


def new_scenes(scene_tokens: list[str], first_timestamps: np.ndarray, cfg: SplitConfig) -> set[str]:
    """The test ("new") scenes of the whole dataroot, chosen once for all locations as the released script."""
    if cfg.ss_split == "date":
        days = (first_timestamps - first_timestamps.min()) / DAY_US
        return {t for t, d in zip(scene_tokens, days) if d >= cfg.ss_date_threshold}
    rng = np.random.default_rng([cfg.seed, 0, 7])
    n = int(round(len(scene_tokens) * cfg.test_scene_fraction))
    return {scene_tokens[i] for i in rng.choice(len(scene_tokens), size=n, replace=False)}


def build_self_supervised(frames: LocationFrames, cfg: SplitConfig, location_number: int,
                          new: set[str]) -> LocationSplit:
    rng = np.random.default_rng([cfg.seed, location_number, 4])
    is_new_scene = np.array([t in new for t in frames.scene_tokens], dtype=bool)
    frame_new = is_new_scene[frames.scene] if len(frames) else np.zeros(0, bool)
    old_frames = np.flatnonzero(~frame_new)
    test = np.flatnonzero(frame_new)
    database = old_frames
    if cfg.protocol == "strict":
        test_logs = {frames.log_tokens[s] for s in np.flatnonzero(is_new_scene)}
        own_drive = np.array([frames.log_tokens[s] in test_logs for s in frames.scene[database]], dtype=bool)
        database = database[~own_drive]

    train, positives, negatives = [], [], []
    start = cfg.n_positives + cfg.n_negatives + cfg.sigma_neg
    for s in np.flatnonzero(~is_new_scene):
        members = np.flatnonzero(frames.scene == s)  # in time order
        for j in range(start, len(members)):
            train.append(members[j])
            positives.append(members[j - 1 - np.arange(cfg.n_positives)])
            pool = np.arange(0, j - cfg.n_positives - cfg.sigma_neg)
            negatives.append(members[np.sort(choose(rng, pool, cfg.n_negatives))])

    gt = radius_ground_truth(frames.positions[database], frames.positions[test], cfg.positive_distance)
    flags = ["the self-supervised scheme has no validation set (as released)"]
    if len(test) == 0:
        flags.append("no new (test) scenes at this location")
    if len(train) == 0:
        flags.append("no training tuples: old scenes are too short or absent")
    split = LocationSplit(frames, database, QuerySet(np.asarray(train, np.int64), positives=positives,
                                                     negatives=negatives),
                          QuerySet(np.zeros(0, np.int64), []), QuerySet(test, gt), flags, cfg.n_positives)
    return split
