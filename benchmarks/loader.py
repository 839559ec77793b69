"""The input pipeline: training tuples a second at the paper preset, and how long a real step waits for data.

1. Tuples a second for the paper preset's inputs (EINet at 640 x 352: six images, the rendered range image,
   depth targets, calibration, pose) on nuScenes-size frames (six 1600 x 900 JPEGs, as
   `preprocess_end_to_end.py` renders them). Reference in the same run: the synchronous loader einet had
   before the pipeline (every JPEG decoded at full size, then resized, in the training process). Then the
   pipeline (`einet.data.tuple_loader`: EINet's images from the cache's working-size views, DataLoader
   workers) with 0, 1 and 2 workers. The images' difference between the two paths is printed per channel
   (0..255 units); every other key is checked bit for bit.
2. The data-wait share of a real training run (the time a step waits for its batch over the step time, as
   `einet train` logs it in log.csv's `data_wait`) for EINet's CPU preset on the tiny world, with 0 and 2
   workers.
3. Whether caching the views at the working size too would pay: bytes a frame on disk against the time to
   get a frame's six views, from the JPEGs or from such a cache.

    python benchmarks/loader.py [--world DIR] [--tuples 24]
"""

from __future__ import annotations

import argparse
import csv
import io
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import print_table, save
from preprocess_end_to_end import nuscenes_size_world


def reference_images(source, token: str, size):
    """The loader before the pipeline: each view decoded at full size, resized (bilinear), then normalised
    with torch's arithmetic."""
    import torch
    from PIL import Image

    from einet.nuscenes import read_image
    from einet.spec import IMAGENET_MEAN, IMAGENET_STD

    frame = source.frames[token]
    views = [np.asarray(Image.fromarray(read_image(source.reader.path(c))).resize((size.width, size.height),
                                                                                  Image.BILINEAR))
             for c in frame.cameras]
    x = torch.from_numpy(np.stack(views)).movedim(-1, -3).float() / 255.0
    return (x - torch.tensor(IMAGENET_MEAN).view(3, 1, 1)) / torch.tensor(IMAGENET_STD).view(3, 1, 1)


def paper_cache(world: Path, out: Path):
    """Every frame of the world cached at the paper's 640 x 352 (the manifest as `einet preprocess` writes it)."""
    from einet.io import write_json
    from einet.nuscenes import NuScenesReader, dataset_fingerprint
    from einet.preprocess.cache import FORMAT, CacheConfig, frame_record, write_record

    reader = NuScenesReader(world, "v1.0-trainval")
    cfg = CacheConfig()
    write_json(out / "manifest.json", {"format": FORMAT, "dataroot": str(world), "version": "v1.0-trainval",
                                       "dataset_fingerprint": dataset_fingerprint(reader), "split": "",
                                       "config": cfg.to_dict(), "frames": len(reader), "bad_frames": 0})
    for f in reader.frames():
        write_record(out, f.sample_token, frame_record(world, f, cfg))
    return reader


def tuples_per_second(world: Path, cache: Path, n: int) -> tuple[list, dict, dict]:
    import torch

    from einet.data import CachedFrames, TupleDataset
    from einet.data.pipeline import EpochSteps, tuple_loader
    from einet.data.sources import collate
    from einet.models import create_model
    from einet.nuscenes import NuScenesReader
    from einet.spec import request_for

    source = CachedFrames(NuScenesReader(world, "v1.0-trainval"), cache)
    tokens = sorted(source.frames)
    rng = np.random.default_rng(0)
    tuples = [list(rng.choice(tokens, 7, replace=False)) for _ in range(n)]
    request = request_for(create_model("einet", preset="paper", pretrained=False), training=True)
    size = request.image

    def reference(t):
        frames = [source.frame_inputs(tok, request) for tok in t]
        for tok, f in zip(t, frames):
            f["images"] = reference_images(source, tok, size)
        return collate(frames)

    rows, diffs = [], {"mean": np.zeros(3), "max": np.zeros(3)}
    start = time.perf_counter()
    for t in tuples:
        reference(t)
    ref_rate = n / (time.perf_counter() - start)
    rows.append(["synchronous, full-size decode (before)", "-", f"{ref_rate:.2f}", "1.00"])
    rates = {}
    for workers in (0, 1, 2):
        sampler = EpochSteps(len(tuples), len(tuples), seed=0)
        loader = tuple_loader(TupleDataset(source, tuples, request), sampler, workers, torch.device("cpu"))
        start = time.perf_counter()
        for _ in loader:
            pass
        rates[workers] = n / (time.perf_counter() - start)
        rows.append(["pipeline (the cache's working-size views)", str(workers), f"{rates[workers]:.2f}",
                     f"{rates[workers] / ref_rate:.2f}"])
    checked = 6  # tuples compared with the reference, key by key
    for t in tuples[:checked]:
        new, old = source.batch(t, request), reference(t)
        for key in new:
            if key == "images":
                d = ((new[key] - old[key]) * torch.tensor([0.229, 0.224, 0.225]).view(3, 1, 1) * 255).abs()
                diffs["mean"] += d.mean(dim=(0, 1, 3, 4)).numpy() / checked  # in 0..255 units
                diffs["max"] = np.maximum(diffs["max"], d.amax(dim=(0, 1, 3, 4)).numpy())
            elif key == "calib":
                assert all(torch.equal(new[key][k], old[key][k]) for k in new[key]), key
            else:
                assert torch.equal(new[key], old[key]), key
    return rows, {"reference": ref_rate, **{f"workers_{w}": r for w, r in rates.items()}}, \
        {k: v.round(3).tolist() for k, v in diffs.items()}


def data_wait(work: Path) -> dict:
    """log.csv's data_wait of one epoch of EINet's CPU preset with 0 and 2 workers on the tiny world."""
    from einet.cli import main
    from einet.runs import RunData
    from einet.synth import generate
    from einet.train.config import TrainConfig
    from einet.train.trainer import train

    world, split, cache = work / "tiny", work / "tiny-split", work / "tiny-cache"
    generate(world, "tiny", seed=0, workers=2, progress=False)
    main(["benchmark", "build", "--dataroot", str(world), "--locations", "boston-seaport", "--out", str(split)])
    main(["preprocess", "--dataroot", str(world), "--split", str(split), "--out", str(cache), "--image-size",
          "64x32", "--workers", "2", "--quiet"])
    out = {}
    for workers in (0, 2):
        cfg = TrainConfig(model="einet", preset="cpu", epochs=1, lr=1e-4, validate=False, workers=workers)
        run = work / f"run-{workers}"
        train(RunData(world, "v1.0-trainval", split, cache), run, cfg, progress=False)
        with open(run / "log.csv") as f:
            row = list(csv.DictReader(f))[-1]
        out[workers] = {"data_wait": float(row["data_wait"]), "seconds": float(row["seconds"])}
    return out


def cached_images(cache: Path, world: Path, repeat: int = 3) -> dict:
    """Would caching the six views at 640 x 352 pay? Bytes a frame on disk and milliseconds to get a frame's
    six working-size views: from the 1600 x 900 JPEGs (the pipeline's DCT-scaled decode + resize), from
    cached raw uint8 (.npy), or from cached re-encoded JPEGs (quality 90, a second lossy generation)."""
    from PIL import Image

    from einet.data.images import resized
    from einet.nuscenes import NuScenesReader, read_image
    from einet.spec import PAPER_IMAGE_SIZE

    reader = NuScenesReader(world, "v1.0-trainval")
    frames = reader.frames()[:8]
    size, wh = PAPER_IMAGE_SIZE, (PAPER_IMAGE_SIZE.width, PAPER_IMAGE_SIZE.height)
    raw, jpegs = {}, {}
    for f in frames:
        views = [resized(read_image(reader.path(c), wh), size) for c in f.cameras]
        buf = io.BytesIO()
        np.save(buf, np.stack(views))
        raw[f.sample_token] = buf.getvalue()
        jpegs[f.sample_token] = []
        for v in views:
            b = io.BytesIO()
            Image.fromarray(v).save(b, "JPEG", quality=90)
            jpegs[f.sample_token].append(b.getvalue())

    def timed(fn) -> float:
        best = []
        for _ in range(repeat):
            start = time.perf_counter()
            for f in frames:
                fn(f)
            best.append((time.perf_counter() - start) / len(frames))
        return 1000 * float(np.median(best))

    ms = {"from the JPEGs (the pipeline)": timed(lambda f: [resized(read_image(reader.path(c), wh), size)
                                                            for c in f.cameras]),
          "cached raw uint8": timed(lambda f: np.load(io.BytesIO(raw[f.sample_token]))),
          "cached JPEG q90": timed(lambda f: [np.asarray(Image.open(io.BytesIO(b)).convert("RGB"))
                                              for b in jpegs[f.sample_token]])}
    kib = {"from the JPEGs (the pipeline)": 0.0,
           "cached raw uint8": float(np.mean([len(v) for v in raw.values()])) / 1024,
           "cached JPEG q90": float(np.mean([sum(map(len, v)) for v in jpegs.values()])) / 1024}
    npz = float(np.mean([p.stat().st_size for p in (cache / "frames").rglob("*.npz")])) / 1024
    return {"ms_per_frame": ms, "extra_kib_per_frame": kib, "cache_kib_per_frame": npz}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", type=Path, help="a 1600 x 900 world: reused where it exists, else written "
                                                   "there (default: a fresh one in a temporary folder)")
    parser.add_argument("--tuples", type=int, default=24, help="tuples of 7 frames read per loader")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        world = args.world or tmp / "world"
        if not (world / "v1.0-trainval").is_dir():
            nuscenes_size_world(world)
        paper_cache(world, tmp / "cache")
        rows, rates, diffs = tuples_per_second(world, tmp / "cache", args.tuples)
        print_table(f"Paper-preset training tuples (7 frames of six 1600 x 900 JPEGs) a second, {args.tuples} "
                    "tuples", ["loader", "workers", "tuples/s", "x before"], rows)
        print(f"\nimages, pipeline - before, per channel R/G/B (0..255): mean {diffs['mean']}, max "
              f"{diffs['max']}; every other key bit for bit equal")
        images = cached_images(tmp / "cache", world)
        wait = data_wait(tmp)
    print_table("Data-wait share of EINet's CPU-preset training (tiny world, one epoch)",
                ["workers", "data wait / step time", "epoch s"],
                [[w, f"{100 * v['data_wait']:.1f} %", f"{v['seconds']:.1f}"] for w, v in wait.items()])
    print_table(f"Six 640 x 352 views of a frame (the cache holds {images['cache_kib_per_frame']:.0f} KiB a frame)",
                ["source", "ms per frame", "KiB a frame added to the cache"],
                [[k, f"{v:.1f}", f"{images['extra_kib_per_frame'][k]:.0f}"] for k, v in images["ms_per_frame"].items()])
    targets = {"1 worker >= 3x before": rates["workers_1"] >= 3 * rates["reference"],
               "2 workers >= 1.6x 1 worker": rates["workers_2"] >= 1.6 * rates["workers_1"],
               "data wait <= 10 % with 2 workers": wait[2]["data_wait"] <= 0.10}
    print_table("Targets", ["target", "holds"], [[k, v] for k, v in targets.items()])
    payload = {"tuples_per_s": rates, "image_difference_0_255": diffs, "data_wait": wait,
               "working_size_images": images, "targets": targets}
    path = save("loader", payload)
    print(f"\nwritten {path}")
    return payload


if __name__ == "__main__":
    main()
