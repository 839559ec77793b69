"""einet.geometry against cases computed by hand, in NumPy and torch."""

import math

import numpy as np
import pytest
import torch

from einet.geometry import (
    RangeImageSpec,
    compose,
    invert_transform,
    make_transform,
    matrix_to_quat,
    pinhole_project,
    quat_to_matrix,
    range_image,
    spherical_project,
    transform_points,
)

S = math.sqrt(0.5)


@pytest.mark.parametrize("lib", ["numpy", "torch"])
def test_quaternion_hand_cases(lib):
    arr = np.asarray if lib == "numpy" else (lambda x: torch.tensor(x, dtype=torch.float64))
    rz90 = quat_to_matrix(arr([S, 0, 0, S]))  # 90° about z
    np.testing.assert_allclose(np.asarray(rz90), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    rx180 = quat_to_matrix(arr([0, 1, 0, 0]))
    np.testing.assert_allclose(np.asarray(rx180), np.diag([1, -1, -1]), atol=1e-12)
    # Unnormalised input is normalised first.
    np.testing.assert_allclose(np.asarray(quat_to_matrix(arr([2.0, 0, 0, 0]))), np.eye(3), atol=1e-12)


def test_matrix_to_quat_round_trip_numpy_and_torch():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, :1])
    back = matrix_to_quat(quat_to_matrix(q))
    np.testing.assert_allclose(back, q, atol=1e-9)
    back_t = matrix_to_quat(quat_to_matrix(torch.tensor(q)))
    np.testing.assert_allclose(back_t.numpy(), q, atol=1e-9)
    # 180° rotations (w = 0) are the unstable case of naive formulas.
    np.testing.assert_allclose(matrix_to_quat(np.diag([1.0, -1, -1])), [0, 1, 0, 0], atol=1e-12)


def test_transform_compose_invert_by_hand():
    t = make_transform(np.array([S, 0, 0, S]), np.array([1.0, 2.0, 3.0]))  # rotate 90° about z, then shift
    p = np.array([[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(transform_points(t, p), [[1.0, 3.0, 3.0]], atol=1e-12)
    np.testing.assert_allclose(transform_points(invert_transform(t), [[1.0, 3.0, 3.0]] * np.ones((1, 3))), p,
                               atol=1e-12)
    np.testing.assert_allclose(compose(t, invert_transform(t)), np.eye(4), atol=1e-12)
    shift = make_transform(np.eye(3), np.array([0.0, 0.0, 1.0]))
    # compose(A, B) applies B first: shift up, then rotate+translate.
    np.testing.assert_allclose(transform_points(compose(t, shift), p), [[1.0, 3.0, 4.0]], atol=1e-12)
    # Extra columns (intensity) ride along unchanged.
    np.testing.assert_allclose(transform_points(t, np.array([[1.0, 0, 0, 7.0]])), [[1.0, 3.0, 3.0, 7.0]])


def test_pinhole_by_hand():
    k = np.array([[100.0, 0, 50], [0, 100, 25], [0, 0, 1]])
    uv, depth = pinhole_project(np.array([[1.0, 0.5, 2.0], [0, 0, 4.0]]), k)
    np.testing.assert_allclose(uv, [[100.0, 50.0], [50.0, 25.0]])
    np.testing.assert_allclose(depth, [2.0, 4.0])
    uv_t, _ = pinhole_project(torch.tensor([[1.0, 0.5, 2.0]]), torch.tensor(k, dtype=torch.float32))
    np.testing.assert_allclose(uv_t.numpy(), [[100.0, 50.0]], rtol=1e-6)


def test_spherical_projection_by_hand():
    spec = RangeImageSpec(height=32, width=1056, fov_up_deg=10, fov_down_deg=-30, max_range=80)
    # LIDAR_TOP frame: y forward, x right. Forward lands in the centre column, right at 3/4.
    pts = np.array([[0.0, 10, 0], [10.0, 0, 0], [-10.0, 0, 0], [0, 10, 10 * math.tan(math.radians(9.99))],
                    [0, 10, -10 * math.tan(math.radians(29.99))], [0, 100.0, 0]])
    rows, cols, rng, valid = spherical_project(pts, spec)
    assert cols[0] == 528 and cols[1] == 792 and cols[2] == 264
    assert rows[0] == 8  # pitch 0: (1 - 30/40) * 32
    assert rows[3] == 0 and rows[4] == 31
    np.testing.assert_allclose(rng[:2], [10.0, 10.0])
    assert valid.tolist() == [True] * 5 + [False]  # beyond max_range


def test_points_outside_the_field_of_view_are_clamped_or_dropped():
    pts = np.array([[0.0, 10, 10 * math.tan(math.radians(20))], [0, 10, -10 * math.tan(math.radians(45))],
                    [0, 10, 0]])  # 20 degrees up, 45 down, level
    clamp = RangeImageSpec(height=32, width=1056)
    rows, _, _, valid = spherical_project(pts, clamp)
    assert rows.tolist() == [0, 31, 8] and valid.tolist() == [True, True, True]  # LCPR's edge rows
    rows, _, _, valid = spherical_project(pts, RangeImageSpec(height=32, width=1056, outside="drop"))
    assert valid.tolist() == [False, False, True] and rows[2] == 8
    image = range_image(pts, RangeImageSpec(height=32, width=1056, outside="drop"))
    assert (image[0] > 0).sum() == 1
    wide = RangeImageSpec(height=32, width=1056, fov_up_deg=25, outside="drop")
    rows, _, _, valid = spherical_project(pts, wide)
    assert valid.tolist() == [True, False, True] and rows[0] == 2 and rows[2] == 14  # (1 - 50/55) 32 = 2.9
    with pytest.raises(ValueError, match="outside"):
        RangeImageSpec(outside="wrap")


def test_range_image_nearest_wins_and_carries_features():
    spec = RangeImageSpec(height=4, width=8, fov_up_deg=10, fov_down_deg=-10, max_range=80)
    pts = np.array([[0.0, 20, 0], [0.0, 10, 0], [10.0, 0, 0]])
    feats = np.array([[1.0], [2.0], [3.0]])
    img = range_image(pts, spec, features=feats)
    assert img.shape == (2, 4, 8)
    assert img[0, 2, 4] == 10.0 and img[1, 2, 4] == 2.0  # the nearer of the two forward points
    assert img[0, 2, 6] == 10.0 and img[1, 2, 6] == 3.0
    assert (img[0] >= 0).sum() == 2 and (img[0][img[0] < 0] == -1).all()
    masked = range_image(pts, spec, valid=np.array([True, False, True]))
    assert masked[0, 2, 4] == 20.0


def test_range_image_torch_matches_numpy_and_has_gradients():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-40, 40, size=(2, 3000, 3))
    pts[..., 2] *= 0.2
    spec = RangeImageSpec()
    pts[:, 2000:2100] = pts[:, 1900:2000]  # exact ties: the lower index wins, on both paths
    feats = rng.uniform(0, 1, size=(2, 3000, 2))
    ref = range_image(pts, spec, features=feats)  # NumPy
    np.testing.assert_array_equal(ref[1], range_image(pts[1], spec, features=feats[1]))  # the batch's 2nd scan
    t = torch.tensor(pts, requires_grad=True)
    out = range_image(t, spec, features=torch.tensor(feats))
    np.testing.assert_allclose(out.detach().numpy(), ref, atol=1e-9)
    tied = set(np.round(ref[0, 1][ref[0, 0] >= 0], 12))
    assert not tied & set(np.round(feats[0, 2000:2100, 0], 12)) and tied & set(np.round(feats[0, 1900:2000, 0], 12))
    out[:, 0].clamp(min=0).sum().backward()
    winners = int((ref[:, 0] >= 0).sum())
    moved = int((t.grad.abs().sum(-1) > 0).sum())
    assert moved == winners  # exactly one point per filled pixel receives gradient


@pytest.mark.parametrize("lib", ["numpy", "torch"])
def test_nearest_per_pixel_equals_a_sort_and_first_on_random_bins(lib):
    """Two scatter-mins against the plain reference: sort by (bin, depth, index), take each bin's first."""
    from einet.geometry import nearest_per_pixel

    rng = np.random.default_rng(7)
    for n, bins in ((0, 5), (1, 1), (5000, 300), (20000, 20000)):
        pixel = rng.integers(0, bins, n)
        depth = rng.choice(np.linspace(0, 10, 50), n).astype(np.float32)  # many exact ties
        order = np.lexsort((np.arange(n), depth, pixel))
        first = np.r_[True, pixel[order][1:] != pixel[order][:-1]] if n else np.zeros(0, bool)
        want = np.full(bins, -1)
        want[pixel[order][first]] = order[first]
        got = (nearest_per_pixel(pixel, depth, bins) if lib == "numpy" else
               nearest_per_pixel(torch.from_numpy(pixel), torch.from_numpy(depth), bins).numpy())
        np.testing.assert_array_equal(got, want)


def test_nearest_per_pixel_refuses_bins_outside_the_image():
    from einet.geometry import nearest_per_pixel

    assert nearest_per_pixel(np.array([2, 0, 2]), np.array([5.0, 1.0, 3.0]), 4).tolist() == [1, -1, 2, -1]
    with pytest.raises(ValueError, match=r"\[0, 4\)"):
        nearest_per_pixel(np.array([0, 4]), np.array([1.0, 1.0]), 4)
    with pytest.raises(ValueError, match=r"\[0, 4\)"):  # NumPy would wrap a negative bin
        nearest_per_pixel(np.array([-1]), np.array([1.0]), 4)


def test_back_project_inverts_pinhole_project():
    from einet.geometry import back_project

    k = torch.tensor([[50.0, 0, 32], [0, 60, 18], [0, 0, 1]], dtype=torch.float64)
    depth = torch.rand(2, 36, 64, dtype=torch.float64) * 20 + 1
    points = back_project(depth, k)
    assert points.shape == (2, 36 * 64, 3)
    uv, z = pinhole_project(points, k)
    v, u = torch.meshgrid(torch.arange(36) + 0.5, torch.arange(64) + 0.5, indexing="ij")
    torch.testing.assert_close(uv[1], torch.stack([u, v], -1).reshape(-1, 2).double())
    torch.testing.assert_close(z, depth.reshape(2, -1))
