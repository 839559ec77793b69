"""One frame at a glance: the six camera images (clockwise from the front) and the LiDAR range image."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import range_image
from ..geometry.projection import LIDAR_RANGE_SPEC
from ..nuscenes import Frame, NuScenesReader, read_image, read_lidar
from .figures import pyplot, save_figure


def frame_figure(reader: NuScenesReader, frame: Frame, out: str | Path) -> Path:
    """Write a PNG of the frame; the range image uses the project's LiDAR projection (32 x 1056)."""
    fig = pyplot().figure(figsize=(15, 7.2))
    grid = fig.add_gridspec(3, 3, height_ratios=[1, 1, 0.75])
    for i, cam in enumerate(frame.cameras):
        ax = fig.add_subplot(grid[i // 3, i % 3])
        ax.imshow(read_image(reader.path(cam)))
        ax.set_title(cam.channel, fontsize=10)
        ax.axis("off")
    points = read_lidar(reader.path(frame.lidar))
    image = range_image(points[:, :3].astype(np.float64), LIDAR_RANGE_SPEC)[0]
    ax = fig.add_subplot(grid[2, :])
    shown = ax.imshow(np.where(image < 0, np.nan, image), aspect="auto", cmap="turbo", interpolation="nearest")
    ax.set_title(f"LiDAR range image 32 x 1056 (m; blank = no return), {len(points)} points", fontsize=10)
    ax.set_yticks([])
    fig.colorbar(shown, ax=ax, fraction=0.02, pad=0.01)
    fig.suptitle(f"{frame.location} · {frame.scene_name} · {frame.date} · sample {frame.sample_token[:8]}")
    fig.tight_layout()
    return save_figure(fig, out)
