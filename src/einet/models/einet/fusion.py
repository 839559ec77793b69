"""EINet's cross-modal transformer (paper §III-A): CVTNet's cross transformer over the camera tokens (from
the pseudo range image) and the LiDAR tokens (from the rendered range image), then NetVLAD + gated MLP over
the fused tokens -> the descriptor, L2-normalised."""

from __future__ import annotations

import torch
from torch import nn

from ..layers.cross import CrossTransformer
from ..layers.netvlad import NetVLADLoupe


class CrossModalTransformer(nn.Module):
    def __init__(self, d_model: int, heads: int, blocks: int, clusters: int, out_dim: int):
        super().__init__()
        self.cross = CrossTransformer(d_model, heads, blocks)
        self.vlad = NetVLADLoupe(2 * d_model, clusters, out_dim, gating=True)

    def forward(self, camera: torch.Tensor, lidar: torch.Tensor) -> torch.Tensor:
        """(B, Wc, d), (B, Wl, d) -> (B, out_dim) unit-norm descriptor."""
        fused, _, _ = self.cross(camera, lidar)
        return nn.functional.normalize(self.vlad(nn.functional.normalize(fused, dim=-1)), dim=-1)
