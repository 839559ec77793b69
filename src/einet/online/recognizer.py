"""`PlaceRecognizer`: a model (a trained run, or any registered model) that builds maps of earlier drives
and answers "where is this frame?" from raw sensor files.

    recognizer = PlaceRecognizer.from_run("runs/einet")      # or .from_model("handcrafted_fusion")
    place_map = recognizer.build_map("data/nuscenes", "v1.0-trainval", "maps/boston", scenes=[...])
    matches = recognizer.query(place_map, frame, k=5, reader=reader)   # nearest first, with poses
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, is_dataclass
from pathlib import Path

import msgspec
import numpy as np
import torch

from ..errors import EINetError
from ..models import create_model, model_class, random_init
from ..nuscenes import Frame, NuScenesReader
from .index import FaissBackend, QdrantBackend, index_params, new_backend
from .live import LiveFrames
from .map_store import Match, PlaceMap, write_map

IDENTITY = ("name", "preset", "overrides", "weights_sha256", "descriptor_dim")


def weights_sha256(model: torch.nn.Module) -> str:
    """A hash of every parameter and buffer (names, shapes, values): which weights made a descriptor."""
    digest = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        digest.update(name.encode() + str(tuple(tensor.shape)).encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def ego_pose(frame: Frame) -> tuple[float, float, float, float]:
    """x, y, z and yaw of the ego (global frame) at the frame's LiDAR timestamp."""
    m = frame.lidar.ego_to_global
    return float(m[0, 3]), float(m[1, 3]), float(m[2, 3]), math.atan2(m[1, 0], m[0, 0])


class PlaceRecognizer:
    def __init__(self, model, name: str, preset: str | None = None, overrides: dict | None = None,
                 run: str | None = None, epoch: int | None = None, device: str = "cpu"):
        self.model = model.to(device).eval()
        self.device = torch.device(device)
        self.name, self.preset, self.overrides = name, preset, dict(overrides or {})
        cfg = getattr(model, "cfg", None)
        self.identity = {"name": name, "preset": preset, "overrides": self.overrides,
                         "weights_sha256": weights_sha256(model), "descriptor_dim": None, "run": run,
                         "epoch": epoch,
                         "config": msgspec.json.decode(msgspec.json.encode(asdict(cfg))) if is_dataclass(cfg) else {}}

    @classmethod
    def from_run(cls, run: str | Path, epoch: int | None = None, device: str = "cpu") -> PlaceRecognizer:
        """A trained run's model at `epoch` (its latest by default)."""
        from ..train.checkpoint import latest_epoch, load_checkpoint
        from ..train.loop import run_info

        run = Path(run)
        meta = run_info(run)
        epoch = epoch or latest_epoch(run)
        if epoch is None:
            raise EINetError(f"{run}: no checkpoint to load")
        overrides = meta.get("overrides", {})
        model = create_model(meta["model"], preset=meta["preset"], **{**overrides, **random_init(meta["model"])})
        load_checkpoint(run, epoch, model, expect={"model": meta["model"], "preset": meta["preset"]})
        return cls(model, meta["model"], meta["preset"], overrides, run=str(run.resolve()), epoch=epoch,
                   device=device)

    @classmethod
    def for_map(cls, place_map: PlaceMap, device: str = "cpu") -> PlaceRecognizer:
        """The model that built a map: its run's checkpoint, or the registered model it names."""
        info = place_map.model
        if info.get("run"):
            recognizer = cls.from_run(info["run"], info.get("epoch"), device)
        else:
            recognizer = cls.from_model(info["name"], info.get("preset"), device=device, **info.get("overrides", {}))
        recognizer.check_map(place_map)
        return recognizer

    @classmethod
    def from_model(cls, name: str, preset: str | None = None, seed: int = 0, device: str = "cpu",
                   **overrides) -> PlaceRecognizer:
        """A registered model as built (training-free descriptors; learned ones at their initialisation)."""
        torch.manual_seed(seed)
        if model_class(name).training_free():
            return cls(create_model(name), name, None, {}, device=device)
        preset = preset or "paper"
        return cls(create_model(name, preset=preset, **overrides), name, preset, overrides, device=device)

    # -- descriptors ---------------------------------------------------------------------------------

    def describe(self, batch: dict) -> np.ndarray:
        """(B, D) float32 descriptors of a batch dict of model inputs."""
        from ..train.distributed import to_device

        with torch.no_grad():
            return self.model(to_device(batch, self.device))["descriptor"].float().cpu().numpy()

    def describe_frames(self, reader: NuScenesReader, frames: list[Frame], batch_size: int = 8,
                        progress: bool = False, workers: int = -1) -> np.ndarray:
        """(N, D) descriptors of frames read from their sensor files by `workers` loading processes."""
        from ..train.descriptors import describe

        tokens = [f.sample_token for f in frames]
        return describe(self.model, LiveFrames(reader), tokens, batch_size, "describing" if progress else None,
                        workers)

    # -- maps ---------------------------------------------------------------------------------------

    def build_map(self, dataroot: str | Path, version: str, out: str | Path, scenes: list[str] | None = None,
                  tokens: list[str] | None = None, index: str = "exact", index_options: dict | None = None,
                  progress: bool = True, location: str | None = None, before: str | None = None,
                  workers: int = -1) -> PlaceMap:
        """Describe the frames of `scenes` (names), `tokens`, or `location` (captured `before` a date) and
        write the map database OUT; `workers` loading processes read the sensor files."""
        reader = NuScenesReader(dataroot, version)
        frames = select_frames(reader, scenes, tokens, location, before)
        vectors = self.describe_frames(reader, frames, progress=progress, workers=workers)
        columns, scene_names, locations = _columns(frames, vectors)
        params = index_params(index, index_options, len(frames), vectors.shape[1])
        spec = {"kind": index, "params": params}
        return write_map(out, self._map_identity(vectors.shape[1]), columns, spec, scene_names, locations,
                         lambda folder: new_backend(folder, index, params, vectors.shape[1]))

    def open_map(self, path: str | Path, verify: bool = True) -> PlaceMap:
        """Open a map and check that this recognizer's model made it (refused otherwise, naming both)."""
        place_map = PlaceMap.open(path, verify)
        self.check_map(place_map)
        return place_map

    def check_map(self, place_map: PlaceMap) -> None:
        mine = self._map_identity(place_map.dim)
        theirs = place_map.model
        differ = [k for k in IDENTITY if mine.get(k) != theirs.get(k)]
        if differ:
            show = "; ".join(f"{k}: map {theirs.get(k)!r}, model {mine.get(k)!r}" for k in differ)
            raise EINetError(f"{place_map.path} was built by another model ({show}); rebuild the map with this "
                             "model or query it with the model that built it")

    def extend(self, path: str | Path, dataroot: str | Path, version: str, scenes: list[str] | None = None,
               tokens: list[str] | None = None, progress: bool = True, location: str | None = None,
               before: str | None = None, workers: int = -1) -> PlaceMap:
        """Add frames to a map (atomically: a new generation; the old one stays until the switch)."""
        old = self.open_map(path)
        reader = NuScenesReader(dataroot, version)
        have = {t.decode() for t in old.tokens}
        frames = [f for f in select_frames(reader, scenes, tokens, location, before) if f.sample_token not in have]
        if not frames:
            return old
        vectors = self.describe_frames(reader, frames, progress=progress, workers=workers)
        new, scene_names, locations = _columns(frames, vectors, old.manifest["scenes"], old.manifest["locations"])
        columns = {"descriptors": np.concatenate([np.asarray(old.descriptors), new["descriptors"]]),
                   "tokens": np.concatenate([old.tokens, new["tokens"]]),
                   "poses": np.concatenate([old.poses, new["poses"]]),
                   "timestamps": np.concatenate([old.timestamps, new["timestamps"]]),
                   "scenes": np.concatenate([old.scene_ids, new["scenes"]]),
                   "locations": np.concatenate([old.location_ids, new["locations"]])}
        spec = old.manifest["index"]
        kind, params = spec["kind"], spec["params"]
        old_gen = old.path / old.manifest["generation"]

        def backend(folder: Path):
            if kind == "qdrant":
                return QdrantBackend.open(folder, params, old.dim)  # write_map copied the collection
            return FaissBackend.open(old_gen, kind, params, old.descriptors)

        if kind == "qdrant":
            old.backend.client.close()
        return write_map(path, old.model, columns, spec, scene_names, locations, backend,
                         first_new=len(old), previous=old)

    def query(self, place_map: PlaceMap, frame: Frame | dict, k: int = 5, reader: NuScenesReader | None = None
              ) -> list[Match] | list[list[Match]]:
        """Top-k map entries of a Frame (read from `reader`'s files): a list; of a batch dict: one per frame."""
        self.check_map(place_map)
        if isinstance(frame, Frame):
            if reader is None:
                raise EINetError("query(frame) needs the reader of the frame's dataroot (reader=...)")
            return place_map.search(self.describe_frames(reader, [frame], workers=0), k)[0]
        return place_map.search(self.describe(frame), k)

    def _map_identity(self, dim: int) -> dict:
        return {**self.identity, "descriptor_dim": int(dim)}


def select_frames(reader: NuScenesReader, scenes: list[str] | None, tokens: list[str] | None,
                  location: str | None = None, before: str | None = None) -> list[Frame]:
    """The frames of the named scenes or with the given tokens, or of a location's drives captured before a
    date (YYYY-MM-DD), in the reader's order; EINetError naming an unknown scene or token."""
    if scenes is None and tokens is None and location is None:
        raise EINetError("no frames selected for the map (give scenes, tokens or a location)")
    frames = reader.frames([location] if location else None)
    if before is not None:
        frames = [f for f in frames if f.date < before]
    if scenes is not None:
        known = {f.scene_name for f in frames}
        unknown = sorted(set(scenes) - known)
        if unknown:
            raise EINetError(f"{reader.dataroot}: no scene(s) {unknown[:5]} in {reader.version}")
        frames = [f for f in frames if f.scene_name in set(scenes)]
    if tokens is not None:
        by_token = {f.sample_token: f for f in frames}
        unknown = [t for t in tokens if t not in by_token]
        if unknown:
            raise EINetError(f"{reader.dataroot}: no sample token(s) {unknown[:5]} in {reader.version}")
        frames = [by_token[t] for t in tokens]
    if not frames:
        raise EINetError("no frames selected for the map (give scenes or tokens)")
    return frames


def _columns(frames: list[Frame], vectors: np.ndarray, scenes: list[str] | None = None,
             locations: list[str] | None = None) -> tuple[dict, list[str], list[str]]:
    scenes, locations = list(scenes or []), list(locations or [])
    for f in frames:
        if f.scene_name not in scenes:
            scenes.append(f.scene_name)
        if f.location not in locations:
            locations.append(f.location)
    columns = {"descriptors": np.ascontiguousarray(vectors, np.float32),
               "tokens": np.array([f.sample_token.encode() for f in frames], dtype="S64"),
               "poses": np.array([ego_pose(f) for f in frames], np.float64),
               "timestamps": np.array([f.timestamp for f in frames], np.int64),
               "scenes": np.array([scenes.index(f.scene_name) for f in frames], np.int32),
               "locations": np.array([locations.index(f.location) for f in frames], np.int16)}
    return columns, scenes, locations
