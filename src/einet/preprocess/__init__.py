"""The explicit interactions of the paper as geometry (shared/DESIGN.md §2, §5), and the preprocessing cache.

- LiDAR -> camera: sparse depth targets for the camera branch (`sparse_depth`);
- camera -> LiDAR: RGB sampled at the projected LiDAR points (`render_appearance`);
- pseudo depth -> range image, in torch, differentiable (`pseudo_depth_range_image`);
- points moved by a relative pose, projected again (`reproject_range_image`).
Every projection goes through `einet.geometry`.
"""

from .appearance import render_appearance, rendered_range_image
from .baseline_inputs import cvtnet_inputs, occupancy_grid
from .depth import sparse_depth
from .lidar import lidar_range_image, remove_close
from .pseudo import pseudo_depth_range_image, reproject_range_image

__all__ = [
    "render_appearance", "rendered_range_image", "cvtnet_inputs", "occupancy_grid", "sparse_depth",
    "lidar_range_image", "remove_close", "pseudo_depth_range_image", "reproject_range_image",
]
