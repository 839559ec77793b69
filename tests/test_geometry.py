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
    ref = range_image(pts, spec, features=feats)  # NumPy: the compiled loops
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


def test_one_scan_pixels_are_numpys_also_at_pixel_edges():
    """One NumPy scan takes polynomial atan2 and asin and redoes the points near a pixel edge with NumPy's:
    its pixels must be the array-API path's (NumPy's) exactly, also at edges where libraries disagree (torch's
    float32 pixels differ there)."""
    from einet.geometry.projection import _pixels_of_one_scan

    rng = np.random.default_rng(3)
    spec = RangeImageSpec()
    n = 100_000
    fov_down, fov = math.radians(30), math.radians(40)
    # Directions within a few units in the last place of a column edge, or of a row edge, or neither.
    yaw = (rng.integers(0, spec.width + 1, n) * 2 / spec.width - 1) * math.pi + rng.normal(0, 3e-7, n)
    pitch = (1 - rng.integers(0, spec.height + 1, n) / spec.height) * fov - fov_down + rng.normal(0, 3e-7, n)
    yaw[n // 3:] = rng.uniform(-math.pi, math.pi, n - n // 3)
    pitch[: n // 3] = rng.uniform(-fov_down, fov - fov_down, n // 3)
    r = rng.uniform(0.5, 90, n)
    # yaw = -atan2(y', x') in the frame turned by -90 degrees, where x' = y and y' = -x
    points = np.stack([r * np.cos(pitch) * np.sin(yaw), r * np.cos(pitch) * np.cos(yaw), r * np.sin(pitch)], 1)
    points[:100] = 0.0  # the origin and the axes, where the sign of a zero decides atan2
    points[100:200, 0] = 0.0
    points[200:300, 1] = -0.0
    points = points.astype(np.float32)
    valid = rng.uniform(size=n) > 0.1

    pixel, ranges = _pixels_of_one_scan(points, spec, valid)
    rows, cols, want_ranges, ok = spherical_project(points, spec)
    want = np.where(ok & valid, rows * spec.width + cols, spec.height * spec.width)
    np.testing.assert_array_equal(pixel, want)
    np.testing.assert_array_equal(ranges, want_ranges)
    t_rows, t_cols, _, _ = spherical_project(torch.from_numpy(points), spec)
    assert ((t_rows.numpy() != rows) | (t_cols.numpy() != cols)).sum() > 50  # torch alone would move these
    for yaw_offset in (0, 90, 180):  # the other quarter turns, in float64
        other = RangeImageSpec(yaw_offset_deg=yaw_offset, max_range=79.9)
        rows, cols, _, ok = spherical_project(points.astype(np.float64), other)
        pixel, _ = _pixels_of_one_scan(points.astype(np.float64), other)
        np.testing.assert_array_equal(pixel, np.where(ok, rows * other.width + cols, other.height * other.width))


def test_approximate_angles_stay_far_inside_the_slack():
    """The polynomial atan2 and asin behind one scan's pixels are within 1e-8 rad of NumPy's float64 ones:
    far inside the 1e-7 (float64) and 1.5e-5 rad (float32) slack within which a pixel is redone exactly."""
    from einet.geometry.compiled import approximate_angles
    from einet.geometry.projection import _ATAN_COEFFICIENTS

    rng = np.random.default_rng(5)
    x, y = rng.normal(size=(2, 1_000_000)) * np.exp(rng.uniform(-10, 5, (2, 1_000_000)))
    sine = np.concatenate([rng.uniform(-1, 1, 999_996), [-1.0, 1.0, 0.0, -0.0]])
    atan, pitch = approximate_angles(x, y, sine, _ATAN_COEFFICIENTS)
    assert np.abs(atan - np.arctan2(y, x)).max() < 1e-8
    assert np.abs(pitch - np.arcsin(sine)).max() < 1e-8


def test_nearest_per_pixel_refuses_bins_outside_the_image():
    from einet.geometry import nearest_per_pixel

    assert nearest_per_pixel(np.array([2, 0, 2]), np.array([5.0, 1.0, 3.0]), 4).tolist() == [1, -1, 2, -1]
    with pytest.raises(ValueError, match=r"\[0, 4\)"):
        nearest_per_pixel(np.array([0, 4]), np.array([1.0, 1.0]), 4)
