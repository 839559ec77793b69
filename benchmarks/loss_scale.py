"""Loss scale: the gradient each EINet loss term sends into the camera encoder, with L_d and L_r reduced as
means (the code's default) or as sums over points (as the paper prints them), at the paper's weights
(0.01 L_d + L_t + 0.01 L_r).

For a few training tuples of the learning benchmark's split (its medium world and cache), the CPU preset at
its initialisation: the L2 norm of d(weight * term) / d(camera encoder parameters), per term and reduction.
A term whose gradient is orders of magnitude below the triplet's barely trains the encoder; one far above it
drowns the triplet.

    python benchmarks/loss_scale.py [--work data/learning] [--tuples 8]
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

TERMS = ("depth", "triplet", "reprojection")


def encoder_grad_norms(model, batch: dict, positives: int, negatives: int, seed: int) -> dict[str, float]:
    weights = model.cfg.loss_weights
    params = [p for p in model.camera.parameters() if p.requires_grad]
    losses = model.training_loss(model(batch), batch, positives, negatives, torch.Generator().manual_seed(seed))
    norms = {}
    for term in TERMS:
        grads = torch.autograd.grad(weights[term] * losses[term], params, retain_graph=True, allow_unused=True)
        norms[term] = float(torch.sqrt(sum((g ** 2).sum() for g in grads if g is not None)))
    lidar = [p for p in model.ot_lidar.parameters() if p.requires_grad]  # for scale: the LiDAR branch's share
    grads = torch.autograd.grad(losses["triplet"], lidar, retain_graph=True, allow_unused=True)
    norms["triplet_lidar_branch"] = float(torch.sqrt(sum((g ** 2).sum() for g in grads if g is not None)))
    norms.update({f"{term}_value": losses[term].item() for term in TERMS})
    return norms


def main(argv=None) -> dict:
    from einet.benchmark.files import load_manifest
    from einet.data import CachedFrames, training_tuples
    from einet.models import create_model
    from einet.nuscenes import NuScenesReader

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", type=Path, default=Path("data/learning"), help="the learning benchmark's folder")
    parser.add_argument("--tuples", type=int, default=8, help="training tuples measured")
    args = parser.parse_args(argv)
    split_cfg = load_manifest(args.work / "split")["config"]
    positives, negatives = split_cfg["n_positives"], split_cfg["n_negatives"]
    loader = CachedFrames(NuScenesReader(args.work / "world", "v1.0-trainval"), cache_dir(args.work))
    tuples = training_tuples(args.work / "split")
    picks = np.random.default_rng(0).choice(len(tuples), args.tuples, replace=False)
    rows, results = [], {}
    for reduction in ("mean", "sum"):
        torch.manual_seed(0)
        model = create_model("einet", preset="cpu", depth_reduction=reduction, reprojection_reduction=reduction)
        model.train()
        per = [encoder_grad_norms(model, loader.batch_for(model, tuples[i], training=True), positives, negatives, k)
               for k, i in enumerate(picks)]
        mean = {k: float(np.mean([p[k] for p in per])) for k in per[0]}
        results[reduction] = mean
        rows.append([reduction, *[f"{mean[t]:.3g}" for t in TERMS], f"{mean['triplet_lidar_branch']:.3g}",
                     *[f"{mean[t + '_value']:.3g}" for t in TERMS]])
    print_table(f"EINet (cpu preset, initialisation) on {args.tuples} training tuples: |grad| into the camera "
                "encoder of each weighted term, and the terms' values",
                ["reduction", *[f"|grad| {t}" for t in TERMS], "|grad| triplet -> OT-L",
                 *[f"{t} value" for t in TERMS]], rows)
    print(f"written {save('loss_scale', {'tuples': args.tuples, 'results': results})}")
    return results


if __name__ == "__main__":
    main()
