"""The input contract between data and models: what a model reads, at which sizes, and where each batch key
comes from.

`InputSpec` is declared by every model (`PlaceModel.input_spec`) and recorded by `einet preprocess` in the
cache manifest; the loader compares the two before the first batch. `BATCH_KEYS` is the one table of batch
keys: its source (the cache, the sensor files or the pose tables), dtype and per-frame shape.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from .errors import EINetError
from .geometry import LIDAR_RANGE_SPEC, RangeImageSpec

# `images` are normalised per channel with ImageNet's statistics (what torchvision's encoders expect).
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def unnormalised(images):
    """(..., 3, H, W) ImageNet-normalised images (a tensor) -> the RGB they came from, in 0..1."""
    std = images.new_tensor(IMAGENET_STD).view(3, 1, 1)
    return images * std + images.new_tensor(IMAGENET_MEAN).view(3, 1, 1)


def normalised(rgb):
    """unnormalised's inverse: (..., 3, H, W) RGB in 0..1 (a tensor) -> ImageNet-normalised images."""
    return (rgb - rgb.new_tensor(IMAGENET_MEAN).view(3, 1, 1)) / rgb.new_tensor(IMAGENET_STD).view(3, 1, 1)


@dataclass(frozen=True)
class ImageSize:
    """A camera image's working resolution, in pixels; printed and parsed as WIDTHxHEIGHT."""

    width: int
    height: int

    def __post_init__(self):
        if not (isinstance(self.width, int) and isinstance(self.height, int) and self.width > 0 and self.height > 0):
            raise EINetError(f"image size: width and height must be positive integers, got {self.width}x{self.height}")

    def __str__(self) -> str:
        return f"{self.width}x{self.height}"

    @classmethod
    def parse(cls, text: str, option: str = "--image-size") -> ImageSize:
        """'640x352' -> ImageSize(640, 352); EINetError naming `option` otherwise."""
        try:
            width, height = (int(v) for v in text.lower().split("x"))
            return cls(width, height)
        except (ValueError, EINetError):
            raise EINetError(f"{option} must look like 640x352 (width x height, positive), got {text!r}") from None


PAPER_IMAGE_SIZE = ImageSize(640, 352)  # the paper's camera-branch input (nuScenes' 1600 x 900, scaled)


@dataclass(frozen=True)
class InputSpec:
    """What a model reads: the camera images' working resolution (None: no camera input), the LiDAR range
    image and, for EINet, the camera branch's pseudo range image (made inside the model, so not cached)."""

    image: ImageSize | None = None
    lidar_range: RangeImageSpec = LIDAR_RANGE_SPEC
    pseudo_range: RangeImageSpec | None = None

    def __str__(self) -> str:
        parts = [f"images {self.image}" if self.image else "no images", f"LiDAR range {_range(self.lidar_range)}"]
        if self.pseudo_range is not None:
            parts.append(f"pseudo range {_range(self.pseudo_range)}")
        return ", ".join(parts)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> InputSpec:
        return cls(image=ImageSize(**d["image"]) if d.get("image") else None,
                   lidar_range=RangeImageSpec(**d["lidar_range"]),
                   pseudo_range=RangeImageSpec(**d["pseudo_range"]) if d.get("pseudo_range") else None)


def _range(spec: RangeImageSpec) -> str:
    return (f"{spec.height}x{spec.width} (fov {spec.fov_up_deg:+g}/{spec.fov_down_deg:+g} deg, "
            f"max {spec.max_range:g} m, {spec.outside})")


@dataclass(frozen=True)
class BatchKey:
    source: str  # "cache" (einet preprocess), "lidar" (the scan file), "cameras" (the six JPEGs), "tables"
    dtype: str
    shape: str  # per frame; H x W is the working image size
    meaning: str
    at_image_size: bool = False  # tied to the working image resolution the cache was made at


BATCH_KEYS = {
    "images": BatchKey("cameras", "float32", "(6, 3, H, W)", "ImageNet-normalised RGB, clockwise from CAM_FRONT "
                       "(with keys at the cache's size, from the cache's working-size views where it holds them)"),
    "lidar_range": BatchKey("cache", "float32", "(5, 32, 1056)",
                            "range (m) and the rendered R, G, B, visible in 0..1; -1 where empty"),
    "sparse_depth": BatchKey("cache", "float32", "(6, H, W)", "LiDAR depth targets (m), 0 where none",
                             at_image_size=True),
    "calib": BatchKey("cache", "float32", "{intrinsics (6, 3, 3), cam_to_lidar (6, 4, 4), lidar_to_ego (4, 4)}",
                      "intrinsics at the working resolution, the camera -> LiDAR chain", at_image_size=True),
    "pose": BatchKey("tables", "float32", "(4, 4)", "LiDAR -> global at the scan's timestamp"),
    "points": BatchKey("lidar", "float32", "(N, 4)", "x, y, z, intensity in the LiDAR frame (a list, not stacked)"),
    "range_bev": BatchKey("lidar", "float32", "(10, 32, 1056)", "CVTNet's five range and five BEV layers"),
    "occupancy": BatchKey("lidar", "uint8", "(72, 72, 48)", "AdaFusion's voxel grid (0 or 1)"),
}
CALIB_SHAPES = {"intrinsics": (6, 3, 3), "cam_to_lidar": (6, 4, 4), "lidar_to_ego": (4, 4)}


def keys_from(source: str) -> frozenset[str]:
    return frozenset(k for k, v in BATCH_KEYS.items() if v.source == source)


def at_cache_size(keys) -> bool:
    """Whether these inputs are tied to the cache's working resolution (depth targets, intrinsics): then a
    model's images are that resolution too, and are read from the cache's working-size views."""
    return any(BATCH_KEYS[k].at_image_size for k in keys)


def check_keys(keys) -> None:
    unknown = sorted(set(keys) - set(BATCH_KEYS))
    if unknown:
        raise EINetError(f"unknown batch key(s) {unknown}; known: {', '.join(BATCH_KEYS)}")


@dataclass(frozen=True)
class FrameRequest:
    """What to load for each frame: the batch keys, the images' size (None: the source's own, the cache's
    working resolution), and how many `lidar_range` channels are read (1: the range alone, so a live frame
    needs neither its JPEGs nor the rendering)."""

    keys: tuple[str, ...]
    image: ImageSize | None = None
    lidar_channels: int = 5
    lidar_range: RangeImageSpec = LIDAR_RANGE_SPEC  # the range image live frames are rendered at

    def __post_init__(self):
        check_keys(self.keys)


def request_for(model, training: bool = False, keys=None) -> FrameRequest:
    """What `model` reads (with `training`, its loss's inputs too; `keys` instead names them)."""
    if keys is None:
        keys = (*model.required_inputs, *(model.training_inputs if training else ()))
    spec = model.input_spec
    return FrameRequest(tuple(dict.fromkeys(keys)), spec.image, model.lidar_channels, spec.lidar_range)


def frame_shape(key: str, request: FrameRequest) -> tuple | dict | None:
    """A batch key's per-frame shape under `request` (None for a size the request leaves to the source, the
    images' without `request.image`; None for `points`, whose length varies)."""
    image, rng = request.image, request.lidar_range
    return {"images": (6, 3, image.height, image.width) if image else (6, 3, None, None),
            "lidar_range": (5, rng.height, rng.width),
            "sparse_depth": (6, image.height, image.width) if image else (6, None, None),
            "calib": CALIB_SHAPES, "pose": (4, 4), "range_bev": (10, LIDAR_RANGE_SPEC.height, LIDAR_RANGE_SPEC.width),
            "occupancy": (72, 72, 48), "points": None}[key]


def check_batch(batch, request: FrameRequest, finite: bool = True) -> None:
    """Refuse a batch that does not hold `request`'s keys with the dtypes and shapes of BATCH_KEYS (and, with
    `finite`, values that are not finite): one EINetError naming the key, instead of an error deep in a model."""
    if not isinstance(batch, dict):
        raise EINetError(f"a batch is a dict of batch keys, got {type(batch).__name__}")
    for key in request.keys:
        if key not in batch:
            raise EINetError(f"batch key {key!r} is missing; the batch has {sorted(batch)}")
        want = frame_shape(key, request)
        if key == "points":
            scans = batch[key]
            if not isinstance(scans, (list, tuple)) or not all(_is(t, "float32", 2) and t.shape[1] == 4 for t in scans):
                raise EINetError("batch key 'points': expected a list of float32 (N, 4) tensors, one per frame")
            continue
        if key == "calib":
            if not isinstance(batch[key], dict) or not {"intrinsics", "cam_to_lidar"} <= set(batch[key]):
                raise EINetError(f"batch key 'calib': expected a dict of {', '.join(CALIB_SHAPES)}")
            for part, value in batch[key].items():
                if part in want:
                    _check_value(f"calib.{part}", value, BATCH_KEYS[key].dtype, want[part], finite)
            continue
        _check_value(key, batch[key], BATCH_KEYS[key].dtype, want, finite)


def _is(value, dtype: str, ndim: int) -> bool:
    import torch

    return isinstance(value, torch.Tensor) and str(value.dtype) == f"torch.{dtype}" and value.ndim == ndim


def _check_value(name: str, value, dtype: str, want: tuple, finite: bool) -> None:
    import torch

    fits = _is(value, dtype, len(want) + 1) and all(w is None or w == h for w, h in zip(want, value.shape[1:]))
    if not fits:
        got = f"{value.dtype} {tuple(value.shape)}" if isinstance(value, torch.Tensor) else type(value).__name__
        shown = "(B, " + ", ".join("?" if w is None else str(w) for w in want) + ")"
        raise EINetError(f"batch key {name!r}: expected a {dtype} tensor of shape {shown}, got {got}")
    if finite and value.is_floating_point() and not torch.isfinite(value).all():
        raise EINetError(f"batch key {name!r} holds values that are not finite (NaN or infinite)")
