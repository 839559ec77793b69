"""One frame at a glance (the paper's Fig. 4): the six camera images with their sparse LiDAR depth targets,
the LiDAR range image, and the appearance-rendered range image (RGB sampled from the cameras)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.figures import pyplot, save_figure
from ..nuscenes import Frame, NuScenesReader, read_image
from ..preprocess.cache import CacheConfig, frame_record, rendered_from_record, sparse_to_dense
from ..spec import ImageSize


def frame_figure(reader: NuScenesReader, frame: Frame, out: str | Path) -> Path:
    """Write the PNG; depth targets are drawn at the images' own resolution."""
    images = [read_image(reader.path(c)) for c in frame.cameras]
    h, w = images[0].shape[:2]
    record = frame_record(reader.dataroot, frame, CacheConfig(ImageSize(w, h)))
    depth = sparse_to_dense(record, len(images), h, w)
    rendered = rendered_from_record(record)
    plt = pyplot()
    fig = plt.figure(figsize=(15, 9))
    grid = fig.add_gridspec(4, 3, height_ratios=[1, 1, 0.55, 0.55])
    for i, (cam, image) in enumerate(zip(frame.cameras, images)):
        ax = fig.add_subplot(grid[i // 3, i % 3])
        ax.imshow(image)
        rows, cols = np.nonzero(depth[i])
        ax.scatter(cols, rows, c=depth[i][rows, cols], s=1.5, cmap="turbo", vmin=0, vmax=50, linewidths=0)
        ax.set_title(f"{cam.channel} + LiDAR depth targets", fontsize=9)
        ax.axis("off")
    ax = fig.add_subplot(grid[2, :])
    shown = ax.imshow(np.where(rendered[0] < 0, np.nan, rendered[0]), aspect="auto", cmap="turbo",
                      interpolation="nearest")
    ax.set_title("LiDAR range image 32 x 1056 (m; blank = no return)", fontsize=9)
    ax.set_yticks([])
    fig.colorbar(shown, ax=ax, fraction=0.02, pad=0.01)
    ax = fig.add_subplot(grid[3, :])
    colour = np.moveaxis(rendered[1:4], 0, -1)
    seen = rendered[4] > 0.5
    colour = np.where(seen[..., None], colour, 0.35)  # grey: a return no camera saw
    colour[rendered[0] < 0] = 1.0  # white: no return
    ax.imshow(np.clip(colour, 0, 1), aspect="auto", interpolation="nearest")
    ax.set_title("appearance-rendered range image: camera RGB at each LiDAR return (grey: unseen)", fontsize=9)
    ax.set_yticks([])
    fig.suptitle(f"{frame.location} · {frame.scene_name} · {frame.date} · sample {frame.sample_token[:8]}")
    fig.tight_layout()
    return save_figure(fig, out)
