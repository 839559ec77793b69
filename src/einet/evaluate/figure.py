"""The figure of an evaluation: a few queries' CAM_FRONT with their top retrievals."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..benchmark.files import load_set
from ..benchmark.metrics import retrieve
from ..io.figures import pyplot, save_figure
from ..nuscenes import NuScenesReader, read_image


def retrieval_figure(reader: NuScenesReader, split: Path, location: str, query_set: str, table: dict, out: Path,
                     queries: int = 4, top: int = 3) -> Path:
    """CAM_FRONT of a few queries and of their top retrievals: green frame = in the ground truth, red = not."""
    db, qs = load_set(split, location, "database"), load_set(split, location, query_set)
    plt = pyplot()
    fig, axes = plt.subplots(queries, top + 1, figsize=(3 * (top + 1), 1.9 * queries), squeeze=False)
    frames = {f.sample_token: f for f in reader.frames([location])}
    if len(qs) and len(db):
        picks = np.linspace(0, len(qs) - 1, min(queries, len(qs))).astype(int)
        _, idx = retrieve(np.stack([table[t] for t in db.tokens]), np.stack([table[qs.tokens[i]] for i in picks]), top)
        for row, (q, ranked) in enumerate(zip(picks, idx)):
            cells = [(qs.tokens[q], "query", "black")]
            cells += [(db.tokens[j], f"top {k + 1}", "green" if j in set(qs.ground_truth[q].tolist()) else "red")
                      for k, j in enumerate(ranked)]
            for col, (token, label, colour) in enumerate(cells):
                ax = axes[row, col]
                ax.imshow(read_image(reader.path(frames[token].cameras[0])))
                ax.set_title(label, fontsize=8, color=colour)
                for spine in ax.spines.values():
                    spine.set_edgecolor(colour)
                    spine.set_linewidth(3)
                ax.set_xticks([])
                ax.set_yticks([])
    fig.suptitle(f"{location}: {query_set} queries and their retrievals (CAM_FRONT)")
    fig.tight_layout()
    return save_figure(fig, out)
