"""The pseudo-depth transform's compiled CPU path: the same image as torch's, bit for bit."""

import math

import numba
import numpy as np
import pytest
import torch

from einet.geometry.projection import PSEUDO_RANGE_SPEC, RangeImageSpec
from einet.preprocess import pseudo, pseudo_depth_range_image
from einet.preprocess.pseudo_compiled import _asin, _atan2


def _surround_rig(b: int, h: int, w: int, gen: torch.Generator):
    """Six cameras around the LiDAR, each a little off its centre (so that depth moves a point across
    columns), with intrinsics for (h, w) maps."""
    c = 6
    yaw = torch.linspace(0, 2 * math.pi, c + 1)[:-1] + 0.1
    rotation = torch.zeros(c, 3, 3)  # camera x, y (down), z (forward) in the LiDAR frame
    rotation[:, 0, 0], rotation[:, 0, 2] = torch.cos(yaw), torch.sin(yaw)
    rotation[:, 1, 0], rotation[:, 1, 2] = -torch.sin(yaw), torch.cos(yaw)
    rotation[:, 2, 1] = -1
    cam_to_lidar = torch.eye(4).repeat(b, c, 1, 1)
    cam_to_lidar[:, :, :3, :3] = rotation
    cam_to_lidar[:, :, :3, 3] = torch.randn(b, c, 3, generator=gen) * 0.5
    k = torch.tensor([[0.5 * w, 0, 0.5 * w], [0, 0.5 * w, 0.5 * h], [0, 0, 1]]).repeat(b, c, 1, 1)
    return k, cam_to_lidar


def test_compiled_path_gives_torchs_image_and_leaves_points_at_pixel_edges_to_torch(monkeypatch):
    """Two frames of six 97 x 157 maps (ragged rows for the vector loops): the compiled image equals the
    differentiable path's and the torch inference path's bit for bit; some points fell within the slack of a
    pixel edge and went back to torch's own functions, and without that step the image would differ."""
    gen = torch.Generator().manual_seed(3)
    b, h, w = 2, 97, 157
    depth = torch.rand(b, 6, h, w, generator=gen) * 95 + 0.2  # some beyond the 80 m range
    k, cam_to_lidar = _surround_rig(b, h, w, gen)
    valid = torch.rand(b, 6, h, w, generator=gen) > 0.1
    left_sizes = []
    project_left = pseudo._project_left
    monkeypatch.setattr(pseudo, "_project_left", lambda left, *a: (left_sizes.append(left.numel()),
                                                                    project_left(left, *a)))
    fast = pseudo_depth_range_image(depth, k, cam_to_lidar, valid=valid, compiled=True)
    assert torch.equal(fast, pseudo_depth_range_image(depth, k, cam_to_lidar, valid=valid, compiled=False))
    trained = pseudo_depth_range_image(depth.clone().requires_grad_(True), k, cam_to_lidar, valid=valid)
    assert torch.equal(fast, trained.detach())
    print(f"{sum(left_sizes)} points left to torch")
    assert sum(left_sizes) > 50, left_sizes  # ~0.1 % of the 183k points
    assert (fast > 0).sum() > 50_000 and fast.max() < 80
    # The same without the valid mask, as the default path on the CPU.
    assert torch.equal(pseudo_depth_range_image(depth, k, cam_to_lidar),
                       pseudo_depth_range_image(depth, k, cam_to_lidar, compiled=False))

    monkeypatch.setattr(pseudo, "_project_left", lambda *a: None)
    assert not torch.equal(fast, pseudo_depth_range_image(depth, k, cam_to_lidar, valid=valid, compiled=True))


@numba.njit
def _polynomial_angles(y, x, sine, atan_c, asin_c, limit):
    atan, pitch = np.empty_like(y), np.empty_like(y)
    for i in range(y.shape[0]):
        atan[i], pitch[i] = _atan2(y[i], x[i], atan_c), _asin(sine[i], asin_c, limit)
    return atan, pitch


def test_polynomial_angles_plus_torchs_error_stay_within_a_quarter_of_the_slack():
    rng = np.random.default_rng(8)
    n = 2_000_000
    x, y = (rng.normal(size=(2, n)) * np.exp(rng.uniform(-8, 5, (2, n)))).astype(np.float32)
    sine = rng.uniform(-pseudo._ASIN_LIMIT, pseudo._ASIN_LIMIT, n).astype(np.float32)
    atan, pitch = _polynomial_angles(y, x, sine, pseudo._ATAN, pseudo._ASIN, np.float32(pseudo._ASIN_LIMIT))
    true_atan, true_pitch = np.arctan2(y.astype(np.float64), x), np.arcsin(sine.astype(np.float64))
    torch_atan = torch.atan2(torch.from_numpy(y), torch.from_numpy(x)).numpy()
    torch_pitch = torch.asin(torch.from_numpy(sine)).numpy()
    atan_error = np.abs(atan - true_atan).max() + np.abs(torch_atan - true_atan).max()
    pitch_error = np.abs(pitch - true_pitch).max() + np.abs(torch_pitch - true_pitch).max()
    assert atan_error < pseudo._ATAN_SLACK / 4, atan_error
    assert pitch_error < pseudo._ASIN_SLACK / 4, pitch_error
    print(f"atan2 {atan_error:.2e}, asin {pitch_error:.2e} rad")
    # Beyond the limit the polynomial asin gives +-pi/2: outside the field of view the path accepts.
    assert math.degrees(math.asin(pseudo._ASIN_LIMIT)) > pseudo._COMPILED_FOV_DEG + 1


def test_compiled_path_refuses_a_wide_field_of_view_and_takes_torch_by_default():
    gen = torch.Generator().manual_seed(4)
    depth = torch.rand(1, 6, 20, 30, generator=gen) * 20 + 1
    k, cam_to_lidar = _surround_rig(1, 20, 30, gen)
    wide = RangeImageSpec(height=64, fov_up_deg=45.0, fov_down_deg=-30.0)
    with pytest.raises(ValueError, match=r"field of view.*-30\.\.45"):
        pseudo_depth_range_image(depth, k, cam_to_lidar, wide, compiled=True)
    image = pseudo_depth_range_image(depth, k, cam_to_lidar, wide)  # torch's path
    assert image.shape == (1, 1, 64, 1056) and (image > 0).sum() > 500
    assert PSEUDO_RANGE_SPEC.fov_up_deg <= pseudo._COMPILED_FOV_DEG
