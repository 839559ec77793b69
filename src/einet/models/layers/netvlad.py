"""NetVLAD, in the two forms the baselines use (facts from PointNetVLAD's NetVLADLoupe and
Nanne/pytorch-NetVlad). Written from those descriptions, not copied.

- `NetVLAD` (Arandjelović et al., as Nanne's pytorch-NetVlad): L2-normalised local descriptors, soft
  assignment by a 1x1 linear map (no bias, "v1"), residuals to learned centroids, intra- and global L2
  normalisation -> K*D-d; `init_from_features` sets centroids and assignment from k-means (faiss), as the
  original's cluster mode.
- `NetVLADLoupe` (PointNetVLAD's, as OverlapTransformer, CVTNet and LCPR use it): assignment by a linear map
  plus a bias or BatchNorm, separately learned centroids, the same normalised residuals, then a linear
  projection to `output_dim` and context gating x * sigmoid(W x + b).
Both are permutation-invariant over the N local features, which is what makes the range-image models
yaw-invariant.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn


def vlad(x: torch.Tensor, assignment: torch.Tensor, centroids: torch.Tensor) -> torch.Tensor:
    """(B, N, D) features, (B, N, K) soft assignment, (D, K) centroids -> (B, D*K) intra- and L2-normalised
    sum over n of a_nk (x_n - c_k)."""
    residuals = x.transpose(1, 2) @ assignment - assignment.sum(1, keepdim=True) * centroids  # (B, D, K)
    return nn.functional.normalize(nn.functional.normalize(residuals, dim=1).flatten(1), dim=1)


class NetVLAD(nn.Module):
    def __init__(self, dim: int, clusters: int = 64):
        super().__init__()
        self.assign = nn.Linear(dim, clusters, bias=False)
        self.centroids = nn.Parameter(torch.rand(dim, clusters))

    @property
    def output_dim(self) -> int:
        return self.centroids.numel()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, N, D) local descriptors -> (B, D*K) unit-norm."""
        x = nn.functional.normalize(x, dim=-1)
        return vlad(x, torch.softmax(self.assign(x), dim=-1), self.centroids)

    @torch.no_grad()
    def init_from_features(self, features: np.ndarray, seed: int = 0, iterations: int = 100) -> None:
        """k-means on (M, D) local descriptors (L2-normalised here), then the original's v1 initialisation:
        centroids = the clusters, assignment weights = alpha * normalised clusters with
        alpha = -log(0.01) / mean(top-1 minus top-2 dot product), so a descriptor's nearest cluster gets
        about 100 times the weight of the next one."""
        import faiss

        x = np.ascontiguousarray(features, dtype=np.float32)
        x /= np.linalg.norm(x, axis=1, keepdims=True).clip(min=1e-12)
        k = self.centroids.shape[1]
        if len(x) < k:
            raise ValueError(f"NetVLAD k-means needs at least {k} descriptors, got {len(x)}")
        kmeans = faiss.Kmeans(x.shape[1], k, niter=iterations, seed=seed, verbose=False)
        kmeans.train(x)
        centres = kmeans.centroids
        unit = centres / np.linalg.norm(centres, axis=1, keepdims=True).clip(min=1e-12)
        top2 = np.sort(x @ unit.T, axis=1)[:, -2:]
        alpha = -math.log(0.01) / max(float(np.mean(top2[:, 1] - top2[:, 0])), 1e-6)
        self.assign.weight.copy_(torch.from_numpy(alpha * unit))
        self.centroids.copy_(torch.from_numpy(centres.T.copy()))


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
        out = vlad(x, torch.softmax(logits, dim=-1), self.centroids[0]) @ self.hidden
        if self.gate is not None:
            out = out * torch.sigmoid(self.gate(out))
        return out
