"""Preprocessing speed: the per-frame geometry and the pseudo-depth transform, each beside a plain reference.

1. Geometry of one frame at nuScenes size (about 34k points, six 1600 x 900 images; JPEG decoding
   excluded): LiDAR range image + appearance rendering + sparse depth targets at 352 x 640. Reference: the
   straightforward way (LCPR's float32 sort-and-assign range image, a devkit-style projection per camera, nearest
   pixel colours, dense depth maps filled by sorted assignment).
   Timed twice: in alternation with the reference, and each call right after decoding the frame's six JPEGs
   with the reader's `read_image`, as `einet preprocess` runs it (the decoding, not timed, leaves the
   images and the geometry's own data out of the caches; the figure a user's preprocessing sees).
2. Pseudo depth -> 352 x 1056 range image from 6 x 352 x 640 depth maps, in torch on --device. Reference:
   the same in NumPy with sort-and-assign. The paper: 114.7 ms on an A100.
What a user waits for, `einet preprocess` end to end, is benchmarks/preprocess_end_to_end.py.

    python benchmarks/preprocess_speed.py [--device cuda]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from harness import print_table, save


def timed_pair(ours, reference, repeat: int, setup=None) -> tuple[float, float, object, object]:
    """Median seconds of `ours` and `reference`, run in alternation: this machine's speed drifts by tens of
    per cent within seconds, and alternating keeps the ratio fair. With `setup`, each call gets a fresh
    `setup()` (not timed) as its argument."""
    prepare = setup or (lambda: None)

    def call(fn):
        arg = prepare()
        t = time.perf_counter()
        result = fn(arg) if setup else fn()
        return result, time.perf_counter() - t

    call(ours), call(reference)  # warm-up
    t_ours, t_ref = [], []
    for _ in range(repeat):
        out, dt = call(ours)
        t_ours.append(dt)
        ref, dt = call(reference)
        t_ref.append(dt)
    return float(np.median(t_ours)), float(np.median(t_ref)), out, ref


def nuscenes_sized_frame(rng):
    from einet.geometry import compose, invert_transform
    from einet.nuscenes.schema import CAMERAS
    from einet.synth.rig import Rig

    rig = Rig(1600, 900)
    az = rng.uniform(-np.pi, np.pi, 34000)
    el = np.radians(rng.uniform(-30, 10, 34000))
    r = rng.uniform(2, 70, 34000)
    points = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)], 1)
    points = points.astype(np.float32)  # as read from a .pcd.bin
    lidar_to_ego = rig.lidar_to_ego()
    cams = [compose(invert_transform(rig.camera_to_ego(c)), lidar_to_ego) for c in CAMERAS]
    images = rng.integers(0, 255, (6, 900, 1600, 3), dtype=np.uint8)
    return points, images, np.stack([rig.camera_intrinsics(c) for c in CAMERAS]), np.stack(cams)


def photo_like_jpegs(rng, folder: Path, count: int = 6, size: tuple[int, int] = (1600, 900)) -> list[Path]:
    """JPEGs of smooth colour fields (coarse noise upsampled), which compress and decode like photographs;
    the uniform noise of `nuscenes_sized_frame` would make files several times larger than nuScenes'."""
    from PIL import Image

    paths = []
    for i in range(count):
        coarse = Image.fromarray(rng.integers(0, 255, (size[1] // 10, size[0] // 10, 3), dtype=np.uint8))
        paths.append(folder / f"cam{i}.jpg")
        coarse.resize(size, Image.BILINEAR).save(paths[-1], quality=90)
    return paths


def ours_geometry(points, images, k, lidar_to_cams):
    from einet.preprocess import remove_close, rendered_range_image
    from einet.preprocess.cameras import project_to_cameras
    from einet.preprocess.depth import sparse_depth_targets

    kept = remove_close(points)
    projection = project_to_cameras(kept, k, lidar_to_cams, images.shape[2:0:-1])
    rendered = rendered_range_image(kept, images, k, lidar_to_cams, projection=projection)
    depth = sparse_depth_targets(projection.scaled(640 / 1600, 352 / 900), 352, 640)
    return rendered, depth


def reference_range_image(points, h=32, w=1056, up=10.0, down=-30.0, max_range=80.0):
    """LCPR's approach: rotate, project, sort by decreasing depth, assign (the last write wins)."""
    x, y, z = points[:, 1], -points[:, 0], points[:, 2]  # the -90 degree yaw
    depth = np.linalg.norm(points[:, :3], axis=1)
    keep = (depth > 0) & (depth < max_range)
    x, y, z, depth = x[keep], y[keep], z[keep], depth[keep]
    fov = math.radians(up - down)
    u = np.clip(np.floor(0.5 * (-np.arctan2(y, x) / np.pi + 1) * w), 0, w - 1).astype(int)
    v = np.clip(np.floor((1 - (np.arcsin(z / depth) + math.radians(-down)) / fov) * h), 0, h - 1).astype(int)
    order = np.argsort(depth)[::-1]
    image = np.full((h, w), -1.0)
    image[v[order], u[order]] = depth[order]
    return image


def reference_geometry(points, images, k, lidar_to_cams):
    close = (np.abs(points[:, 0]) < 2) & (np.abs(points[:, 1]) < 2)
    kept = points[~close]
    image = reference_range_image(kept)
    colours, depths = [], []
    for img, kk, t in zip(images, k, lidar_to_cams):
        cam = kept @ t[:3, :3].T + t[:3, 3]
        uvw = cam @ kk.T
        uv = uvw[:, :2] / uvw[:, 2:3]
        ok = (cam[:, 2] > 1) & (uv[:, 0] >= 0) & (uv[:, 0] < 1600) & (uv[:, 1] >= 0) & (uv[:, 1] < 900)
        colours.append(img[uv[ok, 1].astype(int), uv[ok, 0].astype(int)])
        small = uv * [640 / 1600, 352 / 900]
        dense = np.zeros((352, 640))
        good = (cam[:, 2] > 0.1) & (small[:, 0] >= 0) & (small[:, 0] < 640) & (small[:, 1] >= 0) & (small[:, 1] < 352)
        order = np.argsort(cam[good, 2])[::-1]
        dense[small[good][order, 1].astype(int), small[good][order, 0].astype(int)] = cam[good, 2][order]
        depths.append(dense)
    return image, colours, np.stack(depths)


def pseudo_inputs(device):
    b, c, h, w = 1, 6, 352, 640
    gen = torch.Generator().manual_seed(0)
    depth = (torch.rand(b, c, h, w, generator=gen) * 40 + 1).to(device)
    yaw = torch.linspace(0, 2 * math.pi, c + 1)[:-1]
    rot = torch.zeros(c, 3, 3)
    cos, sin = torch.cos(yaw), torch.sin(yaw)
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 0], rot[:, 1, 2] = cos, sin, -sin, cos
    rot[:, 2, 1] = -1
    cam_to_lidar = torch.eye(4).repeat(b, c, 1, 1)
    cam_to_lidar[:, :, :3, :3] = rot
    cam_to_lidar[:, :, :3, 3] = torch.tensor([0.0, 0.9, -0.3])
    k = torch.tensor([[300.0, 0, 320], [0, 300, 176], [0, 0, 1]]).repeat(b, c, 1, 1)
    return depth, k.to(device), cam_to_lidar.to(device)


def reference_pseudo(depth, k, cam_to_lidar):
    d, kk, t = depth[0].cpu().numpy(), k[0].cpu().numpy(), cam_to_lidar[0].cpu().numpy()
    v, u = np.mgrid[0:352, 0:640] + 0.5
    pix = np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3)
    pts = []
    for c in range(6):
        cam = (pix @ np.linalg.inv(kk[c]).T) * d[c].reshape(-1, 1)
        pts.append(cam @ t[c, :3, :3].T + t[c, :3, 3])
    return reference_range_image(np.concatenate(pts), h=352)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu", help="torch device for the pseudo-depth transform")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    frame = nuscenes_sized_frame(rng)
    t_ours, t_ref, (rendered, _), (ref_image, _, _) = timed_pair(lambda: ours_geometry(*frame),
                                                                lambda: reference_geometry(*frame), repeat=15)
    same_range = bool(np.allclose(rendered[0], ref_image, atol=1e-6))

    from einet.nuscenes.sensors import read_image

    points, _, k, lidar_to_cams = frame
    with tempfile.TemporaryDirectory() as tmp:
        jpegs = photo_like_jpegs(rng, Path(tmp))

        def decoded():  # as `frame_record` reads a frame's images
            return np.stack([read_image(path) for path in jpegs])

        t_decoded, t_decoded_ref, _, _ = timed_pair(lambda images: ours_geometry(points, images, k, lidar_to_cams),
                                                    lambda images: reference_geometry(points, images, k, lidar_to_cams),
                                                    repeat=15, setup=decoded)

    from einet.models.einet.pseudo_depth import pseudo_depth_range_image

    inputs = pseudo_inputs(args.device)
    sync = torch.cuda.synchronize if args.device.startswith("cuda") else (lambda: None)

    def run_pseudo():
        out = pseudo_depth_range_image(*inputs)
        sync()
        return out

    t_pseudo, t_pseudo_ref, pseudo, pseudo_ref = timed_pair(run_pseudo, lambda: reference_pseudo(*inputs), repeat=10)
    agree = float(np.mean(np.isclose(pseudo[0, 0].cpu().numpy(), pseudo_ref, atol=1e-3)))
    rows = [["frame geometry (34k points, 6 x 1600x900)", f"{1000 * t_ours:.1f}", f"{1000 * t_ref:.1f}",
             f"{t_ref / t_ours:.1f}x", f"range image identical: {same_range}"],
            ["the same, each right after decoding its 6 JPEGs", f"{1000 * t_decoded:.1f}",
             f"{1000 * t_decoded_ref:.1f}", f"{t_decoded_ref / t_decoded:.1f}x", "as in einet preprocess"],
            [f"pseudo depth -> range, 6 x 352 x 640, {args.device}", f"{1000 * t_pseudo:.1f}",
             f"{1000 * t_pseudo_ref:.1f}", f"{t_pseudo_ref / t_pseudo:.1f}x", f"pixels agreeing: {100 * agree:.2f} %"]]
    print_table(f"Preprocessing (ms per frame; torch threads {args.threads})",
                ["step", "ours ms", "reference ms", "speed-up", "check"], rows)
    payload = {"geometry_ms": 1000 * t_ours, "geometry_reference_ms": 1000 * t_ref, "range_identical": same_range,
               "geometry_after_decoding_ms": 1000 * t_decoded,
               "geometry_after_decoding_reference_ms": 1000 * t_decoded_ref,
               "pseudo_ms": 1000 * t_pseudo, "pseudo_reference_ms": 1000 * t_pseudo_ref, "pseudo_agree": agree,
               "device": args.device, "threads": args.threads}
    path = save("preprocess_speed", payload)
    print(f"\nwritten {path}")
    return payload


if __name__ == "__main__":
    main()
