"""Two probes of EINet on the learning study's data (`einet study camera-depth`, `einet study loss-scale`).

camera_depth: for trained EINet runs (their last checkpoint), on validation queries, the median absolute
relative error of the predicted depth at the LiDAR's points, and the spread of each branch's OT tokens over
the frames (the standard deviation across frames, averaged over token positions and channels, after the L2
normalisation the fusion applies): near-constant camera tokens carry no place.

loss_scale: the gradient each EINet loss term sends into the camera encoder (the CPU preset at its
initialisation, a few training tuples), with L_d and L_r reduced as means (the code's default) or as sums over
points (as the paper prints them), at the paper's weights (0.01 L_d + L_t + 0.01 L_r): a term orders of
magnitude below the triplet's barely trains the encoder; one far above it drowns the triplet.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ...benchmark import load_manifest, load_set, training_tuples
from ...models import create_model
from ...runs import Run
from ...spec import ImageSize
from ..workspace import Workspace

TERMS = ("depth", "triplet", "reprojection")


def token_spread(tokens: torch.Tensor) -> float:
    """(frames, W, d) -> the mean over positions and channels of the std across frames (unit-norm tokens)."""
    return float(torch.nn.functional.normalize(tokens, dim=-1).std(0).mean())


def camera_depth(ws: Workspace, runs: list[Path], frames: int = 32) -> list[dict]:
    """One row per trained EINet run (see the module's docstring)."""
    val = load_set(ws.split, ws.location, "val").tokens
    tokens = [val[i] for i in np.random.default_rng(0).choice(len(val), min(frames, len(val)), replace=False)]
    results = []
    for path in runs:
        run = Run(path)
        model, _ = run.load_model()
        model.eval()
        size = ImageSize(model.cfg.image_width, model.cfg.image_height)
        batch = ws.data(size).frames().batch_for(model, tokens, training=True)
        with torch.no_grad():  # the model's own LiDAR path (its colour options included) and OT modules
            out = model(batch)
            camera_tokens, lidar_tokens = model.branch_tokens(out["pseudo_range"], model.lidar_input(batch))
        target = batch["sparse_depth"]
        hit = target > 0
        results.append({"run": str(path), "warmup_steps": run.info()["train"].get("warmup_steps", 0),
                        "depth_abs_rel": float(((out["depth"] - target).abs() / target)[hit].median()),
                        "camera_token_spread": token_spread(camera_tokens),
                        "lidar_token_spread": token_spread(lidar_tokens)})
    return results


def _grad_norm(loss: torch.Tensor, params: list) -> float:
    grads = torch.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
    return float(torch.sqrt(sum((g ** 2).sum() for g in grads if g is not None)))


def encoder_grad_norms(model, batch: dict, positives: int, negatives: int, seed: int) -> dict[str, float]:
    """|d(weight * term) / d(camera encoder)| per term, the triplet's into the LiDAR branch, the terms' values."""
    weights = model.cfg.loss_weights
    params = [p for p in model.camera.parameters() if p.requires_grad]
    losses = model.training_loss(model(batch), batch, positives, negatives, torch.Generator().manual_seed(seed))
    norms = {term: _grad_norm(weights[term] * losses[term], params) for term in TERMS}
    lidar = [p for p in model.ot_lidar.parameters() if p.requires_grad]  # for scale: the LiDAR branch's share
    norms["triplet_lidar_branch"] = _grad_norm(losses["triplet"], lidar)
    norms.update({f"{term}_value": losses[term].item() for term in TERMS})
    return norms


def loss_scale(ws: Workspace, tuples: int = 8) -> dict[str, dict]:
    """reduction ("mean", "sum") -> the mean over `tuples` training tuples of `encoder_grad_norms`."""
    split_cfg = load_manifest(ws.split)["config"]
    all_tuples = training_tuples(ws.split)
    picks = np.random.default_rng(0).choice(len(all_tuples), tuples, replace=False)
    source, results = ws.data().frames(), {}
    for reduction in ("mean", "sum"):
        torch.manual_seed(0)
        model = create_model("einet", preset="cpu", depth_reduction=reduction, reprojection_reduction=reduction)
        model.train()
        per = [encoder_grad_norms(model, source.batch_for(model, all_tuples[i], training=True),
                                  split_cfg["n_positives"], split_cfg["n_negatives"], k) for k, i in enumerate(picks)]
        results[reduction] = {k: float(np.mean([p[k] for p in per])) for k in per[0]}
    return results
