"""Per-view features of a ring of surround cameras made invariant to driving the street the other way."""

from __future__ import annotations

import torch


def pair_opposite_views(features: torch.Tensor) -> torch.Tensor:
    """(B, V, ...) per-view features of a ring of V cameras -> (B, V, ...) invariant to a half turn.

    Driving a street the other way, the rear camera sees what the front camera saw before (and the
    rear-left what the front-right saw, ...): a shift by half the ring. The sum and the absolute
    difference of each view and its opposite do not change under that shift, and keep how the two differ.
    """
    views = features.shape[1]
    if views % 2:
        raise ValueError(f"{views} views; pairing opposite views needs an even ring")
    half = views // 2
    opposite = features.roll(half, dims=1)
    return torch.cat([(features + opposite)[:, :half], (features - opposite).abs()[:, :half]], 1)
