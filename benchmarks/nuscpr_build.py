"""NUSC-PR build at nuScenes trainval scale, next to a reference of the released scripts' approach.

Both schemes, all four locations, on the trainval-scale metadata-only synthetic world (850 scenes, ~34k
keyframes). The reference re-implements `split_dataset.py` + `select_pos_neg_samples_by_dis.py` the way the
released scripts work: the greedy database refits a nearest-neighbour index for every frame, ground truth
and positives come from radius queries, negatives from a set difference per query. It checks that the
database, the query sets and the ground truth are identical. Targets: whole build <= 10 s here,
>= 100x faster than the reference.

    python benchmarks/nuscpr_build.py [--dataroot DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import dataroot_or_world, print_table, save
from scipy.spatial import cKDTree


def reference_supervised(frames, threshold: float, interval=1.0, radius=9.0, negative=18.0):
    """The released approach: one nearest-neighbour refit per frame for the greedy database."""
    xy = frames.positions[:, :2]
    db = [0]
    for i in range(1, len(xy)):
        dist, _ = cKDTree(xy[db]).query(xy[i], k=1)  # refit on the database so far, as NearestNeighbors().fit
        if dist > interval:
            db.append(i)
    db = np.array(db)
    days = frames.days
    in_db = np.zeros(len(xy), bool)
    in_db[db] = True
    train = np.flatnonzero((days < threshold) & ~in_db)
    later = np.flatnonzero((days >= threshold) & ~in_db)
    tree = cKDTree(xy[db])
    gt = [np.sort(tree.query_ball_point(xy[q], radius)) for q in later]
    negatives = [np.setdiff1d(np.arange(len(db)), tree.query_ball_point(xy[q], negative)) for q in train]
    return db, train, later, gt, negatives


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataroot", help="default: generate the trainval-scale metadata-only world")
    parser.add_argument("--version", default="v1.0-trainval")
    args = parser.parse_args(argv)
    with dataroot_or_world(args.dataroot, "trainval", metadata_only=True) as dataroot:
        return run(dataroot, args.version)


def run(dataroot: str, version: str) -> dict:
    from einet.benchmark import SplitConfig, build, build_splits
    from einet.benchmark.frames import location_frames
    from einet.nuscenes import LOCATIONS, NuScenesReader

    t = time.perf_counter()
    reader = NuScenesReader(dataroot, version)
    timings, rows = {"reading the tables": time.perf_counter() - t}, []
    with tempfile.TemporaryDirectory() as out:
        for scheme in ("supervised", "self-supervised"):
            for protocol in ("paper", "strict"):
                cfg = SplitConfig(scheme=scheme, protocol=protocol)
                t = time.perf_counter()
                build(dataroot, version, cfg, Path(out) / f"{scheme}-{protocol}", reader=reader)
                timings[f"{scheme}/{protocol}, JSON written"] = time.perf_counter() - t
    total = sum(timings.values())
    t = time.perf_counter()
    paper = build_splits(reader, SplitConfig())
    ours_supervised = time.perf_counter() - t
    t = time.perf_counter()
    identical = True
    for split in paper:
        loc = split.frames.location
        db, train, later, gt, _ = reference_supervised(location_frames(reader, loc),
                                                       SplitConfig().date_thresholds[loc])
        ours_later = np.sort(np.concatenate([split.val.frames, split.test.frames]))
        ours_gt = {int(q): g for s in (split.val, split.test) for q, g in zip(s.frames, s.ground_truth)}
        identical &= bool(np.array_equal(db, split.database) and np.array_equal(train, split.train.frames)
                          and np.array_equal(later, ours_later)
                          and all(np.array_equal(g, ours_gt[int(q)]) for q, g in zip(later, gt)))
    reference = time.perf_counter() - t
    for name, sec in timings.items():
        rows.append([name, f"{sec:.2f}", ""])
    rows.append(["whole build (tables + four splits)", f"{total:.2f}", ""])
    rows.append(["ours, supervised/paper, in memory", f"{ours_supervised:.2f}", "1x"])
    rows.append(["reference, supervised/paper, in memory", f"{reference:.2f}",
                 f"{reference / ours_supervised:.0f}x slower, identical: {identical}"])
    counts = [[s.frames.location, len(s.frames), len(s.database), len(s.train.frames), len(s.val.frames),
               len(s.test.frames)] for s in paper]
    print_table(f"NUSC-PR counts, supervised/paper, {len(reader)} keyframes", ["location", "frames", "database",
                "train", "val", "test"], counts)
    print_table("NUSC-PR build time (s), four locations each", ["build", "seconds", "vs ours"], rows)
    path = save("nuscpr_build", {"keyframes": len(reader), "timings": timings, "total": total,
                                 "reference_supervised_paper": reference, "identical": identical,
                                 "speedup": reference / ours_supervised, "locations": list(LOCATIONS)})
    print(f"\nwritten {path}")
    return {"total": total, "reference": reference, "identical": identical}


if __name__ == "__main__":
    main()
