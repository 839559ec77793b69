"""The training tuples of a NUSC-PR split, and the check that a split and a cache come from the same data."""

from __future__ import annotations

from pathlib import Path

from ..benchmark.files import load_manifest, load_set
from ..errors import EINetError
from ..nuscenes import NuScenesReader
from ..preprocess.cache import load_cache_manifest


def check_same_data(reader: NuScenesReader, split_dir: str | Path, cache: str | Path) -> None:
    """Refuse a split and a cache (or either and the dataroot) made from different data, naming both sides."""
    from ..nuscenes import dataset_fingerprint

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


def training_tuples(split_dir: str | Path, location: str | None = None) -> list[list[str]]:
    """[query, positive..., negative...] token lists of a split's training queries."""
    manifest = load_manifest(split_dir)
    out = []
    for loc in [location] if location else manifest["config"]["locations"]:
        s = load_set(split_dir, loc, "train")
        out += [[q, *p, *n] for q, p, n in zip(s.tokens, s.positives, s.negatives)]
    return out
