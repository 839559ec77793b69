"""Cross-checks against nuscenes-devkit 1.2.0 (skipped where it is not installed).

The devkit must load the synthetic world, and our reader must agree with it on every keyframe's files,
transforms and timestamps.
"""

import numpy as np
import pytest

from einet.geometry import invert_transform, make_transform, pinhole_project, transform_points
from einet.nuscenes import CAMERAS, NuScenesReader, read_lidar

nuscenes = pytest.importorskip("nuscenes", reason="nuscenes-devkit is not installed")
from nuscenes.nuscenes import NuScenes  # noqa: E402
from nuscenes.utils.data_classes import LidarPointCloud  # noqa: E402

pytestmark = pytest.mark.devkit
VERSION = "v1.0-trainval"


@pytest.fixture(scope="module")
def both(tiny_world):
    return NuScenes(VERSION, str(tiny_world), verbose=False), NuScenesReader(tiny_world, VERSION)


def _matrix(record):
    return make_transform(np.asarray(record["rotation"], float), np.asarray(record["translation"], float))


def test_reader_agrees_with_devkit_on_every_keyframe(both):
    nusc, reader = both
    frames = reader.frames()
    assert len(frames) == len(nusc.sample)
    for frame in frames:
        sample = nusc.get("sample", frame.sample_token)
        assert sample["timestamp"] == frame.timestamp
        assert nusc.get("scene", sample["scene_token"])["name"] == frame.scene_name
        for sensor in (frame.lidar, *frame.cameras):
            sd = nusc.get("sample_data", sample["data"][sensor.channel])
            assert sd["token"] == sensor.token and sd["filename"] == sensor.filename
            assert sd["timestamp"] == sensor.timestamp
            assert nusc.get_sample_data_path(sd["token"]) == str(reader.path(sensor))
            cs = nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
            pose = nusc.get("ego_pose", sd["ego_pose_token"])
            np.testing.assert_allclose(sensor.sensor_to_ego, _matrix(cs), atol=1e-9)
            np.testing.assert_allclose(sensor.ego_to_global, _matrix(pose), atol=1e-9)
            if sensor.intrinsics is not None:
                np.testing.assert_allclose(sensor.intrinsics, cs["camera_intrinsic"])


def test_devkit_reads_every_keyframe(both, tmp_path):
    nusc, reader = both
    explorer = nusc.explorer
    for i, sample in enumerate(nusc.sample):
        lidar_token = sample["data"]["LIDAR_TOP"]
        pc = LidarPointCloud.from_file(nusc.get_sample_data_path(lidar_token))
        assert pc.points.shape[0] == 4 and pc.points.shape[1] > 10000
        cam = CAMERAS[i % len(CAMERAS)]
        path, boxes, k = nusc.get_sample_data(sample["data"][cam])
        assert k.shape == (3, 3) and boxes == []
        points, coloring, image = explorer.map_pointcloud_to_image(lidar_token, sample["data"][cam])
        assert points.shape[1] > 100 and image.size == (192, 108)


def test_our_projection_equals_devkit_chain(both):
    """LiDAR -> ego(t_lidar) -> global -> ego(t_cam) -> camera, as map_pointcloud_to_image, before masking."""
    nusc, reader = both
    from pyquaternion import Quaternion

    for frame in reader.frames()[::97]:
        points = read_lidar(reader.path(frame.lidar))
        for index, cam in enumerate(frame.cameras):
            pc = LidarPointCloud(points[:, :4].T.copy())
            lidar_sd = nusc.get("sample_data", frame.lidar.token)
            cam_sd = nusc.get("sample_data", cam.token)
            for record, inverse in ((nusc.get("calibrated_sensor", lidar_sd["calibrated_sensor_token"]), False),
                                    (nusc.get("ego_pose", lidar_sd["ego_pose_token"]), False),
                                    (nusc.get("ego_pose", cam_sd["ego_pose_token"]), True),
                                    (nusc.get("calibrated_sensor", cam_sd["calibrated_sensor_token"]), True)):
                if inverse:
                    pc.translate(-np.array(record["translation"]))
                    pc.rotate(Quaternion(record["rotation"]).rotation_matrix.T)
                else:
                    pc.rotate(Quaternion(record["rotation"]).rotation_matrix)
                    pc.translate(np.array(record["translation"]))
            from nuscenes.utils.geometry_utils import view_points

            expected_uv = view_points(pc.points[:3], np.array(cam.intrinsics), normalize=True)[:2].T
            in_cam = transform_points(invert_transform(frame.camera_to_lidar(index)), points[:, :3].astype(float))
            uv, depth = pinhole_project(in_cam, cam.intrinsics)
            front = depth > 1.0  # the devkit keeps points beyond min_dist = 1 m
            np.testing.assert_allclose(depth, pc.points[2], atol=1e-4)
            # The devkit works in float32: agree to a hundredth of a pixel.
            np.testing.assert_allclose(uv[front], expected_uv[front], rtol=1e-4, atol=1e-2)


def test_metadata_only_world_is_nuscenes_shaped(micro_tables):
    """Radars and sweeps are listed as in nuScenes; the devkit and our reader agree on the keyframes."""
    nusc = NuScenes(VERSION, str(micro_tables), verbose=False)
    reader = NuScenesReader(micro_tables, VERSION)
    sweeps = [sd for sd in nusc.sample_data if not sd["is_key_frame"]]
    assert len(sweeps) > 5 * len(nusc.sample)
    assert set(nusc.sample[0]["data"]) == {*CAMERAS, "LIDAR_TOP", "RADAR_FRONT", "RADAR_FRONT_LEFT",
                                           "RADAR_FRONT_RIGHT", "RADAR_BACK_LEFT", "RADAR_BACK_RIGHT"}
    assert [f.sample_token for f in reader.frames()] == [s["token"] for sc in nusc.scene
                                                          for s in _scene_samples(nusc, sc)]
    # A sweep chain: prev/next link keyframes and sweeps of one channel in time order.
    lidar = nusc.get("sample_data", nusc.sample[5]["data"]["LIDAR_TOP"])
    after = nusc.get("sample_data", lidar["next"])
    assert not after["is_key_frame"] and after["timestamp"] - lidar["timestamp"] == 50000


def _scene_samples(nusc, scene):
    tok = scene["first_sample_token"]
    while tok:
        sample = nusc.get("sample", tok)
        yield sample
        tok = sample["next"]


def test_map_masks_put_every_drive_on_the_road(both):
    """The devkit reads our semantic-prior PNGs with its own convention (0.1 m/pixel, origin bottom-left)."""
    nusc, reader = both
    frames = reader.frames()
    for record in nusc.map:
        mask = record["mask"]
        logs = set(record["log_tokens"])
        xy = np.array([f.position[:2] for f in frames if f.log_token in logs])
        assert mask.is_on_mask(xy[:, 0], xy[:, 1]).mean() > 0.99
        assert not mask.is_on_mask(xy[:, 0] + 30, xy[:, 1] + 30).all()
