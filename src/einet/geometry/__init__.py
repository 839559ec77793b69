"""Every transform and projection of the project, for NumPy arrays and torch tensors alike.

One implementation of each idea (shared/DESIGN.md §1): quaternions, rigid transforms, the pinhole
camera and the spherical (range-image) projection. Functions take either array type and return the
same type; torch inputs keep their device and autograd graph.
"""

from .projection import (
    RangeImageSpec,
    image_of_winners,
    nearest_per_pixel,
    pinhole_project,
    range_image,
    range_image_to_points,
    range_image_winners,
    spherical_project,
)
from .transforms import (
    compose,
    invert_transform,
    make_transform,
    matrix_to_quat,
    quat_to_matrix,
    transform_points,
)

__all__ = [
    "compose", "invert_transform", "make_transform", "matrix_to_quat", "quat_to_matrix", "transform_points",
    "RangeImageSpec", "image_of_winners", "nearest_per_pixel", "pinhole_project", "range_image",
    "range_image_to_points", "range_image_winners", "spherical_project",
]
