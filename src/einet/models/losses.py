"""Place-recognition losses (paper §III-C).

- depth: L1 between LiDAR depths and the predicted depth at their pixels (valid pixels only), the mean over
  them or, as the paper prints it, their sum (per frame, averaged over the batch);
- lazy triplet: squared Euclidean distances, the hardest (farthest) positive, a hinge per negative, summed
  over negatives as OverlapTransformer's code (or their max); the printed formula lacks the hinge;
- reprojection: L1 between the query's range image and the positive's points moved by the predicted pose
  and projected again, over pixels valid in both: their mean, or their sum per pair averaged over pairs.
The baselines' own objectives (from their original code; docs/baselines.md):
- triplet margin (LCPR, NetVLAD): plain L2 distances, the feature-closest positive, a hinge per negative,
  averaged over negatives (LCPR, margin 0.5; NetVLAD's margin sqrt(0.1));
- pairwise margin (AdaFusion): [alpha + y (|x1 - x2|_1 - m)]_+ with y = +1 for positive pairs, -1 for
  negative pairs, m = 25, alpha = 1, L1 distances on the unnormalised descriptor.
Every batch of tuples is laid out [query, positives..., negatives...] per tuple.
"""

from __future__ import annotations

import torch

from ..geometry import (
    LIDAR_RANGE_SPEC,
    RangeImageSpec,
    float32_geometry,
    range_image,
    range_image_to_points,
    transform_points,
)


def _reduce(errors: torch.Tensor, valid: torch.Tensor, reduction: str) -> torch.Tensor:
    """Masked L1 errors (B, ...) -> their mean over valid entries, or ("sum") their sum per sample, averaged."""
    if not valid.any():
        return errors.sum() * 0.0
    if reduction == "sum":
        return torch.where(valid, errors, torch.zeros_like(errors)).sum() / errors.shape[0]
    return errors[valid].mean()


def depth_loss(predicted: torch.Tensor, target: torch.Tensor, reduction: str = "mean") -> torch.Tensor:
    """predicted and target (B, V, H, W); target 0 means no LiDAR point there."""
    return _reduce((predicted - target).abs(), target > 0, reduction)


def split_tuples(descriptor: torch.Tensor, positives: int, negatives: int):
    """(T * (1 + P + N), D) -> query (T, D), positives (T, P, D), negatives (T, N, D)."""
    d = descriptor.reshape(-1, 1 + positives + negatives, descriptor.shape[-1])
    return d[:, 0], d[:, 1:1 + positives], d[:, 1 + positives:]


def lazy_triplet_loss(query: torch.Tensor, positives: torch.Tensor, negatives: torch.Tensor, margin: float = 0.5,
                      reduction: str = "sum") -> torch.Tensor:
    """query (T, D), positives (T, P, D), negatives (T, N, D) -> mean over tuples of
    reduce_n [margin + max_p |q - p|^2 - |q - n|^2]_+ ."""
    return lazy_triplet_per_tuple(query, positives, negatives, margin, reduction).mean()


def lazy_triplet_per_tuple(query: torch.Tensor, positives: torch.Tensor, negatives: torch.Tensor,
                           margin: float = 0.5, reduction: str = "sum") -> torch.Tensor:
    """The lazy triplet hinge of each tuple, (T,)."""
    d_pos = ((positives - query[:, None]) ** 2).sum(-1).max(dim=1).values  # hardest positive
    d_neg = ((negatives - query[:, None]) ** 2).sum(-1)
    hinge = (margin + d_pos[:, None] - d_neg).clamp(min=0)
    return hinge.sum(1) if reduction == "sum" else hinge.max(1).values


def reprojection_loss(query_range: torch.Tensor, positive_range: torch.Tensor, positive_to_query: torch.Tensor,
                      spec: RangeImageSpec = LIDAR_RANGE_SPEC, reduction: str = "mean") -> torch.Tensor:
    """(B, H, W) range images of the query and the positive, (B, 4, 4) predicted positive -> query transform."""
    with float32_geometry(positive_range):
        points, valid = range_image_to_points(positive_range.float(), spec)
        # The ranges are differentiable in the pose (the pixel a point lands in is not): what trains PoseNet.
        moved = range_image(transform_points(positive_to_query.float(), points), spec, valid=valid)[:, 0]
    return _reduce((moved - query_range).abs(), (moved > 0) & (query_range > 0), reduction)


def triplet_margin_loss(query: torch.Tensor, positives: torch.Tensor, negatives: torch.Tensor,
                        margin: float = 0.5) -> torch.Tensor:
    """Mean over tuples and negatives of [margin + |q - p*| - |q - n|]_+, p* the feature-closest positive."""
    d_pos = (positives - query[:, None]).norm(dim=-1).min(dim=1).values
    d_neg = (negatives - query[:, None]).norm(dim=-1)
    return (margin + d_pos[:, None] - d_neg).clamp(min=0).mean()


def pairwise_margin_loss(query: torch.Tensor, positives: torch.Tensor, negatives: torch.Tensor,
                         margin: float = 25.0, alpha: float = 1.0) -> torch.Tensor:
    """Mean over all (query, positive) and (query, negative) pairs of [alpha + y (|x1 - x2|_1 - margin)]_+."""
    d_pos = (positives - query[:, None]).abs().sum(-1)
    d_neg = (negatives - query[:, None]).abs().sum(-1)
    return torch.cat([(alpha + d_pos - margin).clamp(min=0), (alpha - d_neg + margin).clamp(min=0)], 1).mean()
