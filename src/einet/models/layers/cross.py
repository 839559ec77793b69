"""CVTNet's cross transformer (BIT-MJY/CVTNet, `CVTNet.forward`), used by CVTNet and by EINet's fusion.

Both token sentences are L2-normalised and pass through one shared LayerNorm; stacked cross blocks run in
both directions, each with queries from one stream and keys/values from the *original* tokens of the other
(as CVTNet's two stages); the fused tokens of both streams are concatenated along the sequence and, on
channels, with the inputs: (B, Wa + Wb, 2d). No positional encoding, so column order does not matter.
"""

from __future__ import annotations

import torch
from torch import nn


class CrossBlock(nn.Module):
    """x + attention(x, other) -> norm -> + feed-forward (post-norm, as CVTNet)."""

    def __init__(self, d_model: int, heads: int, feedforward: int | None = None):
        super().__init__()
        self.attention = nn.MultiheadAttention(d_model, heads, batch_first=True)
        self.norm = nn.LayerNorm(d_model)
        ff = feedforward or 4 * d_model
        self.feedforward = nn.Sequential(nn.Linear(d_model, ff), nn.ReLU(inplace=True), nn.Linear(ff, d_model))

    def forward(self, query: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
        x = self.norm(query + self.attention(query, other, other, need_weights=False)[0])
        return x + self.feedforward(x)


class CrossTransformer(nn.Module):
    def __init__(self, d_model: int, heads: int, blocks: int, feedforward: int | None = None):
        super().__init__()
        self.norm = nn.LayerNorm(d_model)
        self.a_blocks = nn.ModuleList([CrossBlock(d_model, heads, feedforward) for _ in range(blocks)])
        self.b_blocks = nn.ModuleList([CrossBlock(d_model, heads, feedforward) for _ in range(blocks)])

    def forward(self, a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, Wa, d), (B, Wb, d) -> fused (B, Wa + Wb, 2d), and the normalised inputs a, b."""
        a = self.norm(nn.functional.normalize(a, dim=-1))
        b = self.norm(nn.functional.normalize(b, dim=-1))
        fa, fb = a, b
        for a_block, b_block in zip(self.a_blocks, self.b_blocks):
            fa, fb = a_block(fa, b), b_block(fb, a)
        fused = torch.cat([torch.cat([fa, fb], 1), torch.cat([a, b], 1)], dim=2)
        return fused, a, b
