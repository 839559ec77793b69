"""What EINet's camera branch gives the fusion after training: the depth error, and how much its tokens
differ from frame to frame next to the LiDAR branch's.

For trained EINet runs (their last checkpoint) on validation queries of the learning benchmark's split: the
median absolute relative error of the predicted depth at the LiDAR's points, and the spread of each branch's
OT tokens over the frames (the standard deviation across frames, averaged over token positions and channels,
after the L2 normalisation the fusion applies). Near-constant camera tokens carry no place; tokens that vary
are half of what the fusion's NetVLAD aggregates.

    python benchmarks/camera_depth.py RUN [RUN ...] [--work data/learning] [--frames 32]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table, save  # noqa: E402
from learning import cache_dir  # noqa: E402


def token_spread(tokens: torch.Tensor) -> float:
    """(frames, W, d) -> the mean over positions and channels of the std across frames (unit-norm tokens)."""
    return float(torch.nn.functional.normalize(tokens, dim=-1).std(0).mean())


def measure(run: Path, reader, work: Path, tokens: list[str]) -> dict:
    from einet.data import CachedFrames
    from einet.models.layers.overlap import pool_columns
    from einet.online import PlaceRecognizer
    from einet.train.loop import run_info

    model = PlaceRecognizer.from_run(run).model  # the last checkpoint, in eval mode
    loader = CachedFrames(reader, cache_dir(work, (model.cfg.image_height, model.cfg.image_width)))
    batch = loader.batch_for(model, tokens, training=True)
    with torch.no_grad():
        out = model(batch)
        lidar = batch["lidar_range"] if model.cfg.appearance else batch["lidar_range"][:, :1]
        camera_tokens = model.ot_camera(pool_columns(out["pseudo_range"], model.cfg.column_pool))
        lidar_tokens = model.ot_lidar(pool_columns(lidar, model.cfg.column_pool))
    target = batch["sparse_depth"]
    hit = target > 0
    return {"run": str(run), "warmup_steps": run_info(run)["train"].get("warmup_steps", 0),
            "depth_abs_rel": float(((out["depth"] - target).abs() / target)[hit].median()),
            "camera_token_spread": token_spread(camera_tokens), "lidar_token_spread": token_spread(lidar_tokens)}


def main(argv=None) -> dict:
    from einet.benchmark.files import load_set
    from einet.nuscenes import NuScenesReader

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="trained EINet run folders")
    parser.add_argument("--work", type=Path, default=Path("data/learning"), help="the learning benchmark's folder")
    parser.add_argument("--frames", type=int, default=32, help="validation queries measured")
    args = parser.parse_args(argv)
    reader = NuScenesReader(args.work / "world", "v1.0-trainval")
    val = load_set(args.work / "split", "boston-seaport", "val").tokens
    tokens = [val[i] for i in np.random.default_rng(0).choice(len(val), args.frames, replace=False)]
    results = [measure(run, reader, args.work, tokens) for run in args.runs]
    print_table(f"EINet's camera branch after training, {args.frames} validation queries",
                ["run", "warm-up steps", "depth abs rel", "camera token spread", "LiDAR token spread"],
                [[r["run"], r["warmup_steps"], f"{r['depth_abs_rel']:.3f}", f"{r['camera_token_spread']:.4f}",
                  f"{r['lidar_token_spread']:.4f}"] for r in results])
    print(f"\nwritten {save('camera_depth', {'frames': args.frames, 'results': results})}")
    return {"results": results}


if __name__ == "__main__":
    main()
