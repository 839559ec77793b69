"""The learning study's folder: the `medium` world, its strict split of boston-seaport, one cache per working
resolution, the runs and the scores, each made once and reused.

    WORK/world                       the medium synthetic world (48 logs over 240 days, traffic)
    WORK/split                       NUSC-PR supervised, strict protocol, boston-seaport
    WORK/split-self-supervised       the same queries' self-supervised split (Fig. 3: no positions in training)
    WORK/cache-<W>x<H>               the cache at each row's working resolution
    WORK/runs/<row>/seed<s>/         an `einet train` run (`einet.runs.Run`), scored in eval-val, eval-test
    WORK/floor/<model>-<set>/        the training-free descriptors' scores
    WORK/runs-self-supervised/, WORK/floor-self-supervised/   the same, trained and scored on the
                                     self-supervised split (scores at AR@1..25, Fig. 3's curve)
    WORK/init/<model>-seed<s>/       a model's scores at its initialisation
    WORK/split-paper, WORK/floor-paper         the paper protocol's split and floor (`einet study protocol`)
    WORK/zero-shot/                  the three Singapore locations' world, split, caches and floor (Table III,
                                     `einet study generalisation`)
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
from .config import CACHE_SIZE, LOCATION, SCHEMES, VERSION, scored_ns


@dataclass(frozen=True)
class LearningWorkspace:
    root: Path
    scheme: str = "supervised"  # which split the runs train on and every score is of

    @property
    def world(self) -> Path:
        return self.root / "world"

    @property
    def split(self) -> Path:
        return self.root / self._named("split")

    @property
    def ns(self) -> tuple[int, ...]:
        return scored_ns(self.scheme)

    @property
    def floor(self) -> Path:
        return self.root / self._named("floor")

    def _named(self, name: str) -> str:
        return name if self.scheme == "supervised" else f"{name}-{self.scheme}"

    def cache(self, size: ImageSize = CACHE_SIZE) -> Path:
        return self.root / CacheConfig(size).folder_name()

    def data(self, size: ImageSize = CACHE_SIZE) -> RunData:
        return RunData(self.world, VERSION, self.split, self.cache(size))

    def run(self, row: str, seed: int) -> Path:
        return self.root / self._named("runs") / row / f"seed{seed}"


def prepare(root: str | Path, sizes=(CACHE_SIZE,), workers: int = -1, progress: bool = True,
            world: str = "medium", scheme: str = "supervised") -> LearningWorkspace:
    """The world, the scheme's split and a cache per size (each kept when already there; a cache is shared by
    the splits: it holds frames by token)."""
    if scheme not in SCHEMES:
        raise ValueError(f"learning study: scheme must be one of {SCHEMES}, got {scheme!r}")
    ws = LearningWorkspace(Path(root), scheme)
    generate(ws.world, world, seed=0, workers=workers, progress=progress)
    reader = NuScenesReader(ws.world, VERSION)
    ensure_split(reader, str(ws.world), VERSION, SplitConfig(scheme=scheme, protocol="strict", locations=(LOCATION,)),
                 ws.split)
    for size in sorted(set(sizes), key=str):
        preprocess(ws.world, VERSION, ws.split, ws.cache(size), CacheConfig(size), workers=workers, progress=progress)
    return ws
