"""The learning study's folder: the `medium` world, its strict split of boston-seaport, one cache per working
resolution, the runs and the scores, each made once and reused.

    WORK/world                       the medium synthetic world (48 logs over 240 days, traffic)
    WORK/split                       NUSC-PR supervised, strict protocol, boston-seaport
    WORK/cache-<W>x<H>               the cache at each row's working resolution
    WORK/runs/<row>/seed<s>/         an `einet train` run (`einet.runs.Run`), scored in eval-val, eval-test
    WORK/floor/<model>-<set>/        the training-free descriptors' scores
    WORK/init/<model>-seed<s>/       a model's scores at its initialisation
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ...benchmark import SplitConfig
from ...nuscenes import NuScenesReader
from ...preprocess.cache import CacheConfig
from ...preprocess.run import preprocess
from ...runs import RunData
from ...spec import ImageSize
from ...synth import generate
from ..workspace import ensure_split
from .config import CACHE_SIZE, LOCATION, VERSION


@dataclass(frozen=True)
class LearningWorkspace:
    root: Path

    @property
    def world(self) -> Path:
        return self.root / "world"

    @property
    def split(self) -> Path:
        return self.root / "split"

    def cache(self, size: ImageSize = CACHE_SIZE) -> Path:
        return self.root / CacheConfig(size).folder_name()

    def data(self, size: ImageSize = CACHE_SIZE) -> RunData:
        return RunData(self.world, VERSION, self.split, self.cache(size))

    def run(self, row: str, seed: int) -> Path:
        return self.root / "runs" / row / f"seed{seed}"


def prepare(root: str | Path, sizes=(CACHE_SIZE,), workers: int = -1, progress: bool = True,
            world: str = "medium") -> LearningWorkspace:
    """The world, the split and a cache per size (each kept when already there)."""
    ws = LearningWorkspace(Path(root))
    generate(ws.world, world, seed=0, workers=workers, progress=progress)
    reader = NuScenesReader(ws.world, VERSION)
    ensure_split(reader, str(ws.world), VERSION, SplitConfig(protocol="strict", locations=(LOCATION,)), ws.split)
    for size in sorted(set(sizes), key=str):
        preprocess(ws.world, VERSION, ws.split, ws.cache(size), CacheConfig(size), workers=workers, progress=progress)
    return ws
