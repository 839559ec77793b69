"""How far does EINet's LiDAR branch get on its own? A fast in-memory study on the demo's split and cache.

EINet's LiDAR branch (an OT module over the rendered range image, here with a NetVLAD head) is trained
alone for a few epochs on the split's training tuples, with the project's lazy triplet loss, from range
images held in memory (no camera branch, no data loader: a minute or two per variant instead of hours of
full EINet). Variants: the range channel only, the rendered image (range + RGB + visibility), a branch of
twice the width with half the column pooling, and the rendered image with simulated parked cars (blocks
of near range in the lower rows) as augmentation. Reference in the same run: the training-free scan
context and handcrafted fusion descriptors on the same test queries, and two training-free descriptors of
the very rendered image the branch reads (its colours pooled in yaw-invariant bands, alone and beside scan
context), which show what its input holds. This is the study behind the README's remark that range-image
branches stay below the training-free floor on the `small` world.

    einet demo                     # once: the world, the split and the cache
    python benchmarks/lidar_branch_study.py [--variants range,rendered,wide,occluders] [--epochs 6]
    python benchmarks/lidar_branch_study.py --variants rendered --epochs 20 --lr-step 5   # the paper's schedule
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table, save  # noqa: E402
from world_difficulty import descriptors  # noqa: E402

from einet.models.handcrafted import relative_colour  # noqa: E402
from einet.models.layers.netvlad import NetVLADLoupe  # noqa: E402
from einet.models.layers.overlap import OverlapModule, pool_columns  # noqa: E402

DEMO = Path("data/demo")
VARIANTS = {  # channels of the rendered range image, d_model, column pooling, augmentation
    "range": ([0], 64, 4, False),
    "rendered": ([0, 1, 2, 3, 4], 64, 4, False),
    "wide": ([0, 1, 2, 3, 4], 128, 2, False),
    "occluders": ([0, 1, 2, 3, 4], 64, 4, True),
}


class LidarBranch(nn.Module):
    """EINet's OT-L module (tiny sizes by default) with a NetVLAD head in place of the fusion."""

    def __init__(self, channels: list[int], d_model: int, pool: int):
        super().__init__()
        self.channels, self.pool = channels, pool
        self.encoder = OverlapModule(32, len(channels), d_model, 2, 2 * d_model)
        self.head = NetVLADLoupe(d_model, 8, 64, gating=True)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        tokens = self.encoder(pool_columns(images[:, self.channels], self.pool))
        return nn.functional.normalize(self.head(nn.functional.normalize(tokens, dim=-1)), dim=-1)


def parked_cars(images: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """0-3 blocks per frame of 20-120 columns whose lower rows become a surface 3-10 m away, of one random
    colour: the kind of change moved parked cars make between drives."""
    images = images.clone()
    for frame in images:
        for _ in range(rng.integers(0, 4)):
            width = int(rng.integers(20, 120))
            col, top = int(rng.integers(0, frame.shape[-1] - width)), int(rng.integers(12, 24))
            frame[0, top:, col:col + width] = float(rng.uniform(3, 10))
            frame[1:4, top:, col:col + width] = torch.from_numpy(rng.uniform(0, 1, (3, 1, 1)).astype(np.float32))
            frame[4, top:, col:col + width] = 1.0
    return images


def rendered_colour(images: torch.Tensor, bands: int = 4, sectors: int = 48, harmonics: int = 8) -> torch.Tensor:
    """A training-free descriptor of the rendered range images' colours (B, 5, 32, W): the mean colour of
    the visible points in bands of rows x sectors of columns, as chromaticity and (lightly weighted)
    brightness relative to the frame's mean (as `colour_layout_camera` does with the images), then the
    magnitudes of the first Fourier harmonics along the sectors, which a yaw rotation leaves unchanged."""
    rgb, seen = images[:, 1:4], (images[:, 4:5] > 0).float()
    b, _, h, w = rgb.shape
    cells = (b, -1, bands, h // bands, sectors, w // sectors)
    mean = (rgb * seen).view(cells).sum((3, 5)) / seen.view(cells).sum((3, 5)).clamp(min=1)
    features = relative_colour(mean, 1, (2, 3), 0.1)
    return nn.functional.normalize(torch.fft.rfft(features, dim=-1).abs()[..., :harmonics].flatten(1), dim=-1)


def train_and_score(variant: str, data: torch.Tensor, index: dict, tuples: list, db, test, epochs: int,
                    seed: int, lr_step: int) -> dict:
    from einet.benchmark.metrics import evaluate_descriptors
    from einet.models.losses import lazy_triplet_loss, split_tuples

    channels, d_model, pool, augment = VARIANTS[variant]
    torch.manual_seed(seed)
    model = LidarBranch(channels, d_model, pool)
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-4)
    schedule = torch.optim.lr_scheduler.StepLR(optimiser, lr_step or epochs + 1, 0.5)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for _ in tqdm(range(epochs), desc=variant, unit="epoch"):
        for k in rng.permutation(len(tuples)):
            batch = data[[index[t] for t in tuples[k]]]
            query, pos, neg = split_tuples(model(parked_cars(batch, rng) if augment else batch), 2, 4)
            loss = lazy_triplet_loss(query, pos, neg, 0.5, "sum")
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        schedule.step()
    model.eval()

    def describe(tokens):
        with torch.no_grad():
            return torch.cat([model(data[[index[t] for t in tokens[i:i + 64]]])
                              for i in range(0, len(tokens), 64)]).numpy()

    result = evaluate_descriptors(describe(db.tokens), describe(test.tokens), test.ground_truth)
    return {"recall_at": {str(n): float(v) for n, v in result.recall_at.items()},
            "seconds": time.perf_counter() - start}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataroot", default=str(DEMO / "world"))
    parser.add_argument("--version", default="v1.0-trainval")
    parser.add_argument("--split", default=str(DEMO / "report/splits/supervised-strict-bs"))
    parser.add_argument("--cache", default=str(DEMO / "report/cache-64x32"))  # the demo EINet's resolution
    parser.add_argument("--location", default="boston-seaport")
    parser.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated: {', '.join(VARIANTS)}")
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--lr-step", type=int, default=0, help="halve the lr every N epochs (the paper: 5; "
                        "default: constant lr 1e-4)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variant(s) {', '.join(unknown)}; choose from {', '.join(VARIANTS)}")
    for path in (args.dataroot, args.split, args.cache):
        if not Path(path).exists():
            parser.error(f"{path} does not exist: run `einet demo` first, or pass --dataroot, --split and --cache")

    from einet.benchmark.files import load_set
    from einet.benchmark.metrics import evaluate_descriptors
    from einet.data.tuples import training_tuples
    from einet.models import create_model
    from einet.nuscenes import NuScenesReader
    from einet.preprocess.cache import load_record, rendered_from_record

    tuples = [t for t in training_tuples(args.split, args.location) if len(t) == 7]
    db, test = load_set(args.split, args.location, "database"), load_set(args.split, args.location, "test")
    tokens = sorted({t for tup in tuples for t in tup} | set(db.tokens) | set(test.tokens))
    index = {t: i for i, t in enumerate(tokens)}
    data = torch.from_numpy(np.stack([rendered_from_record(load_record(args.cache, t)) for t in tokens]))
    print(f"{len(tuples)} training tuples, {len(db.tokens)} database frames, {len(test.tokens)} test queries")

    floor = ("scan_context_lidar", "handcrafted_fusion")
    reader = NuScenesReader(args.dataroot, args.version)
    desc = descriptors(reader, sorted(set(db.tokens) | set(test.tokens)), {m: create_model(m).eval() for m in floor})
    results = {}
    colour = rendered_colour(data).numpy()
    desc["rendered_colour"] = {t: colour[index[t]] for t in db.tokens + test.tokens}
    w = 0.4  # scan context's weight beside the colours (the handcrafted fusion's is 0.6)
    desc["scan_context + rendered_colour"] = {
        t: np.concatenate([math.sqrt(w) * desc[floor[0]][t], math.sqrt(1 - w) * colour[index[t]]])
        for t in db.tokens + test.tokens}
    floor = (*floor, "rendered_colour", "scan_context + rendered_colour")
    for name in floor:
        r = evaluate_descriptors(np.stack([desc[name][t] for t in db.tokens]),
                                 np.stack([desc[name][t] for t in test.tokens]), test.ground_truth)
        results[name] = {"recall_at": {str(n): float(v) for n, v in r.recall_at.items()}, "seconds": None}
    for variant in variants:
        results[variant] = train_and_score(variant, data, index, tuples, db, test, args.epochs, args.seed,
                                           args.lr_step)
        print(f"{variant}: AR@1 {results[variant]['recall_at']['1']:.1f}", flush=True)

    schedule = f", lr x0.5 every {args.lr_step}" if args.lr_step else ""
    rows = [[name, "training-free" if name in floor else f"epochs: {args.epochs}{schedule}",
             *(f"{r['recall_at'][n]:.1f}" for n in ("1", "5", "10", "20")),
             "" if r["seconds"] is None else f"{r['seconds']:.0f}"] for name, r in results.items()]
    print_table(f"EINet's LiDAR branch alone vs the training-free floor ({args.location}, test queries, AR@N %)",
                ["descriptor", "training", "AR@1", "AR@5", "AR@10", "AR@20", "train s"], rows)
    path = save("lidar_branch_study", {"split": args.split, "epochs": args.epochs, "lr_step": args.lr_step,
                                       "seed": args.seed, "results": results})
    print(f"\nwritten {path}")
    return results


if __name__ == "__main__":
    main()
