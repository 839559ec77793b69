"""The one folder every experiment works in (`einet experiments`, `einet demo`, `einet study`): its data, its
NUSC-PR splits, one cache per working resolution, the runs and the scores, each made once and reused.

    WORK/world                       the synthetic world of the budget (absent when --dataroot names the data)
    WORK/split[-SCHEME][-PROTOCOL]   NUSC-PR of the training location: supervised or self-supervised (Fig. 3),
                                     strict or paper protocol (the suffix names what is not the default)
    WORK/cache-<W>x<H>               the frames of every split, at each row's working resolution (by token)
    WORK/runs[-SCHEME][-PROTOCOL]/<row>/seed<s>/   an `einet train` run (`einet.runs.Run`), scored in
                                     RUN/eval-<set> (test, val; other folders for swaps and other splits)
    WORK/floor[-SCHEME][-PROTOCOL]/<model>-<set>/  the training-free descriptors' scores
    WORK/init/<row>-seed<s>/         a row's model scored at its initialisation
    WORK/zero-shot/                  Table III's locations: their world (when the budget makes one), split,
                                     caches and floor
A split is rebuilt only when its settings or the data changed, and then no score of the old one is reused
(scores are keyed on the split's content hash: experiments/scores.py).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import msgspec

from ..benchmark import SplitConfig, build
from ..benchmark.files import FORMAT
from ..errors import EINetError
from ..io import read_json
from ..nuscenes import NuScenesReader, dataset_fingerprint
from ..preprocess.cache import CacheConfig
from ..preprocess.run import preprocess
from ..runs import RunData
from ..spec import ImageSize
from ..synth import generate
from .budgets import CACHE_SIZE, PROTOCOLS, SCHEMES

VERSION = "v1.0-trainval"
LOCATION = "boston-seaport"  # the paper trains every table's models here


@dataclass(frozen=True)
class Workspace:
    root: Path
    scheme: str = "supervised"  # which split the runs train on and every score is of
    protocol: str = "strict"
    dataroot: Path | None = None  # the data; None: WORK/world, the synthetic world made there
    version: str = VERSION
    location: str = LOCATION
    image_size: ImageSize = CACHE_SIZE  # the cache the floor and most rows read (a budget's)

    def __post_init__(self):
        if self.scheme not in SCHEMES or self.protocol not in PROTOCOLS:
            raise EINetError(f"workspace: scheme must be one of {SCHEMES} and protocol one of {PROTOCOLS}, got "
                             f"{self.scheme!r} and {self.protocol!r}")
        object.__setattr__(self, "root", Path(self.root))
        object.__setattr__(self, "dataroot", Path(self.dataroot) if self.dataroot else self.root / "world")

    @property
    def split(self) -> Path:
        return self.root / self._named("split")

    @property
    def ns(self) -> tuple[int, ...]:
        from .variants import scored_ns

        return scored_ns(self.scheme)

    @property
    def floor(self) -> Path:
        return self.root / self._named("floor")

    def _named(self, name: str) -> str:
        return "-".join([name, *(s for s in (self.scheme, self.protocol) if s not in ("supervised", "strict"))])

    def with_scheme(self, scheme: str) -> Workspace:
        return replace(self, scheme=scheme)

    def with_protocol(self, protocol: str) -> Workspace:
        return replace(self, protocol=protocol)

    def cache(self, size: ImageSize | None = None) -> Path:
        return self.root / CacheConfig(size or self.image_size).folder_name()

    def data(self, size: ImageSize | None = None) -> RunData:
        return RunData(self.dataroot, self.version, self.split, self.cache(size))

    def run_data(self) -> RunData:
        """The split's data for scoring trained runs: each reads its own cache (the one it was trained from)."""
        return RunData(self.dataroot, self.version, self.split, None)

    def run(self, row: str, seed: int) -> Path:
        return self.root / self._named("runs") / row / f"seed{seed}"

    def split_config(self) -> SplitConfig:
        return SplitConfig(scheme=self.scheme, protocol=self.protocol, locations=(self.location,))


def ensure_split(reader: NuScenesReader, dataroot: str, version: str, cfg: SplitConfig, out: Path) -> Path:
    """The split of `cfg` in OUT, built unless OUT already holds it for this data (an older format is rebuilt)."""
    manifest_path = out / "manifest.json"
    if manifest_path.is_file():
        old = read_json(manifest_path, "split manifest", f"delete {out} to build the split again")
        same_cfg = old.get("config") == msgspec.json.decode(msgspec.json.encode(cfg.to_dict()))
        current = same_cfg and old.get("format") == FORMAT  # an older format is rebuilt, not refused
        if current and old.get("dataset_fingerprint") == dataset_fingerprint(reader):
            return out
    build(dataroot, version, cfg, out, reader=reader)
    return out


def prepare(ws: Workspace, sizes=(), workers: int = -1, progress: bool = True,
            world: str | None = None, world_overrides: dict | None = None) -> Workspace:
    """The data (the synthetic `world` preset generated into WORK/world when given), the workspace's split
    and a cache per size, each kept when already there (a cache is shared by the splits: it holds frames by
    token)."""
    if world is not None:
        generate(ws.dataroot, world, seed=0, workers=workers, progress=progress, **(world_overrides or {}))
    reader = NuScenesReader(ws.dataroot, ws.version)
    present = sorted({s.location for s in reader.scenes})
    if ws.location not in present:
        raise EINetError(f"{ws.dataroot}/{ws.version} has no scenes of {ws.location!r} (the training location); "
                         f"it has {present}")
    ensure_split(reader, str(ws.dataroot), ws.version, ws.split_config(), ws.split)
    for size in sorted({ws.image_size, *sizes}, key=str):
        preprocess(ws.dataroot, ws.version, ws.split, ws.cache(size), CacheConfig(size), workers=workers,
                   progress=progress)
    return ws
