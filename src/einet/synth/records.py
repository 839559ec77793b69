"""The nuScenes table rows of a planned world (no sensor data needed: also the metadata-only mode)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import compose, make_transform, matrix_to_quat
from ..nuscenes.schema import CAMERAS, FIELDS, LIDAR, RADARS, modality, sample_filename
from .plan import LogPlan, make_token
from .presets import WorldPreset
from .rig import Rig

CHANNELS = (*CAMERAS, LIDAR)


@dataclass
class Keyframe:
    """Everything the writer and the renderer need to know about one keyframe."""

    sample_token: str
    scene_index: int
    timestamps: dict  # channel -> microseconds
    ego_to_global: dict  # channel -> 4x4 at that channel's timestamp
    filenames: dict  # channel -> relative path


def ego_pose_matrix(log: LogPlan, offset_s) -> np.ndarray:
    xy, heading = log.trajectory.at(offset_s)
    c, s = np.cos(heading), np.sin(heading)
    rot = np.zeros((*np.shape(heading), 3, 3))
    rot[..., 0, 0], rot[..., 0, 1], rot[..., 1, 0], rot[..., 1, 1], rot[..., 2, 2] = c, -s, s, c, 1
    translation = np.concatenate([xy, np.zeros((*xy.shape[:-1], 1))], -1)
    return make_transform(rot, translation)


def log_keyframes(log: LogPlan, channels: tuple[str, ...] = CHANNELS) -> list[Keyframe]:
    frames = []
    for si, scene in enumerate(log.scenes):
        lidar_t = log.timestamp_us(scene.keyframe_offsets)
        per_channel_t = {ch: lidar_t + Rig.time_offset_us(ch) for ch in channels}
        per_channel_pose = {ch: ego_pose_matrix(log, (t - log.start_us) / 1e6) for ch, t in per_channel_t.items()}
        for i, token in enumerate(scene.sample_tokens):
            ts = {ch: int(per_channel_t[ch][i]) for ch in channels}
            frames.append(Keyframe(token, si, ts, {ch: per_channel_pose[ch][i] for ch in channels},
                                   {ch: sample_filename(log.logfile, ch, ts[ch]) for ch in channels}))
    return frames


def sensor_to_ego(channel: str) -> np.ndarray:
    if channel == LIDAR:
        return Rig.lidar_to_ego()
    if channel in CAMERAS:
        return Rig.camera_to_ego(channel)
    yaw = {"RADAR_FRONT": 0, "RADAR_FRONT_LEFT": 90, "RADAR_FRONT_RIGHT": -90,
           "RADAR_BACK_LEFT": 180, "RADAR_BACK_RIGHT": 180}[channel]
    c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
    return make_transform(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]), np.array([3.4 if yaw == 0 else 0.0, 0, 0.5]))


def _pose_fields(matrix: np.ndarray) -> tuple[list, list]:
    return [round(float(v), 6) for v in matrix[:3, 3]], [round(float(v), 8) for v in matrix_to_quat(matrix[:3, :3])]


def _row(table: str, **values) -> dict:
    return {k: values[k] for k in FIELDS[table]}


def static_tables(seed: int) -> dict[str, list[dict]]:
    """Tables that do not depend on the drives: sensors and the (empty) annotation vocabulary."""
    sensors = [_row("sensor", token=make_token(seed, "sensor", ch), channel=ch, modality=modality(ch))
               for ch in (*CAMERAS, LIDAR, *RADARS)]
    visibility = [_row("visibility", token=str(i + 1), level=lvl, description=f"visibility of whole object is {lvl}")
                  for i, lvl in enumerate(("v0-40", "v40-60", "v60-80", "v80-100"))]
    category = [_row("category", token=make_token(seed, "category", n), name=n, description="")
                for n in ("vehicle.car", "human.pedestrian.adult", "movable_object.barrier")]
    attribute = [_row("attribute", token=make_token(seed, "attribute", n), name=n, description="")
                 for n in ("vehicle.parked", "vehicle.moving")]
    return {"sensor": sensors, "visibility": visibility, "category": category, "attribute": attribute,
            "instance": [], "sample_annotation": []}


def log_tables(preset: WorldPreset, seed: int, log: LogPlan, with_radar: bool = False) -> dict[str, list[dict]]:
    """log, scene, sample, sample_data, ego_pose and calibrated_sensor rows of one log.

    with_radar adds the five radars' keyframe rows, as every nuScenes keyframe has them (metadata-only
    worlds, for scale tests); rendered worlds simulate no radar and so list none.
    """
    channels = (*CHANNELS, *RADARS) if with_radar else CHANNELS
    rig = Rig(preset.image_width, preset.image_height)
    out = {k: [] for k in ("log", "scene", "sample", "sample_data", "ego_pose", "calibrated_sensor")}
    out["log"].append(_row("log", token=log.token, logfile=log.logfile, vehicle=log.logfile.split("-")[0],
                           date_captured=log.date, location=log.location))
    keyframes = log_keyframes(log, channels)
    by_scene: dict[int, list[Keyframe]] = {}
    for kf in keyframes:
        by_scene.setdefault(kf.scene_index, []).append(kf)
    for si, scene in enumerate(log.scenes):
        frames = by_scene[si]
        calib = {}
        for ch in (*CAMERAS, LIDAR, *RADARS):
            tok = make_token(seed, "calib", scene.token, ch)
            calib[ch] = tok
            t, q = _pose_fields(sensor_to_ego(ch))
            k = rig.camera_intrinsics(ch).round(6).tolist() if ch in CAMERAS else []
            out["calibrated_sensor"].append(_row("calibrated_sensor", token=tok,
                                                 sensor_token=make_token(seed, "sensor", ch),
                                                 translation=t, rotation=q, camera_intrinsic=k))
        out["scene"].append(_row("scene", token=scene.token, log_token=log.token, nbr_samples=len(frames),
                                 first_sample_token=frames[0].sample_token, last_sample_token=frames[-1].sample_token,
                                 name=scene.name, description=f"synthetic drive in {log.location}"))
        for i, kf in enumerate(frames):
            out["sample"].append(_row("sample", token=kf.sample_token, timestamp=kf.timestamps[LIDAR],
                                      prev=frames[i - 1].sample_token if i else "",
                                      next=frames[i + 1].sample_token if i + 1 < len(frames) else "",
                                      scene_token=scene.token))
        for ch in channels:
            sd_tokens = [make_token(seed, "sample_data", kf.sample_token, ch) for kf in frames]
            for i, kf in enumerate(frames):
                pose_token = make_token(seed, "ego_pose", kf.sample_token, ch)
                t, q = _pose_fields(kf.ego_to_global[ch])
                out["ego_pose"].append(_row("ego_pose", token=pose_token, timestamp=kf.timestamps[ch],
                                            rotation=q, translation=t))
                camera = ch in CAMERAS
                out["sample_data"].append(_row(
                    "sample_data", token=sd_tokens[i], sample_token=kf.sample_token, ego_pose_token=pose_token,
                    calibrated_sensor_token=calib[ch], timestamp=kf.timestamps[ch],
                    fileformat="jpg" if camera else "pcd", is_key_frame=True,
                    height=preset.image_height if camera else 0, width=preset.image_width if camera else 0,
                    filename=kf.filenames[ch], prev=sd_tokens[i - 1] if i else "",
                    next=sd_tokens[i + 1] if i + 1 < len(frames) else ""))
    return out


def sensor_to_global(kf: Keyframe, channel: str) -> np.ndarray:
    return compose(kf.ego_to_global[channel], sensor_to_ego(channel))
