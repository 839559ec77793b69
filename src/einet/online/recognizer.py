"""`PlaceRecognizer`: a model (a trained run, or any registered model) that builds maps of earlier drives
and answers "where is this frame?" from raw sensor files.

    recognizer = PlaceRecognizer.from_run("runs/einet")      # or .from_model("handcrafted_fusion")
    place_map = recognizer.build_map("data/nuscenes", "v1.0-trainval", "maps/boston", FrameSelection(scenes=[...]))
    matches = recognizer.query(place_map, frame, k=5, reader=reader)   # nearest first, with poses
"""

from __future__ import annotations

import datetime
import hashlib
import math
from dataclasses import asdict, dataclass, is_dataclass
from pathlib import Path

import msgspec
import numpy as np
import torch

from ..errors import EINetError
from ..io import check_output, writer_lock
from ..models import create_model, model_class
from ..nuscenes import Frame, NuScenesReader
from ..runs import Run, describe, to_device
from ..runs.describe import descriptor_of
from ..spec import check_batch, request_for
from .index import FaissBackend, QdrantBackend, check_index_options, index_params, new_backend
from .live import LiveFrames
from .map_store import MapRows, Match, PlaceMap, check_k, write_map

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
        run = Run(run)
        model, epoch = run.load_model(epoch)
        info = run.info()
        return cls(model, info["model"], info["preset"], info.get("overrides", {}), run=str(run.path.resolve()),
                   epoch=epoch, device=device)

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

    def describe(self, batch: dict, role: str = "query") -> np.ndarray:
        """(B, D) float32 descriptors of a batch dict of model inputs (checked against the model's input spec:
        a missing key, a wrong dtype or shape, or values that are not finite are refused, naming the key), as
        queries (a live frame looking for its place) or, `role="database"`, as map frames."""
        check_batch(batch, request_for(self.model))
        with torch.no_grad():
            return descriptor_of(self.model(to_device(batch, self.device)), role).float().cpu().numpy()

    def describe_frames(self, reader: NuScenesReader, frames: list[Frame], batch_size: int = 8,
                        progress: bool = False, workers: int = -1) -> np.ndarray:
        """(N, D) descriptors of frames read from their sensor files by `workers` loading processes."""
        tokens = [f.sample_token for f in frames]
        return describe(self.model, LiveFrames(reader), tokens, batch_size, "describing" if progress else None,
                        workers)

    # -- maps ---------------------------------------------------------------------------------------

    def build_map(self, dataroot: str | Path, version: str | None, out: str | Path, selection: FrameSelection,
                  index: str = "exact", index_options: dict | None = None, progress: bool = True,
                  workers: int = -1) -> PlaceMap:
        """Describe the selected frames and write the map database OUT; `workers` loading processes read
        the sensor files."""
        check_index_options(index, index_options)  # before any frame is described
        check_output(out, "map", "--map")
        reader = NuScenesReader(dataroot, version)
        frames = selection.frames(reader)
        vectors = self.describe_frames(reader, frames, progress=progress, workers=workers)
        params = index_params(index, index_options, len(frames), vectors.shape[1])
        spec = {"kind": index, "params": params}
        with writer_lock(out, "einet map build", wait=True):
            return write_map(out, self._map_identity(vectors.shape[1]), map_rows(frames, vectors), spec,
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

    def extend(self, path: str | Path, dataroot: str | Path, version: str | None, selection: FrameSelection,
               progress: bool = True, workers: int = -1) -> PlaceMap:
        """Add frames to a map (atomically: a new generation; the old one stays until the switch). A second
        extension of the same map waits for the first, then adds what the map still lacks: none is lost."""
        if not Path(path).is_dir():
            raise EINetError(f"{path}: no such map folder (build it with `einet map build`)")
        with writer_lock(path, "einet map extend", wait=True):
            return self._extend(path, dataroot, version, selection, progress, workers)

    def _extend(self, path: str | Path, dataroot: str | Path, version: str | None, selection: FrameSelection,
                progress: bool, workers: int) -> PlaceMap:
        old = self.open_map(path)
        reader = NuScenesReader(dataroot, version)
        have = {t.decode() for t in old.tokens}
        frames = [f for f in selection.frames(reader) if f.sample_token not in have]
        if not frames:
            return old
        vectors = self.describe_frames(reader, frames, progress=progress, workers=workers)
        new = map_rows(frames, vectors, old.manifest["scenes"], old.manifest["locations"])
        kept = {"descriptors": np.asarray(old.descriptors), "tokens": old.tokens, "poses": old.poses,
                "timestamps": old.timestamps, "scenes": old.scene_ids, "locations": old.location_ids}
        rows = MapRows({k: np.concatenate([v, new.columns[k]]) for k, v in kept.items()}, new.scenes, new.locations)
        spec = old.manifest["index"]
        kind, params = spec["kind"], spec["params"]
        old_gen = old.path / old.manifest["generation"]

        def backend(folder: Path):
            if kind == "qdrant":
                return QdrantBackend.open(folder, params, old.dim)  # write_map copied the collection
            return FaissBackend.open(old_gen, kind, params, old.descriptors)

        if kind == "qdrant":
            old.backend.client.close()
        return write_map(path, old.model, rows, spec, backend, first_new=len(old), previous=old)

    def query(self, place_map: PlaceMap, frame: Frame | dict, k: int = 5, reader: NuScenesReader | None = None
              ) -> list[Match] | list[list[Match]]:
        """Top-k map entries of a Frame (read from `reader`'s files): a list; of a batch dict: one per frame."""
        self.check_map(place_map)
        check_k(k, "query")  # before the frame is read and described
        if isinstance(frame, Frame):
            if reader is None:
                raise EINetError("query(frame) needs the reader of the frame's dataroot (reader=...)")
            return place_map.search(self.describe_frames(reader, [frame], workers=0), k)[0]
        return place_map.search(self.describe(frame), k)

    def _map_identity(self, dim: int) -> dict:
        return {**self.identity, "descriptor_dim": int(dim)}


@dataclass(frozen=True)
class FrameSelection:
    """Which frames a map holds: those of the named `scenes`, with the given sample `tokens`, or every drive
    of a `location`; `before` (YYYY-MM-DD) keeps only drives captured before that date."""

    scenes: tuple[str, ...] | None = None
    tokens: tuple[str, ...] | None = None
    location: str | None = None
    before: str | None = None

    def __post_init__(self):
        for name in ("scenes", "tokens"):
            value = getattr(self, name)
            if isinstance(value, str):  # a lone name would split into characters
                raise EINetError(f"frame selection: {name!r} takes a list of names, got the string {value!r}")
            if value is not None:
                object.__setattr__(self, name, tuple(value))
        if self.before is not None:
            try:
                day = datetime.date.fromisoformat(self.before)
            except (TypeError, ValueError):
                raise EINetError(f"--before {self.before!r}: not a date; write YYYY-MM-DD, e.g. 2018-09-01") from None
            object.__setattr__(self, "before", day.isoformat())  # compared as text with dates of that form

    def frames(self, reader: NuScenesReader) -> list[Frame]:
        """The selected frames in the reader's order; EINetError naming an unknown scene or token."""
        if self.scenes is None and self.tokens is None and self.location is None:
            raise EINetError("no frames selected for the map (give scenes, tokens or a location)")
        frames = reader.frames([self.location] if self.location else None)
        if self.before is not None:
            frames = [f for f in frames if f.date < self.before]
        if self.scenes is not None:
            unknown = sorted(set(self.scenes) - {f.scene_name for f in frames})
            if unknown:
                raise EINetError(f"{reader.dataroot}: no scene(s) {unknown[:5]} in {reader.version}")
            frames = [f for f in frames if f.scene_name in set(self.scenes)]
        if self.tokens is not None:
            by_token = {f.sample_token: f for f in frames}
            unknown = [t for t in self.tokens if t not in by_token]
            if unknown:
                raise EINetError(f"{reader.dataroot}: no sample token(s) {unknown[:5]} in {reader.version}")
            frames = [by_token[t] for t in self.tokens]
        if not frames:
            raise EINetError("no frames selected for the map (give scenes, tokens or a location)")
        return frames


def map_rows(frames: list[Frame], vectors: np.ndarray, scenes: list[str] | None = None,
             locations: list[str] | None = None) -> MapRows:
    """The map entries of `frames` (their descriptors `vectors`), scene and location ids continuing the
    names already in `scenes` and `locations`."""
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
    return MapRows(columns, scenes, locations)
