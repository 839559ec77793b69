"""EINet's training objective on one tuple batch: 0.01 L_d + 1 L_t + 0.01 L_r (weights configurable), plus
EINet+'s optional triplet loss on each branch's own descriptor (`branch_loss_weights`) and its gate's own loss
(`gate_loss_weight`).

The batch holds the frames of T tuples in order [query, positives..., negatives...] per tuple (the paper's
"batch size 7" is one tuple of 1 + 2 + 4). Besides the model inputs it needs `sparse_depth` (B, 6, H, W; 0 =
no target) and `calib["lidar_to_ego"]` (B, 4, 4) for PoseNet's ego -> LiDAR motion.
"""

from __future__ import annotations

import torch

from ..losses import depth_loss, lazy_triplet_loss, lazy_triplet_per_tuple, reprojection_loss, split_tuples


def einet_loss(model, outputs: dict, batch: dict, positives: int, negatives: int,
               generator: torch.Generator | None = None) -> dict:
    cfg = model.cfg
    size = 1 + positives + negatives
    query, pos, neg = split_tuples(outputs["descriptor"], positives, negatives)
    losses = {"triplet": lazy_triplet_loss(query, pos, neg, cfg.margin, cfg.negative_reduction)}
    # EINet+'s per-branch losses (late_fusion.py): each named branch must place the tuple on its own too.
    for branch in cfg.branch_loss_weights:
        q, p, n = split_tuples(outputs["branches"][branch], positives, negatives)
        losses[f"triplet_{branch}"] = lazy_triplet_loss(q, p, n, cfg.margin, cfg.negative_reduction)
    if cfg.gate_loss_weight:
        losses["gate"] = gate_loss(outputs, positives, negatives, cfg)
    if cfg.depth_supervision:
        losses["depth"] = depth_loss(outputs["depth"], batch["sparse_depth"], cfg.depth_reduction)
    # PoseNet: the query against one randomly chosen positive of its tuple.
    tuples = query.shape[0]
    pick = 1 + torch.randint(positives, (tuples,), generator=generator)
    query_idx = torch.arange(tuples) * size
    pos_idx = query_idx + pick
    feats = outputs["encoder_features"]
    lidar_to_ego = batch["calib"]["lidar_to_ego"]
    motion = model.posenet(feats[query_idx], feats[pos_idx], lidar_to_ego[query_idx])
    ranges = batch["lidar_range"][:, 0]
    losses["reprojection"] = reprojection_loss(ranges[query_idx], ranges[pos_idx], motion,
                                               reduction=cfg.reprojection_reduction)
    weights = {**cfg.loss_weights, **{f"triplet_{b}": w for b, w in cfg.branch_loss_weights.items()},
               "gate": cfg.gate_loss_weight}
    losses["total"] = sum(weights[name] * value for name, value in losses.items())
    return losses


def gate_loss(outputs: dict, positives: int, negatives: int, cfg) -> torch.Tensor:
    """Cross-entropy between the gate's normalised weights of each query frame and a target that favours the
    branches placing the query's tuple: softmax over branches of -hinge / margin (hinges detached, so only
    the gate learns from it)."""
    size = 1 + positives + negatives
    hinges = []
    for branch in cfg.branches:
        q, p, n = split_tuples(outputs["branches"][branch], positives, negatives)
        hinges.append(lazy_triplet_per_tuple(q, p, n, cfg.margin, cfg.negative_reduction).detach())
    target = torch.softmax(-torch.stack(hinges, 1) / cfg.margin, dim=1)
    weights = outputs["gate"][::size]  # the query frames'
    log_p = torch.log(weights / weights.sum(1, keepdim=True))
    return -(target * log_p).sum(1).mean()
