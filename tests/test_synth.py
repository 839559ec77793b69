"""The synthetic world: format, determinism, and that the sensors see one consistent world."""

import hashlib
import json
from datetime import datetime, timedelta, timezone

import numpy as np

from einet.nuscenes import NuScenesReader, read_lidar
from einet.nuscenes.schema import TABLES
from einet.synth import generate
from einet.synth.checks import colour_errors, revisit_overlap

from .conftest import MICRO

VERSION = "v1.0-trainval"


def _digest(root):
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and p.name != "einet_synth.json"):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def test_same_seed_same_bytes_other_seed_other_world(tmp_path, micro_world):
    again = tmp_path / "again"
    generate(again, "tiny", seed=3, progress=False, **MICRO)
    assert _digest(again) == _digest(micro_world)
    other = tmp_path / "other"
    generate(other, "tiny", seed=4, metadata_only=True, progress=False, **MICRO)
    a = json.loads((micro_world / VERSION / "ego_pose.json").read_text())
    b = json.loads((other / VERSION / "ego_pose.json").read_text())
    assert [r["translation"] for r in a] != [r["translation"] for r in b]


def test_second_run_reuses_the_world(micro_world):
    before = (micro_world / VERSION / "sample.json").stat().st_mtime_ns
    generate(micro_world, "tiny", seed=3, progress=False, **MICRO)
    assert (micro_world / VERSION / "sample.json").stat().st_mtime_ns == before


def test_layout_tables_maps_and_file_names(tiny_world):
    tables = {n: json.loads((tiny_world / VERSION / f"{n}.json").read_text()) for n in TABLES}
    assert len(tables) == 13
    logs = {log["token"]: log for log in tables["log"]}
    mapped = [t for m in tables["map"] for t in m["log_tokens"]]
    assert sorted(mapped) == sorted(logs)
    assert all((tiny_world / m["filename"]).is_file() for m in tables["map"])
    calib = {c["token"]: c for c in tables["calibrated_sensor"]}
    sensors = {s["token"]: s["channel"] for s in tables["sensor"]}
    sample_log = {s["token"]: sc["log_token"] for sc in tables["scene"] for s in tables["sample"]
                  if s["scene_token"] == sc["token"]}
    for sd in tables["sample_data"][:: 37]:
        channel = sensors[calib[sd["calibrated_sensor_token"]]["sensor_token"]]
        logfile = logs[sample_log[sd["sample_token"]]]["logfile"]
        ext = "pcd.bin" if channel == "LIDAR_TOP" else "jpg"
        assert sd["filename"] == f"samples/{channel}/{logfile}__{channel}__{sd['timestamp']}.{ext}"
        assert (tiny_world / sd["filename"]).is_file()
    # date_captured is the local date of the log's timestamps (the logfile carries the UTC offset).
    first_sample = {sc["log_token"]: sc["first_sample_token"] for sc in tables["scene"]}
    stamps = {s["token"]: s["timestamp"] for s in tables["sample"]}
    for log in tables["log"]:
        offset = int(log["logfile"][-5:-2])  # "-0400" -> -4 hours
        local = datetime.fromtimestamp(stamps[first_sample[log["token"]]] / 1e6, timezone.utc) + timedelta(hours=offset)
        assert local.strftime("%Y-%m-%d") == log["date_captured"]
    assert {log["location"] for log in tables["log"]} == {"boston-seaport"}


def test_every_date_threshold_splits_the_drives(tiny_world):
    frames = NuScenesReader(tiny_world, VERSION).frames()
    days = (np.array([f.timestamp for f in frames]) - min(f.timestamp for f in frames)) / 86400e6
    assert days.max() > 200
    for threshold in (50, 105):
        assert (days < threshold).sum() > 0 and (days >= threshold).sum() > 0


def test_lidar_looks_like_an_hdl32(tiny_world):
    reader = NuScenesReader(tiny_world, VERSION)
    pts = read_lidar(reader.path(reader.frames()[50].lidar))
    rings = pts[:, 4].astype(int)
    assert set(rings) <= set(range(32)) and len(set(rings)) >= 25
    assert np.bincount(rings).max() <= 1084
    r = np.linalg.norm(pts[:, :3], axis=1)
    assert r.max() <= 70.1 and 20000 < len(pts) < 32 * 1084
    elevation = np.degrees(np.arcsin(pts[:, 2] / r))
    assert elevation.min() > -31 and elevation.max() < 11
    assert 0 <= pts[:, 3].min() and pts[:, 3].max() <= 255 and pts[:, 3].std() > 5


def test_lidar_points_land_on_pixels_of_their_surface_colour(tiny_world):
    result = colour_errors(tiny_world, frames=4, conditions=("day", "rain"))
    print(f"colour consistency: {result}")
    assert result["points"] > 5000
    assert result["median_error"] < 12.0  # JPEG and sensor noise only
    assert result["median_error_shuffled"] > 3 * result["median_error"]
    night = colour_errors(tiny_world, frames=2, conditions=("night",))  # lamps, headlights and lit windows
    print(f"at night: {night}")
    assert night["median_error"] < 12.0 and night["median_error_shuffled"] > 1.5 * night["median_error"]


def test_revisits_overlap_across_logs(tiny_world):
    result = revisit_overlap(tiny_world, pairs=8)
    print(f"revisits: {result}")
    assert result["pairs"] >= 5
    assert result["median_overlap"] > 0.5


def test_drives_stop_go_and_revisit_in_both_directions(tiny_world):
    reader = NuScenesReader(tiny_world, VERSION)
    frames = reader.frames()
    speeds, headings = [], []
    for a, b in zip(frames, frames[1:]):
        if a.scene_token == b.scene_token:
            speeds.append(np.linalg.norm(b.position - a.position) / ((b.timestamp - a.timestamp) / 1e6))
    speeds = np.array(speeds)
    assert speeds.max() <= 12.5 and (speeds < 0.3).any() and (speeds > 6).any()
    for f in frames:
        forward = f.lidar.sensor_to_global[:3, 1]  # LIDAR_TOP's y axis looks forward
        headings.append(np.arctan2(forward[1], forward[0]))
    xy = np.array([f.position[:2] for f in frames])
    logs = np.array([f.log_token for f in frames])
    from scipy.spatial import cKDTree

    # Within the 9 m ground-truth radius, other logs pass in the same and in the opposite direction
    # (the opposite carriageway lies at least one lane width, 3.5 m, away).
    pairs = [(i, j) for i, j in cKDTree(xy).query_pairs(9.0) if logs[i] != logs[j]]
    turn = np.array([abs((headings[i] - headings[j] + np.pi) % (2 * np.pi) - np.pi) for i, j in pairs])
    assert (turn < 0.5).sum() > 20 and (turn > np.pi - 0.5).sum() > 20


def test_road_users_move_differ_by_log_and_keep_clear_of_the_ego_vehicle():
    from einet.synth.plan import location_city, rng_for
    from einet.synth.presets import get_preset
    from einet.synth.traffic import road_users

    preset = get_preset("medium")
    city = location_city(preset, 0, 0)
    a = road_users(city, rng_for(0, 6, 0, 0), preset.vehicles_per_km, preset.pedestrians_per_km)
    b = road_users(city, rng_for(0, 6, 0, 1), preset.vehicles_per_km, preset.pedestrians_per_km)
    assert len(a.velocity) > 30 and len(b.velocity) > 30
    assert len(a.velocity) != len(b.velocity) or not np.allclose(a.phase, b.phase)  # another log, other users
    ego = np.array([city.street_x[1], city.street_y[1], 1.8])
    now, later = a.boxes_at(0.0, ego), a.boxes_at(0.5, ego)
    assert all(np.linalg.norm(box.center[:2] - ego[:2]) > 8 for box in now + later)
    moved = [np.linalg.norm(x.center - y.center) for x, y in zip(now, later) if x.material == y.material]
    assert np.median(moved) > 0.4  # half a second later: walkers ~0.7 m, vehicles 1.5-6 m
    walkers = [box for box in now if box.material in city.pedestrian_materials]
    assert walkers and all(abs(box.size[2] - 1.75) < 0.2 for box in walkers)


def test_traffic_is_seen_by_the_lidar_and_leaves_the_static_world_alone(tmp_path):
    """One scene with and without traffic: the scans differ (road users are hit), the tables do not."""
    one_scene = {**MICRO, "logs_per_location": (1,), "scenes_per_location": (1,), "scene_seconds": 4.0}
    quiet, busy = tmp_path / "quiet", tmp_path / "busy"
    generate(quiet, "tiny", seed=3, workers=1, progress=False, **one_scene)
    generate(busy, "tiny", seed=3, workers=1, progress=False, vehicles_per_km=30.0, pedestrians_per_km=60.0,
             **one_scene)
    for table in ("sample", "ego_pose", "sample_data"):
        assert (quiet / VERSION / f"{table}.json").read_bytes() == (busy / VERSION / f"{table}.json").read_bytes()
    quiet_reader, busy_reader = NuScenesReader(quiet), NuScenesReader(busy)
    pairs = list(zip(quiet_reader.frames(), busy_reader.frames()))
    changed = sum(not np.array_equal(read_lidar(quiet_reader.path(q.lidar)), read_lidar(busy_reader.path(b.lidar)))
                  for q, b in pairs)
    assert changed >= len(pairs) - 1


def test_a_location_is_the_same_city_in_every_world_that_holds_it():
    """Table III's world of the three Singapore locations draws each from the location's own stream: the same
    streets as the four-location `small` world's, never boston-seaport's redrawn under another name."""
    from einet.synth.generate import plan_world
    from einet.synth.presets import get_preset

    def buildings(city):
        return np.array([[*b.center, *b.size] for b in city.buildings])

    small = {logs[0].location: (city, logs) for city, logs in plan_world(get_preset("small"), 0)}
    singapore = {logs[0].location: (city, logs) for city, logs in plan_world(get_preset("medium-singapore"), 0)}
    assert list(singapore) == ["singapore-onenorth", "singapore-queenstown", "singapore-hollandvillage"]
    for location, (city, _) in singapore.items():
        assert np.array_equal(buildings(city), buildings(small[location][0]))
        assert not np.array_equal(buildings(city)[:5], buildings(small["boston-seaport"][0])[:5])
    tokens = [s.token for _, logs in singapore.values() for log in logs for s in log.scenes]
    boston = {s.token for log in small["boston-seaport"][1] for s in log.scenes}
    assert len(set(tokens)) == len(tokens) == 80 and not boston & set(tokens)
