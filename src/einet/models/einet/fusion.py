"""EINet's cross-modal transformer (paper §III-A, structure after CVTNet, baselines.md §2.3).

Both token sentences (camera from the pseudo range image, LiDAR from the rendered range image) are L2
normalised and share one LayerNorm; two stacked cross blocks run in both directions, each time with queries
from one modality and keys/values from the *original* tokens of the other (as CVTNet); the fused tokens are
concatenated with the inputs on channels, normalised, and aggregated by NetVLAD + gated MLP into the
descriptor, L2-normalised.
"""

from __future__ import annotations

import torch
from torch import nn

from ..layers.netvlad import NetVLADLoupe


class CrossBlock(nn.Module):
    def __init__(self, d_model: int, heads: int):
        super().__init__()
        self.attention = nn.MultiheadAttention(d_model, heads, batch_first=True)
        self.norm = nn.LayerNorm(d_model)
        self.feedforward = nn.Sequential(nn.Linear(d_model, 4 * d_model), nn.ReLU(inplace=True),
                                         nn.Linear(4 * d_model, d_model))

    def forward(self, query: torch.Tensor, other: torch.Tensor) -> torch.Tensor:
        x = self.norm(query + self.attention(query, other, other, need_weights=False)[0])
        return x + self.feedforward(x)


class CrossModalTransformer(nn.Module):
    def __init__(self, d_model: int, heads: int, blocks: int, clusters: int, out_dim: int):
        super().__init__()
        self.norm = nn.LayerNorm(d_model)
        self.camera_blocks = nn.ModuleList([CrossBlock(d_model, heads) for _ in range(blocks)])
        self.lidar_blocks = nn.ModuleList([CrossBlock(d_model, heads) for _ in range(blocks)])
        self.vlad = NetVLADLoupe(2 * d_model, clusters, out_dim, gating=True)

    def forward(self, camera: torch.Tensor, lidar: torch.Tensor) -> torch.Tensor:
        """(B, Wc, d), (B, Wl, d) -> (B, out_dim) unit-norm descriptor."""
        camera = self.norm(nn.functional.normalize(camera, dim=-1))
        lidar = self.norm(nn.functional.normalize(lidar, dim=-1))
        fc, fl = camera, lidar
        for cam_block, lidar_block in zip(self.camera_blocks, self.lidar_blocks):
            fc, fl = cam_block(fc, lidar), lidar_block(fl, camera)
        fused = torch.cat([torch.cat([fc, fl], 1), torch.cat([camera, lidar], 1)], dim=2)  # (B, Wc+Wl, 2d)
        return nn.functional.normalize(self.vlad(nn.functional.normalize(fused, dim=-1)), dim=-1)
