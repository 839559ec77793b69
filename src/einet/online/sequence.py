"""Sequence localization: the last N frames' retrievals combined with the drive's own motion between them.

Single-frame retrieval answers each frame alone. A vehicle knows how it moved over the last seconds
(odometry), so a hypothesis "frame t is map entry c" also predicts where frames t-1 .. t-N+1 must lie in the
map: at c's pose composed with the relative motion from frame t back to each of them. A hypothesis scores the
mean, over the window, of the descriptor distance between each earlier frame and the best map entry within
`radius` of its predicted position (a fixed penalty where the map has none), as sequence-matching methods
(SeqSLAM, SeqNet) score a candidate by a whole window. Only relative motion over the window is used, never an
absolute position. Candidates are the current frame's `candidates` nearest entries.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy.spatial import cKDTree


def se2(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


class SequenceMatcher:
    def __init__(self, poses: np.ndarray, descriptors: np.ndarray, length: int, radius: float = 5.0,
                 candidates: int = 20):
        """poses (M, 4) x, y, z, yaw of the map entries; descriptors (M, D) (may be memory-mapped)."""
        self.tree = cKDTree(poses[:, :2])
        self.poses, self.descriptors = poses, descriptors
        self.length, self.radius, self.candidates = length, radius, candidates
        self.window: deque = deque(maxlen=length)

    def push(self, descriptor: np.ndarray, odometry_pose: tuple[float, float, float]) -> None:
        """The current frame's descriptor and its pose in the drive's own odometry frame (x, y, yaw)."""
        self.window.append((np.asarray(descriptor, np.float32), se2(*odometry_pose)))

    def best(self, rows: np.ndarray, distances: np.ndarray) -> tuple[int, float]:
        """Of the current frame's candidate map rows (nearest first) with their descriptor distances, the row
        whose predicted window matches best, and its score."""
        _, now = self.window[-1]
        back = [(d, np.linalg.inv(now) @ pose) for d, pose in list(self.window)[:-1]]  # frame t -> frame i
        penalty = float(distances.max()) * 1.5 if len(distances) else 1.0
        best_row, best_score = int(rows[0]), np.inf
        for row, dist in zip(rows[:self.candidates], distances[:self.candidates]):
            x, y, _, yaw = self.poses[row]
            anchor = se2(x, y, yaw)
            total = float(dist)
            for descriptor, relative in back:
                predicted = anchor @ relative
                near = self.tree.query_ball_point(predicted[:2, 2], self.radius)
                if near:
                    near = np.sort(np.asarray(near))
                    total += float(np.sqrt(((np.asarray(self.descriptors[near]) - descriptor) ** 2).sum(1)).min())
                else:
                    total += penalty
            score = total / (1 + len(back))
            if score < best_score:
                best_row, best_score = int(row), score
        return best_row, best_score
