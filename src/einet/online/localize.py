"""`einet localize`: replay a scene as a live stream against a map, frame by frame from its sensor files.

Per frame: decode (LiDAR read, JPEG decode), preprocess (range image, rendering, resizing), model, search
(and, with a sequence, the window's matching). Reports per-stage latency (p50 / p99), the share of frames
localized within 9 m (among frames with a map entry within 9 m), and writes per-frame rows and a trajectory
figure.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from tqdm import tqdm

from ..errors import EINetError
from ..io import write_bytes, write_json
from ..io.figures import pyplot, save_figure
from ..nuscenes import NuScenesReader
from ..spec import request_for
from .live import LiveFrames
from .map_store import PlaceMap
from .recognizer import PlaceRecognizer, ego_pose
from .sequence import SequenceMatcher

STAGES = ("decode", "preprocess", "model", "search")
RADIUS = 9.0  # m: NUSC-PR's positive distance


def localize_scene(recognizer: PlaceRecognizer, place_map: PlaceMap, reader: NuScenesReader, scene: str,
                   k: int = 5, sequence: int = 1, radius: float = RADIUS, progress: bool = True) -> dict:
    if k < 1 or sequence < 1:
        raise EINetError(f"localize: --k ({k}) and --sequence ({sequence}) must be at least 1")
    frames = [f for f in reader.frames() if f.scene_name == scene]
    if not frames:
        raise EINetError(f"{reader.dataroot}: no scene {scene!r} in {reader.version}")
    live, request = LiveFrames(reader), request_for(recognizer.model)
    same_place = place_map.location_ids == place_map.manifest["locations"].index(frames[0].location) \
        if frames[0].location in place_map.manifest["locations"] else np.zeros(len(place_map), bool)
    tree = cKDTree(place_map.poses[same_place, :2]) if same_place.any() else None
    matcher = SequenceMatcher(place_map.poses, place_map.descriptors, sequence) if sequence > 1 else None
    rows = []
    for frame in tqdm(frames, desc=f"localizing {scene}", unit="frame", disable=not progress):
        live.timings = timings = {}  # this frame's, read synchronously as a vehicle reads it
        batch = live.batch([frame.sample_token], request)
        start = time.perf_counter()
        descriptor = recognizer.describe(batch)[0]
        searched = time.perf_counter()
        timings["model"] = searched - start
        top = place_map.search(descriptor, max(k, 20 if matcher else k))[0]
        x, y, _, yaw = ego_pose(frame)
        chosen = top[0] if top else None
        if matcher is not None and top:
            matcher.push(descriptor, (x, y, yaw))  # the drive's relative motion (only differences are used)
            row, _ = matcher.best(np.array([m.row for m in top]), np.array([m.distance for m in top]))
            chosen = place_map.entry(row)
        timings["search"] = time.perf_counter() - searched
        near = tree is not None and bool(tree.query_ball_point([x, y], radius))
        error = float(np.hypot(chosen.x - x, chosen.y - y)) if chosen is not None else float("inf")
        right = near and chosen is not None and chosen.location == frame.location and error <= radius
        rows.append({"token": frame.sample_token, "x": x, "y": y, "map_entry_nearby": near,
                     "retrieved": chosen.token if chosen else None, "retrieved_x": chosen.x if chosen else None,
                     "retrieved_y": chosen.y if chosen else None, "error_m": error, "localized": right,
                     **{f"{s}_ms": 1000 * timings[s] for s in STAGES},
                     "total_ms": 1000 * sum(timings[s] for s in STAGES)})
    return {"scene": scene, "frames": len(rows), "sequence": sequence, "k": k, "radius_m": radius,
            "latency_ms": latency_table(rows), "localized": success(rows), "rows": rows}


def latency_table(rows: list[dict]) -> dict:
    """p50 and p99 per stage and in total, in ms (the first frame, which warms the model, is left out)."""
    steady = rows[1:] or rows
    return {s: {"p50": float(np.percentile([r[f"{s}_ms"] for r in steady], 50)),
                "p99": float(np.percentile([r[f"{s}_ms"] for r in steady], 99))} for s in (*STAGES, "total")}


def success(rows: list[dict]) -> dict:
    """Of the frames with a map entry within the radius: how many the first answer put within it."""
    with_map = [r for r in rows if r["map_entry_nearby"]]
    right = sum(r["localized"] for r in with_map)
    return {"frames_with_map_entry": len(with_map), "localized": right,
            "share": right / len(with_map) if with_map else float("nan")}


def write_outputs(result: dict, place_map: PlaceMap, out: str | Path) -> list[Path]:
    """OUT/localize.json (summary and per-frame rows), OUT/frames.csv, OUT/trajectory.png."""
    out = Path(out)
    write_json(out / "localize.json", result)
    keys = list(result["rows"][0])
    lines = [",".join(keys)] + [",".join(str(r[k]) for k in keys) for r in result["rows"]]
    write_bytes(out / "frames.csv", ("\n".join(lines) + "\n").encode())
    trajectory_figure(result, place_map, out / "trajectory.png")
    return [out / "localize.json", out / "frames.csv", out / "trajectory.png"]


def trajectory_figure(result: dict, place_map: PlaceMap, out: Path) -> None:
    """The drive over the map: green = localized within the radius, red = wrong (a line to the retrieved
    place), grey = no map entry nearby."""
    plt = pyplot()
    rows = result["rows"]
    xs, ys = np.array([r["x"] for r in rows]), np.array([r["y"] for r in rows])
    pad = 60.0
    box = (xs.min() - pad, xs.max() + pad, ys.min() - pad, ys.max() + pad)
    poses = np.asarray(place_map.poses)
    inside = (poses[:, 0] > box[0]) & (poses[:, 0] < box[1]) & (poses[:, 1] > box[2]) & (poses[:, 1] < box[3])
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    ax.scatter(poses[inside, 0], poses[inside, 1], s=4, c="#bbbbbb", label="map entries")
    for r in rows:
        if not r["map_entry_nearby"]:
            continue
        if not r["localized"] and r["retrieved_x"] is not None:
            ax.plot([r["x"], r["retrieved_x"]], [r["y"], r["retrieved_y"]], color="#d62728", lw=0.6, alpha=0.6)
    colour = ["#2ca02c" if r["localized"] else "#d62728" if r["map_entry_nearby"] else "#7f7f7f" for r in rows]
    ax.scatter(xs, ys, s=14, c=colour, zorder=3)
    for c, label in (("#2ca02c", "localized (< 9 m)"), ("#d62728", "wrong (line: retrieved place)"),
                     ("#7f7f7f", "no map entry nearby")):
        ax.scatter([], [], s=14, c=c, label=label)
    share = result["localized"]["share"]
    mode = f"sequence of {result['sequence']}" if result["sequence"] > 1 else "single frame"
    ax.set_title(f"{result['scene']}: {100 * share:.0f} % localized ({mode}); p99 "
                 f"{result['latency_ms']['total']['p99']:.0f} ms a frame", fontsize=10)
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    save_figure(fig, out, dpi=100)
