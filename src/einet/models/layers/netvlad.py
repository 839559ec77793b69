"""NetVLAD with an MLP and context gating (PointNetVLAD's "NetVLADLoupe", as OverlapTransformer, CVTNet and
LCPR use it; facts in shared/reference/baselines.md §0). Written from that description, not copied.

Soft assignment by a linear map (not tied to the centroids), separately learned centroids, intra- and global
L2 normalisation, a linear projection to `output_dim` and gating x * sigmoid(W x + b). Permutation-invariant
over the N local features, which is what makes the range-image models yaw-invariant.
"""

from __future__ import annotations

import math

import torch
from torch import nn


class NetVLADLoupe(nn.Module):
    def __init__(self, feature_size: int, cluster_size: int, output_dim: int, gating: bool = True,
                 add_batch_norm: bool = False):
        super().__init__()
        scale = 1 / math.sqrt(feature_size)
        self.cluster_weights = nn.Parameter(torch.randn(feature_size, cluster_size) * scale)
        self.centroids = nn.Parameter(torch.randn(1, feature_size, cluster_size) * scale)
        self.hidden = nn.Parameter(torch.randn(feature_size * cluster_size, output_dim) * scale)
        self.assign_bn = nn.BatchNorm1d(cluster_size) if add_batch_norm else None
        self.cluster_biases = None if add_batch_norm else nn.Parameter(torch.randn(cluster_size) * scale)
        self.gate = nn.Linear(output_dim, output_dim) if gating else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, N, D) local features -> (B, output_dim) global descriptor (not normalised)."""
        b, n, d = x.shape
        logits = x @ self.cluster_weights  # (B, N, K)
        if self.assign_bn is not None:
            logits = self.assign_bn(logits.reshape(b * n, -1)).reshape(b, n, -1)
        else:
            logits = logits + self.cluster_biases
        a = torch.softmax(logits, dim=-1)
        vlad = x.transpose(1, 2) @ a - a.sum(1, keepdim=True) * self.centroids  # (B, D, K)
        vlad = nn.functional.normalize(vlad, dim=1).reshape(b, -1)
        vlad = nn.functional.normalize(vlad, dim=1) @ self.hidden
        if self.gate is not None:
            vlad = vlad * torch.sigmoid(self.gate(vlad))
        return vlad
