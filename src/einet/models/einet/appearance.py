"""EINet+'s learned appearance path (our addition, not the paper's; docs/baselines.md says why).

By the paper's design appearance reaches EINet's descriptor only through the colours rendered onto the LiDAR
points, and trained runs barely use them, while a training-free colour layout of the six images adds ten
points of AR@1 to a LiDAR descriptor on the same data. This path gives the camera encoder's own features a
way into the descriptor that keeps the layout the training-free one uses: one encoder scale (layer1 by
default: low-level, close to colour) is average-pooled to a grid of cells per view, centred on the frame's
mean over all views and cells (exposure and colour cast cancel to first order, as in the colour layout),
each view paired with the opposite one (a street driven the other way gives the same features), then a
linear projection to the descriptor size, L2-normalised.
"""

from __future__ import annotations

import torch
from torch import nn

from ..layers.views import pair_opposite_views


class AppearancePath(nn.Module):
    def __init__(self, channels: int, views: int, grid: tuple[int, int], out_dim: int):
        super().__init__()
        self.views, self.grid = views, grid
        self.project = nn.Linear(views * channels * grid[0] * grid[1], out_dim, bias=False)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """(B*V, C, h, w) encoder features of B frames -> (B, out_dim) unit-norm appearance descriptor."""
        cells = nn.functional.adaptive_avg_pool2d(features, self.grid)
        cells = cells.reshape(-1, self.views, cells.shape[1], self.grid[0] * self.grid[1])  # (B, V, C, cells)
        cells = cells - cells.mean(dim=(1, 3), keepdim=True)
        return nn.functional.normalize(self.project(pair_opposite_views(cells).flatten(1)), dim=-1)


def sum_of_two(dim: int) -> nn.Linear:
    """The projection of cat(range descriptor, appearance descriptor) back to `dim`, initialised to their sum
    (each the same weight, as a training-free fusion of two unit descriptors); training moves the balance."""
    combine = nn.Linear(2 * dim, dim, bias=False)
    with torch.no_grad():
        combine.weight.copy_(torch.cat([torch.eye(dim), torch.eye(dim)], dim=1))
    return combine
