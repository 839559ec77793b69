"""`einet preprocess`: build the cache for every frame a split uses, in parallel, resumable."""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from tqdm import tqdm

from ..benchmark.build import dataset_fingerprint
from ..benchmark.files import load_manifest, load_set
from ..errors import EINetError
from ..io import write_json
from ..nuscenes import NuScenesReader
from .cache import FORMAT, CacheConfig, frame_path, frame_record, write_record


def split_tokens(split_dir: str | Path) -> list[str]:
    """Every keyframe a split refers to: database, queries, positives and negatives."""
    manifest = load_manifest(split_dir)
    tokens = set()
    for location in manifest["config"]["locations"]:
        for name in ("database", "train", "val", "test"):
            s = load_set(split_dir, location, name)
            tokens.update(s.tokens)
            for group in (s.positives or []) + (s.negatives or []):
                tokens.update(group)
    return sorted(tokens)


def _work(dataroot: str, frames: list, cfg: CacheConfig, cache: str, skip_bad: bool) -> list:
    """One worker's share: (token, error or None) per frame. Frames travel to the worker whole, so it
    never loads the tables itself."""
    done = []
    for frame in frames:
        try:
            write_record(cache, frame.sample_token, frame_record(dataroot, frame, cfg))
            done.append((frame.sample_token, None))
        except EINetError as err:
            if not skip_bad:
                raise
            done.append((frame.sample_token, str(err)))
    return done


def preprocess(dataroot: str | Path, version: str, split_dir: str | Path, cache: str | Path,
               cfg: CacheConfig | None = None, workers: int = 1, skip_bad: bool = False,
               progress: bool = True) -> dict:
    """Fill the cache; returns the manifest. Frames already cached are skipped (resume)."""
    cfg = cfg or CacheConfig()
    cache = Path(cache)
    reader = NuScenesReader(dataroot, version)
    split = load_manifest(split_dir)
    fingerprint = dataset_fingerprint(reader)
    if split["dataset_fingerprint"] != fingerprint:
        raise EINetError(f"split {split_dir} was built from other data (fingerprint {split['dataset_fingerprint']}) "
                         f"than {dataroot}/{version} (fingerprint {fingerprint})")
    old = cache / "manifest.json"
    if old.is_file():
        import msgspec

        previous = msgspec.json.decode(old.read_bytes())
        if previous.get("dataset_fingerprint") != fingerprint or previous.get("config") != cfg.to_dict():
            raise EINetError(f"{cache} holds a cache of other data or settings ({previous.get('dataroot')}, "
                             f"{previous.get('config')}); use another --out")
    by_token = {f.sample_token: f for f in reader.frames()}
    wanted = split_tokens(split_dir)
    todo = [by_token[t] for t in wanted if not frame_path(cache, t).is_file()]
    started = time.perf_counter()
    bad: dict[str, str] = {}
    bar = tqdm(total=len(wanted), initial=len(wanted) - len(todo), unit="frame", desc="preprocess",
               disable=not progress)
    chunks = [todo[i:i + 16] for i in range(0, len(todo), 16)]
    if workers <= 1:
        results = (_work(str(dataroot), c, cfg, str(cache), skip_bad) for c in chunks)
        for done in results:
            bad.update({t: e for t, e in done if e})
            bar.update(len(done))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            jobs = [pool.submit(_work, str(dataroot), c, cfg, str(cache), skip_bad) for c in chunks]
            for job in as_completed(jobs):
                done = job.result()
                bad.update({t: e for t, e in done if e})
                bar.update(len(done))
    bar.close()
    seconds = time.perf_counter() - started
    write_json(cache / "report.json", {"bad_frames": [{"token": t, "error": e} for t, e in sorted(bad.items())],
                                       "processed": len(todo), "seconds": round(seconds, 2)})
    manifest = {"format": FORMAT, "dataroot": str(dataroot), "version": version, "dataset_fingerprint": fingerprint,
                "split": str(split_dir), "config": cfg.to_dict(), "frames": len(wanted) - len(bad),
                "bad_frames": len(bad)}
    write_json(cache / "manifest.json", manifest)
    return {**manifest, "processed": len(todo), "seconds": seconds}
