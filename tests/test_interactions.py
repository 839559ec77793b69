"""The explicit interactions: sparse depth, appearance rendering, pseudo depth -> range, reprojection."""

import math

import numpy as np
import pytest
import torch

from einet.geometry import (
    LIDAR_RANGE_SPEC,
    PSEUDO_RANGE_SPEC,
    RangeImageSpec,
    invert_transform,
    make_transform,
    range_image,
    transform_points,
)
from einet.models.einet.pseudo_depth import pseudo_depth_range_image
from einet.preprocess import (
    lidar_range_image,
    remove_close,
    render_appearance,
    rendered_range_image,
    sparse_depth,
)

# A camera looking along the LiDAR's y axis (forward): camera x = lidar x, camera y = -lidar z, z = lidar y.
CAM_TO_LIDAR = make_transform(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]), np.zeros(3))
K = np.array([[50.0, 0, 32], [0, 50, 18], [0, 0, 1]])


def test_remove_close_is_the_devkit_box():
    pts = np.array([[1.0, 1.0, 0], [2.5, 0, 0], [0, -1.9, 5], [-3, 3, 0]])
    assert remove_close(pts).tolist() == [[2.5, 0, 0], [-3, 3, 0]]
    assert lidar_range_image(pts).shape == (1, 32, 1056)


def test_sparse_depth_by_hand():
    lidar_to_cam = invert_transform(CAM_TO_LIDAR)[None]
    pts = np.array([[0.0, 10, 0], [0.0, 20, 0], [2.0, 10, -1], [0, -5, 0]])  # the second hides behind the first
    depth = sparse_depth(pts, K[None], lidar_to_cam, 36, 64)
    assert depth.shape == (1, 36, 64)
    assert depth[0, 18, 32] == 10.0  # nearest wins; the point behind the camera is dropped
    assert depth[0, 18 + 5, 32 + 10] == 10.0  # u = 32 + 50 * 2 / 10, v = 18 + 50 * 1 / 10
    assert (depth > 0).sum() == 2


def test_sparse_depth_targets_equal_a_sort_and_first_per_pixel():
    """The nearest depth per hit pixel equals what np.lexsort and taking each pixel's first entry give,
    with pixels hit many times (a wall filling the view), at the same depth or another."""
    from einet.preprocess.cameras import CameraProjection
    from einet.preprocess.depth import sparse_depth_targets

    rng = np.random.default_rng(0)
    h, w, m = 35, 64, 30000
    camera = np.sort(rng.integers(0, 6, m))
    u, v = rng.uniform(0, w, m).astype(np.float32), rng.uniform(0, h, m).astype(np.float32)
    u[:2000], v[:2000] = rng.uniform(10, 12, 2000), rng.uniform(5, 6, 2000)  # one crowded patch
    depth = rng.uniform(0.05, 80, m).astype(np.float32)
    depth[2000:2050] = depth[2100:2150]
    u[2000:2050], v[2000:2050], camera[2000:2050] = u[2100:2150], v[2100:2150], camera[2100:2150]
    pixels, values = sparse_depth_targets(CameraProjection(camera, np.arange(m), u, v, depth), h, w)
    ok = depth > 0.1
    flat = (camera * h + np.floor(v).astype(int)) * w + np.floor(u).astype(int)
    order = np.lexsort((depth[ok], flat[ok]))
    sorted_pixels = flat[ok][order]
    first = np.r_[True, sorted_pixels[1:] != sorted_pixels[:-1]]
    np.testing.assert_array_equal(pixels, sorted_pixels[first])
    np.testing.assert_array_equal(values, depth[ok][order][first])
    empty = sparse_depth_targets(CameraProjection(camera[:0], camera[:0], u[:0], v[:0], depth[:0]), h, w)
    assert [len(a) for a in empty] == [0, 0]


def test_appearance_takes_the_camera_nearest_the_centre():
    # Two cameras: the first looks forward, the second is turned 30 degrees to the right.
    turn = make_transform(np.array([[math.cos(-0.52), -math.sin(-0.52), 0], [math.sin(-0.52), math.cos(-0.52), 0],
                                    [0, 0, 1.0]]), np.zeros(3))
    cams_to_lidar = np.stack([CAM_TO_LIDAR, turn @ CAM_TO_LIDAR])
    lidar_to_cams = np.stack([invert_transform(t) for t in cams_to_lidar])
    images = np.stack([np.full((36, 64, 3), 200, np.uint8), np.full((36, 64, 3), 50, np.uint8)])
    pts = np.array([[0.0, 10, 0], [4.0, 10, 0], [6.0, 10, 0], [0, -10, 0]])
    rgb, visible = render_appearance(pts, images, np.stack([K, K]), lidar_to_cams)
    assert visible.tolist() == [True, True, True, False]
    assert np.allclose(rgb[0], 200 / 255) and np.allclose(rgb[2], 50 / 255)  # 31 deg off: second camera's centre
    ri = rendered_range_image(pts, images, np.stack([K, K]), lidar_to_cams)
    assert ri.shape == (5, 32, 1056)
    filled = ri[0] > 0
    assert filled.sum() == 4 and set(np.unique(ri[4][filled])) == {0.0, 1.0}


def test_camera_projection_keeps_the_pairs_inside_each_image():
    from einet.geometry import pinhole_project, transform_points
    from einet.preprocess.cameras import project_to_cameras

    rng = np.random.default_rng(3)
    pts = rng.uniform(-40, 40, (3000, 3)).astype(np.float32)
    turn = make_transform(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), np.array([0.3, -0.2, 0.1]))
    lidar_to_cams = np.stack([invert_transform(CAM_TO_LIDAR), invert_transform(turn @ CAM_TO_LIDAR)])
    proj = project_to_cameras(pts, np.stack([K, K]), lidar_to_cams, (64, 36), min_depth=0.5)
    for c in range(2):
        uv, depth = pinhole_project(transform_points(lidar_to_cams[c], pts.astype(np.float64)), K)
        inside = (depth > 0.5) & (uv >= 0).all(1) & (uv < [64, 36]).all(1)
        mine = proj.camera == c
        assert proj.point[mine].tolist() == np.flatnonzero(inside).tolist()
        np.testing.assert_allclose(proj.u[mine], uv[inside, 0], atol=1e-3)
        np.testing.assert_allclose(proj.v[mine], uv[inside, 1], atol=1e-3)
        np.testing.assert_allclose(proj.depth[mine], depth[inside], rtol=1e-5)


def test_rendering_colours_only_the_pixel_winners_and_changes_nothing():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-30, 30, (4000, 3))
    pts[:, 2] = rng.uniform(-3, 2, 4000)
    turn = make_transform(np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), np.zeros(3))
    lidar_to_cams = np.stack([invert_transform(CAM_TO_LIDAR), invert_transform(turn @ CAM_TO_LIDAR)])
    images = rng.integers(0, 256, (2, 36, 64, 3), dtype=np.uint8)
    ks = np.stack([K, K])
    kept = remove_close(pts)
    rgb, visible = render_appearance(kept, images, ks, lidar_to_cams)  # every point coloured
    features = np.concatenate([rgb, visible[:, None]], 1)
    expected = range_image(kept.astype(np.float32), LIDAR_RANGE_SPEC, features=features)
    got = rendered_range_image(pts, images, ks, lidar_to_cams)
    np.testing.assert_array_equal(got, expected)
    assert 100 < (got[4] == 1).sum() < (got[0] > 0).sum()  # some pixels coloured, not all
    partial, seen = render_appearance(kept, images, ks, lidar_to_cams, needed=np.arange(len(kept)) < 100)
    assert not seen[100:].any() and (partial[100:] == 0).all()
    assert (seen[:100] == visible[:100]).all() and np.array_equal(partial[:100], rgb[:100])


def test_bilinear_sampling_by_hand():
    from einet.preprocess.appearance import bilinear

    h, w = 4, 5
    ramp = np.arange(w, dtype=np.uint8)[None, :, None] * 10 + np.arange(h, dtype=np.uint8)[:, None, None]
    stack = np.stack([np.repeat(ramp, 3, axis=2), np.repeat(ramp + 100, 3, axis=2)])
    u = np.array([0.5, 1.0, 4.5, 9.0, 2.5])  # a pixel centre, between two columns, the right edge, beyond it
    v = np.array([0.5, 0.5, 3.5, 0.5, 2.0])
    out = bilinear(stack, np.array([0, 0, 0, 0, 1]), u, v)
    # value = 10 * (u - 0.5) + (v - 0.5), clamped to the image; the last sample reads the second image.
    assert np.allclose(out[:, 0], [0, 5, 43, 40, 121.5]) and np.allclose(out[:, 0], out[:, 2])
    with pytest.raises(ValueError, match="image indices"):  # past the last image
        bilinear(stack, np.array([2]), u[:1], v[:1])


def test_pseudo_depth_range_image_by_hand_and_gradients():
    h, w = 36, 64
    depth = torch.full((1, 1, h, w), 10.0, requires_grad=True)
    k = torch.tensor(K)[None, None]
    t = torch.tensor(CAM_TO_LIDAR)[None, None]
    ri = pseudo_depth_range_image(depth.double(), k, t, PSEUDO_RANGE_SPEC)
    assert ri.shape == (1, 1, 352, 1056)
    # Rays near the image centre look straight ahead: around column 528 (forward), range ~ depth = 10 m.
    row = int((1 - (0 + math.radians(30)) / math.radians(40)) * 352)
    window = ri[0, 0, row - 6:row + 7, 522:535]  # a camera pixel spans ~10 rows and ~3 columns here
    assert window.max().item() == pytest.approx(10.0, abs=0.05) and window.min().item() >= -1
    assert (ri > 0).sum() > 1000
    ri.clamp(min=0).sum().backward()
    assert depth.grad.abs().sum() > 0


def test_pseudo_depth_batches_cameras_and_masks():
    b, c, h, w = 2, 6, 22, 40
    depth = torch.rand(b, c, h, w) * 30 + 1
    yaw = torch.linspace(0, 2 * math.pi, c + 1)[:-1]
    rot = torch.zeros(c, 3, 3)
    rot[:, 0, 0], rot[:, 0, 2] = torch.cos(yaw), torch.sin(yaw)
    rot[:, 1, 0], rot[:, 1, 2] = -torch.sin(yaw), torch.cos(yaw)
    rot[:, 2, 1] = -1
    cam_to_lidar = torch.eye(4).repeat(b, c, 1, 1)
    cam_to_lidar[:, :, :3, :3] = rot
    k = torch.tensor([[20.0, 0, 20], [0, 20, 11], [0, 0, 1]]).repeat(b, c, 1, 1)
    full = pseudo_depth_range_image(depth, k, cam_to_lidar)
    none = pseudo_depth_range_image(depth, k, cam_to_lidar, valid=torch.zeros(b, c, h, w, dtype=torch.bool))
    assert full.shape == (2, 1, 352, 1056) and (full[0] > 0).sum() > 2000
    assert (none == -1).all()
    # Each batch element is projected on its own.
    one = pseudo_depth_range_image(depth[1:], k[1:], cam_to_lidar[1:])
    assert torch.equal(one[0], full[1])


def test_pseudo_depth_equals_the_generic_projection_and_sends_gradient_to_winners():
    """The transform equals `range_image` of the points back-projected the slow way (pixel by pixel through
    K^-1), and exactly one depth per filled pixel receives gradient."""
    b, c, h, w = 2, 3, 200, 90
    gen = torch.Generator().manual_seed(1)
    depth = (torch.rand(b, c, h, w, generator=gen, dtype=torch.float64) * 90 + 0.5).requires_grad_(True)
    yaw = torch.tensor([0.0, 2.0, 4.0])
    cam_to_lidar = torch.eye(4).repeat(b, c, 1, 1)
    cam_to_lidar[:, :, 0, 0], cam_to_lidar[:, :, 0, 2] = torch.cos(yaw), torch.sin(yaw)
    cam_to_lidar[:, :, 1, 0], cam_to_lidar[:, :, 1, 2] = -torch.sin(yaw), torch.cos(yaw)
    cam_to_lidar[:, :, 2, 1] = -1
    cam_to_lidar[:, :, :3, 3] = torch.tensor([0.4, 1.1, -0.2])
    k = torch.tensor([[60.0, 0, 45], [0, 60, 100], [0, 0, 1]]).repeat(b, c, 1, 1)
    valid = torch.rand(b, c, h, w, generator=gen) > 0.2
    image = pseudo_depth_range_image(depth, k, cam_to_lidar, valid=valid)
    v, u = torch.meshgrid(torch.arange(h) + 0.5, torch.arange(w) + 0.5, indexing="ij")
    pix = torch.stack([u, v, torch.ones_like(u)], -1).reshape(-1, 3).double()
    cams = (torch.linalg.inv(k.double())[:, :, None] @ pix[..., None])[..., 0] * depth.detach().reshape(b, c, -1, 1)
    pts = cams @ cam_to_lidar[..., :3, :3].double().transpose(-1, -2) + cam_to_lidar[:, :, None, :3, 3].double()
    generic = range_image(pts.reshape(b, -1, 3), PSEUDO_RANGE_SPEC, valid=valid.reshape(b, -1))
    assert ((image > 0) == (generic > 0)).float().mean() > 0.9999
    both = (image > 0) & (generic > 0)
    assert torch.allclose(image[both], generic[both], atol=1e-9)
    assert (image > 80).sum() == 0 and (image > 0).sum() > 10000
    image.clamp(min=0).sum().backward()
    assert int((depth.grad != 0).sum()) == int((image > 0).sum())


def test_reprojection_identity_and_pose_gradient():
    rng = np.random.default_rng(0)
    pts = torch.tensor(rng.uniform(-30, 30, (1, 2000, 3)))
    pts[..., 2] *= 0.1
    same = range_image(transform_points(torch.eye(4, dtype=torch.float64)[None], pts), LIDAR_RANGE_SPEC)
    assert torch.equal(same, range_image(pts, LIDAR_RANGE_SPEC))
    shift = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    pose = torch.eye(4, dtype=torch.float64)[None].clone()
    pose = pose + torch.nn.functional.pad(shift.view(1, 3, 1), (3, 0, 0, 1))
    out = range_image(transform_points(pose, pts), RangeImageSpec())
    out.clamp(min=0).sum().backward()
    assert shift.grad.abs().sum() > 0


def test_round_trip_world_depth_to_range_image_agrees_with_lidar(tiny_world):
    """A depth map rendered from the world's geometry, turned into a range image, matches the LiDAR's."""
    from einet.nuscenes import NuScenesReader, read_lidar
    from einet.synth.checks import camera_depth_maps

    reader = NuScenesReader(tiny_world)
    diffs = []
    for frame in reader.frames()[10::160]:
        depth = torch.tensor(camera_depth_maps(tiny_world, frame))[None]
        k = torch.tensor(np.stack([c.intrinsics for c in frame.cameras]))[None]
        t = torch.tensor(np.stack([frame.camera_to_lidar(i) for i in range(6)]))[None]
        pseudo = pseudo_depth_range_image(depth, k, t, LIDAR_RANGE_SPEC, valid=depth > 0)[0, 0].numpy()
        lidar = lidar_range_image(read_lidar(reader.path(frame.lidar)))[0]
        both = (pseudo > 0) & (lidar > 0)
        assert both.sum() > 5000
        diffs.append(np.abs(pseudo[both] - lidar[both]))
    median = float(np.median(np.concatenate(diffs)))
    print(f"round trip: median |pseudo - lidar| range = {median:.3f} m")
    assert median < 0.15


def test_cvtnet_inputs_by_hand_and_yaw_shift():
    from einet.preprocess import cvtnet_inputs

    pts = np.array([[0.01, 10, 0.5], [0.01, 10, 3.0], [0.01, 40, -1.5], [10.0, 0.01, 6.0]])
    x = cvtnet_inputs(pts, sensor_height=2.0)
    assert x.shape == (10, 32, 1056)
    assert x[0].max() == pytest.approx(np.linalg.norm([0.01, 40, -1.5]))  # all points within 60 m
    assert (x[1] > 0).sum() == 3 and (x[3] > 0).sum() == 1  # three points in [0, 15) m, one in [30, 45)
    # BEV: the forward column holds the highest of the two 10 m points (3.0 + 2.0), radial row 10/60*32.
    row, col = int(10 / 60 * 32), 528
    assert x[5, row, col] == pytest.approx(5.0)
    assert x[7, row, col] == pytest.approx(5.0) and x[6, row, col] == 0  # both in the [0, 4) m slice
    # A yaw rotation by whole columns shifts every channel alike.
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-50, 50, (3000, 3)) * [1, 1, 0.1]
    step = 2 * math.pi / 1056 * 100
    c, s = math.cos(step), math.sin(step)
    turned = cloud @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
    a, b = cvtnet_inputs(cloud), cvtnet_inputs(turned)
    same = np.isclose(np.roll(a, -100, axis=2), b, atol=1e-4).mean()
    assert same > 0.99


def test_occupancy_grid():
    from einet.preprocess import occupancy_grid

    grid = occupancy_grid(np.array([[0.0, 10, 0], [0.1, 10.1, 0.05], [0, 100, 0], [-35.9, 35.9, 7.9]]))
    assert grid.shape == (72, 72, 48) and grid.dtype == np.uint8
    assert grid.sum() == 2  # two points share a voxel, one is outside the grid


def test_geometry_stays_float32_under_bfloat16_autocast():
    """Under bf16 autocast (as training on a GPU runs), the pseudo range image, PoseNet's pose composition and
    the reprojection are the float32 ones: a bf16 matrix product would move points by centimetres."""
    from einet.models.einet.posenet import PoseNet
    from einet.models.losses import reprojection_loss

    gen = torch.Generator().manual_seed(0)
    depth = torch.rand(1, 2, 24, 40, generator=gen) * 30 + 1
    k = torch.tensor([[20.0, 0, 20], [0, 20, 12], [0, 0, 1]]).repeat(1, 2, 1, 1)
    cam_to_lidar = torch.tensor(CAM_TO_LIDAR, dtype=torch.float32).repeat(1, 2, 1, 1)
    cam_to_lidar[0, 1, :3, 3] = torch.tensor([0.3, 1.7, -0.2])
    plain = pseudo_depth_range_image(depth, k, cam_to_lidar)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        mixed = pseudo_depth_range_image(depth, k, cam_to_lidar)
        posenet = PoseNet(8, 8)
        features = torch.rand(2, 6, 8, 3, 4, generator=gen)
        lidar_to_ego = torch.eye(4).repeat(2, 1, 1)
        lidar_to_ego[:, :3, 3] = torch.tensor([0.9, 0.0, 1.8])
        motion = posenet(features, features, lidar_to_ego)
        ranges = torch.rand(2, 32, 1056, generator=gen) * 40
        loss = reprojection_loss(ranges, ranges, motion)
    assert mixed.dtype == torch.float32 and torch.equal(mixed, plain)
    assert motion.dtype == torch.float32 and loss.dtype == torch.float32
    assert torch.allclose(motion, posenet(features, features, lidar_to_ego), atol=1e-3)  # convs in bf16 only
