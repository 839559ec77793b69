"""`einet preprocess` per frame, end to end, on nuScenes-size frames (six 1600 x 900 JPEGs, ~34k points).

What a user waits for: reading the .pcd.bin, decoding the six JPEGs, the geometry (LiDAR and rendered range
images, sparse depth targets) and writing the frame's .npz, one process, frame after frame, exactly as a
preprocessing worker runs them (`frame_record` + `write_record`). Reference in the same run: the reading and
JPEG decoding alone, the floor no preprocessing can go below.

The world is one scene of the `tiny` city rendered at 1600 x 900 (`--world` reuses one written before, so that
two versions of the code can be timed on the same files).

    python benchmarks/preprocess_end_to_end.py [--world DIR] [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import print_table, save


def nuscenes_size_world(out: Path) -> Path:
    from einet.synth import generate

    generate(out, "tiny", logs_per_location=(1,), scenes_per_location=(1,), image_width=1600, image_height=900,
             workers=2, progress=False)
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", type=Path, help="a world written by an earlier run (default: a fresh one)")
    parser.add_argument("--repeat", type=int, default=3, help="passes over the frames; the median pass counts")
    args = parser.parse_args(argv)

    from einet.nuscenes import NuScenesReader, read_image, read_lidar, sensor_path
    from einet.preprocess.cache import CacheConfig, frame_record, write_record

    with tempfile.TemporaryDirectory() as tmp:
        world = args.world or nuscenes_size_world(Path(tmp) / "world")
        frames = NuScenesReader(world, "v1.0-trainval").frames()
        cfg = CacheConfig()

        def decode_only():
            for f in frames:
                read_lidar(sensor_path(world, f.lidar))
                np.stack([read_image(sensor_path(world, c)) for c in f.cameras])

        def preprocess_all():
            for f in frames:
                write_record(Path(tmp) / "cache", f.sample_token, frame_record(world, f, cfg))

        preprocess_all()  # warm-up: compiles, fills the page cache
        ours, floor = [], []
        for _ in range(args.repeat):  # alternated: this machine's speed drifts within minutes
            t = time.perf_counter()
            preprocess_all()
            ours.append(time.perf_counter() - t)
            t = time.perf_counter()
            decode_only()
            floor.append(time.perf_counter() - t)
        points = float(np.mean([len(read_lidar(sensor_path(world, f.lidar))) for f in frames]))
    n = len(frames)
    t_ours, t_floor = float(np.median(ours)) / n, float(np.median(floor)) / n
    rows = [["einet preprocess, per frame", f"{1000 * t_ours:.1f}", f"{1 / t_ours:.1f}"],
            ["reading + JPEG decoding alone (floor)", f"{1000 * t_floor:.1f}", f"{1 / t_floor:.1f}"],
            ["the rest (geometry, .npz)", f"{1000 * (t_ours - t_floor):.1f}", ""]]
    print_table(f"Preprocessing end to end, 1 process ({n} frames of 6 x 1600x900 JPEGs, {points:.0f} points)",
                ["step", "ms per frame", "frames/s"], rows)
    payload = {"frames": n, "points_per_scan": points, "ms_per_frame": 1000 * t_ours,
               "frames_per_s": 1 / t_ours, "decode_floor_ms_per_frame": 1000 * t_floor}
    path = save("preprocess_end_to_end", payload)
    print(f"\nwritten {path}")
    return payload


if __name__ == "__main__":
    main()
