"""The greedy database of the supervised scheme: a frame joins if no database frame is within the interval.

The released `split_dataset.py` refits a nearest-neighbour index on the whole database for every frame
(quadratic). The same greedy decision needs only the database frames in the 3 x 3 grid cells of side
`interval` around the frame, so one pass over the frames with a cell dictionary gives the identical set.
"""

from __future__ import annotations

import numpy as np


def greedy_database(xy: np.ndarray, interval: float) -> np.ndarray:
    """Indices (ascending) of the frames kept, visiting frames in the given order.

    Frame i joins when its distance to every frame already kept is greater than `interval`
    (the released code: `if dis > distance_interval`), the first frame always joins.
    """
    cells: dict[tuple[int, int], list[int]] = {}
    kept: list[int] = []
    limit = interval * interval
    cx = np.floor(xy[:, 0] / interval).astype(np.int64).tolist()
    cy = np.floor(xy[:, 1] / interval).astype(np.int64).tolist()
    xs, ys = xy[:, 0].tolist(), xy[:, 1].tolist()
    for i in range(len(xs)):
        x, y, gx, gy = xs[i], ys[i], cx[i], cy[i]
        near = False
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for j in cells.get((gx + dx, gy + dy), ()):
                    if (xs[j] - x) ** 2 + (ys[j] - y) ** 2 <= limit:
                        near = True
                        break
                if near:
                    break
            if near:
                break
        if not near:
            kept.append(i)
            cells.setdefault((gx, gy), []).append(i)
    return np.asarray(kept, dtype=np.int64)
