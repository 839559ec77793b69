"""EINet+'s optional polar height branch (our addition, not the paper's; docs/learning.md measures it).

Trained on a few hundred places, the OT module over the range image stays far below the training-free
Scan-Context-like descriptor on the same scans. This branch reads the scan as Scan Context and BEVPlace do,
from above: the range image's points are binned into a polar grid (rings of horizontal distance x sectors
of azimuth) holding the highest point above the ground and how full each cell is. A yaw rotation of the
vehicle is a circular shift of the sectors, so the features are made yaw-invariant by the magnitudes of
their first Fourier harmonics along the sectors:
- the spectrum of the grid's own channels named by `fixed_channels` (no parameters): "height" alone is
  the training-free scan context's descriptor, so the branch starts where that descriptor is; "fill" beside it
  (the first setting measured) scores below it, as docs/learning.md shows;
- the spectrum of learned features: two 3 x 3 convolutions, circular along the sectors;
the learned part (which reads both channels) projected to `out_dim`; each part L2-normalised, the two
concatenated (len(fixed_channels) x rings x harmonics + out_dim values; half of the branch's weight on the
fixed part), L2-normalised.
"""

from __future__ import annotations

import torch
from torch import nn

from ...geometry import RangeImageSpec, range_image_to_points
from ..layers.polar import SENSOR_HEIGHT, polar_cells


def polar_grid(ranges: torch.Tensor, spec: RangeImageSpec, rings: int, sectors: int,
               max_range: float) -> torch.Tensor:
    """(B, H, W) range images (-1 or 0 where empty) -> (B, 2, rings, sectors): the highest point above the
    ground in metres (0 where empty) and the share of the range image's pixels that fell in the cell
    (x the cells' count, so a uniform scan gives 1)."""
    b = ranges.shape[0]
    points, valid = range_image_to_points(ranges.clamp(min=0), spec)  # (B, H*W, 3) in the LiDAR frame
    x, y, z = points.unbind(-1)
    cell, keep = polar_cells(x, y, rings, sectors, max_range)
    cell = cell + torch.arange(b, device=ranges.device)[:, None] * (rings * sectors)  # frame b's cells after b-1's
    keep = keep & valid
    cell, height = cell[keep], (z[keep] + SENSOR_HEIGHT).clamp(min=0)
    top = torch.zeros(b * rings * sectors, dtype=ranges.dtype, device=ranges.device)
    top = top.scatter_reduce(0, cell, height, "amax")
    count = torch.zeros_like(top).index_add_(0, cell, torch.ones_like(height))
    count = count * (rings * sectors) / (spec.height * spec.width)
    return torch.stack([top.view(b, rings, sectors), count.view(b, rings, sectors)], 1)


def sector_spectrum(features: torch.Tensor, harmonics: int) -> torch.Tensor:
    """(B, C, rings, sectors) -> (B, C * rings * harmonics): magnitudes of the first harmonics along the
    sectors, unchanged by a circular shift of the sectors (a yaw rotation)."""
    spectrum = torch.fft.rfft(features, dim=-1).abs()[..., :harmonics] / features.shape[-1]
    return spectrum.flatten(1)


class CircularConv(nn.Module):
    """3 x 3 convolution, zero-padded across rings, wrapped around across sectors (azimuth is a circle)."""

    def __init__(self, c_in: int, c_out: int):
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, 3)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = nn.functional.pad(x, (1, 1, 0, 0), mode="circular")
        return self.conv(nn.functional.pad(x, (0, 0, 1, 1)))


GRID_CHANNELS = ("height", "fill")  # polar_grid's channels, in its order


class PolarHeightBranch(nn.Module):
    def __init__(self, spec: RangeImageSpec, grid: tuple[int, int], harmonics: int, channels: int, out_dim: int,
                 max_range: float = 60.0, fixed_channels: tuple[str, ...] = GRID_CHANNELS):
        super().__init__()
        self.spec, self.grid, self.harmonics, self.max_range = spec, grid, harmonics, max_range
        self.fixed = [GRID_CHANNELS.index(name) for name in fixed_channels]
        rings = grid[0]
        self.features = nn.Sequential(CircularConv(2, channels), nn.ReLU(inplace=True),
                                      CircularConv(channels, channels), nn.ReLU(inplace=True))
        self.learned = nn.Linear(channels * rings * harmonics, out_dim, bias=False)
        self.dim = len(self.fixed) * rings * harmonics + out_dim

    def forward(self, ranges: torch.Tensor) -> torch.Tensor:
        """(B, H, W) range images -> (B, self.dim) unit-norm descriptor."""
        with torch.no_grad():  # the grid is an input, not a result to differentiate
            grid = polar_grid(ranges, self.spec, *self.grid, self.max_range)
            grid = torch.stack([grid[:, 0] / 10.0, torch.log1p(grid[:, 1])], 1)  # metres/10, log of fill
        fixed = nn.functional.normalize(sector_spectrum(grid[:, self.fixed], self.harmonics), dim=-1)
        learned = nn.functional.normalize(self.learned(sector_spectrum(self.features(grid), self.harmonics)), dim=-1)
        return nn.functional.normalize(torch.cat([fixed, learned], 1), dim=-1)
