"""The explicit interactions of the paper computed once per frame, and the preprocessing cache.

- LiDAR -> camera: sparse depth targets for the camera branch (`sparse_depth`);
- camera -> LiDAR: RGB sampled at the projected LiDAR points (`render_appearance`, `rendered_range_image`);
- the LiDAR inputs of the baselines (`cvtnet_inputs`, `occupancy_grid`).
Every projection goes through `einet.geometry`. The pseudo-depth transform runs inside EINet's forward pass
(`einet.models.einet.pseudo_depth`).
"""

from .appearance import render_appearance, rendered_range_image
from .baseline_inputs import cvtnet_inputs, occupancy_grid
from .depth import sparse_depth
from .lidar import lidar_range_image, remove_close

__all__ = [
    "render_appearance", "rendered_range_image", "cvtnet_inputs", "occupancy_grid", "sparse_depth",
    "lidar_range_image", "remove_close",
]
