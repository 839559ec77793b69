"""`RunData`: the data a run reads (a dataroot, a NUSC-PR split, the split's preprocessing cache), and the
check that the three come from the same dataset."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..benchmark.files import load_manifest
from ..data import CachedFrames
from ..errors import EINetError
from ..nuscenes import NuScenesReader, dataset_fingerprint
from ..preprocess.cache import load_cache_manifest


@dataclass(frozen=True)
class RunData:
    dataroot: str | Path
    version: str | None
    split: str | Path
    cache: str | Path

    def reader(self) -> NuScenesReader:
        return NuScenesReader(self.dataroot, self.version)

    def frames(self, reader: NuScenesReader | None = None) -> CachedFrames:
        """The cache's frames, once split, cache and dataroot are checked to be of one dataset."""
        reader = reader or self.reader()
        check_same_data(reader, self.split, self.cache)
        return CachedFrames(reader, self.cache)


def check_same_data(reader: NuScenesReader, split_dir: str | Path, cache: str | Path) -> None:
    """Refuse a split and a cache (or either and the dataroot) made from different data, naming both sides."""
    split_print = load_manifest(split_dir)["dataset_fingerprint"]
    manifest = load_cache_manifest(cache)
    cache_print = manifest.get("dataset_fingerprint")
    if split_print != cache_print:
        raise EINetError(f"split {split_dir} (data fingerprint {split_print}) and cache {cache} (fingerprint "
                         f"{cache_print}, made from {manifest.get('dataroot')}) come from different data")
    here = dataset_fingerprint(reader)
    if split_print != here:
        raise EINetError(f"split {split_dir} and cache {cache} (data fingerprint {split_print}) were not made "
                         f"from {reader.dataroot}/{reader.version} (fingerprint {here})")
