"""Every transform and projection of the project, for NumPy arrays and torch tensors alike.

One implementation of each idea: quaternions and rigid transforms (`transforms`), the pinhole camera, the
spherical projection and their inverses (`projection`), and the nearest-point-wins image (`range_image`).
Functions take either array type and return the same type; torch inputs keep their device and autograd
graph.
"""

from .projection import (
    LIDAR_RANGE_SPEC,
    PSEUDO_RANGE_SPEC,
    RangeImageSpec,
    back_project,
    pinhole_project,
    range_image_to_points,
    spherical_project,
)
from .range_image import image_of_winners, nearest_per_pixel, range_image, range_image_winners
from .transforms import (
    compose,
    float32_geometry,
    invert_transform,
    make_transform,
    matrix_to_quat,
    quat_to_matrix,
    transform_points,
)

__all__ = [
    "compose", "float32_geometry", "invert_transform", "make_transform", "matrix_to_quat", "quat_to_matrix",
    "transform_points",
    "LIDAR_RANGE_SPEC", "PSEUDO_RANGE_SPEC", "RangeImageSpec", "back_project", "pinhole_project",
    "range_image_to_points", "spherical_project", "image_of_winners", "nearest_per_pixel", "range_image",
    "range_image_winners",
]
