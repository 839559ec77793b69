"""The result of building one location's split: indices into its `LocationFrames`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .frames import LocationFrames


@dataclass
class QuerySet:
    frames: np.ndarray  # indices into LocationFrames
    ground_truth: list[np.ndarray] | None = None  # per query: indices into the database (sorted)
    positives: list[np.ndarray] | None = None  # per query: indices into LocationFrames
    negatives: list[np.ndarray] | None = None


@dataclass
class LocationSplit:
    frames: LocationFrames
    database: np.ndarray  # indices into LocationFrames, ascending
    train: QuerySet
    val: QuerySet
    test: QuerySet
    flags: list[str] = field(default_factory=list)
    n_positives: int = 2  # asked for per training query; fewer is counted in the manifest

    def counts(self) -> dict:
        def missing_gt(q: QuerySet) -> int:
            return 0 if q.ground_truth is None else sum(len(g) == 0 for g in q.ground_truth)

        few = sum(len(p) < self.n_positives for p in self.train.positives or [])
        return {"frames": len(self.frames), "database": len(self.database), "train": len(self.train.frames),
                "val": len(self.val.frames), "test": len(self.test.frames),
                "val_without_ground_truth": missing_gt(self.val), "test_without_ground_truth": missing_gt(self.test),
                "train_with_too_few_positives": few}


def radius_ground_truth(db_points: np.ndarray, query_points: np.ndarray, radius: float) -> list[np.ndarray]:
    """Database indices within `radius` of each query (inclusive, as sklearn's radius_neighbors), sorted."""
    from scipy.spatial import cKDTree

    if len(db_points) == 0:
        return [np.zeros(0, np.int64) for _ in range(len(query_points))]
    tree = cKDTree(db_points)
    hits = tree.query_ball_point(query_points, r=radius, return_sorted=True) if len(query_points) else []
    return [np.asarray(h, dtype=np.int64) for h in hits]
