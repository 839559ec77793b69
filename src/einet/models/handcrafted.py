"""Training-free descriptors, kept in the registry as sanity baselines (a floor for learned models).

- `scan_context_lidar`: a Scan-Context-like polar grid of maximum point heights (rings x sectors), made
  yaw-invariant by keeping the magnitudes of its first Fourier harmonics along the sectors (a yaw rotation
  is a circular shift of the sectors, which leaves those magnitudes unchanged);
- `colour_layout_camera`: the six images as coarse grids of mean colour, as chromaticity and (lightly
  weighted) brightness relative to the frame's mean, so exposure and colour cast cancel out but the hues
  of the facades stay; each view paired with the opposite one of the ring (sum and absolute difference),
  so a street driven the other way gives the same descriptor; signed square root, then L2;
- `handcrafted_fusion`: both, each L2-normalised, concatenated with a modality weight.
They have no parameters; `forward(batch)` follows the model interface of the registry.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ..spec import unnormalised
from .base import PlaceModel
from .layers.polar import SENSOR_HEIGHT, polar_cells
from .layers.views import pair_opposite_views
from .registry import register_model


def _l2(x: torch.Tensor) -> torch.Tensor:
    return nn.functional.normalize(x, dim=-1)


def relative_colour(cells: torch.Tensor, colour_dim: int, frame_dims: tuple[int, ...],
                    intensity_weight: float) -> torch.Tensor:
    """Mean colours of cells (3 along `colour_dim`) as chromaticity and `intensity_weight` x brightness, both
    relative to their mean over `frame_dims` (the whole frame): exposure cancels exactly and a colour cast to
    first order, while each cell keeps its own hue."""
    brightness = cells.sum(dim=colour_dim, keepdim=True).clamp(min=1e-3)
    chroma = cells / brightness
    chroma = chroma - chroma.mean(dim=frame_dims, keepdim=True)
    brightness = brightness / brightness.mean(dim=frame_dims, keepdim=True) - 1
    return torch.cat([chroma, intensity_weight * brightness], colour_dim)


class ScanContextLidar(PlaceModel):
    modality = "L"
    presets = ()
    required_inputs = ("points",)

    def __init__(self, rings: int = 20, sectors: int = 60, max_range: float = 60.0, harmonics: int = 6,
                 sensor_height: float = SENSOR_HEIGHT):
        super().__init__()
        self.rings, self.sectors, self.max_range, self.harmonics = rings, sectors, max_range, harmonics
        self.sensor_height = sensor_height

    def polar_grid(self, points: torch.Tensor) -> torch.Tensor:
        """(N, >=3) points in the LiDAR frame -> (rings, sectors) max height above the ground, 0 if empty."""
        cell, keep = polar_cells(points[:, 0], points[:, 1], self.rings, self.sectors, self.max_range)
        z = points[:, 2] + self.sensor_height
        grid = torch.zeros(self.rings * self.sectors, dtype=points.dtype, device=points.device)
        grid = grid.scatter_reduce(0, cell[keep], z[keep].clamp(min=0), "amax")
        return grid.view(self.rings, self.sectors)

    def forward(self, batch: dict) -> dict:
        out = []
        for pts in batch["points"]:
            grid = self.polar_grid(pts)
            spectrum = torch.fft.rfft(grid, dim=1).abs()[:, : self.harmonics] / self.sectors
            out.append(spectrum.flatten())
        return {"descriptor": _l2(torch.stack(out))}


class ColourLayoutCamera(PlaceModel):
    modality = "C"
    presets = ()
    required_inputs = ("images",)

    def __init__(self, grid: tuple[int, int] = (4, 8), intensity_weight: float = 0.1, direction_invariant: bool = True):
        super().__init__()
        self.grid, self.intensity_weight, self.direction_invariant = grid, intensity_weight, direction_invariant

    def forward(self, batch: dict) -> dict:
        rgb = unnormalised(batch["images"])  # (B, 6, 3, H, W) back to 0..1
        b, v = rgb.shape[:2]
        cells = nn.functional.adaptive_avg_pool2d(rgb.flatten(0, 1), self.grid).view(b, v, 3, -1).clamp(min=1e-3)
        # Chromaticity (the colour with its brightness divided out) carries the facades' hues whatever the
        # exposure and shading; a light touch of brightness keeps the skyline. Both relative to the frame's
        # mean over all six views, which cancels exposure exactly and a colour cast to first order but keeps
        # each view's own colours (dividing each image by its own mean would erase the hue of the facade
        # that fills it).
        features = relative_colour(cells, 2, (1, 3), self.intensity_weight)  # (B, V, 4, cells)
        if self.direction_invariant:
            features = pair_opposite_views(features)
        features = features.flatten(1)
        # Signed square root (power normalisation): no single large cell, a sky or a bright wall, dominates.
        return {"descriptor": _l2(features.sign() * features.abs().sqrt())}


class HandcraftedFusion(PlaceModel):
    modality = "L+C"
    presets = ()
    required_inputs = ("points", "images")

    def __init__(self, lidar_weight: float = 0.6, **lidar_kwargs):
        super().__init__()
        self.lidar, self.camera = ScanContextLidar(**lidar_kwargs), ColourLayoutCamera()
        self.lidar_weight = lidar_weight

    def forward(self, batch: dict) -> dict:
        w = self.lidar_weight
        lidar, camera = self.lidar(batch)["descriptor"], self.camera(batch)["descriptor"]
        return {"descriptor": _l2(torch.cat([math.sqrt(w) * lidar, math.sqrt(1 - w) * camera], dim=1))}


@register_model
def scan_context_lidar(**kw) -> ScanContextLidar:
    return ScanContextLidar(**kw)


@register_model
def colour_layout_camera(**kw) -> ColourLayoutCamera:
    return ColourLayoutCamera(**kw)


@register_model
def handcrafted_fusion(**kw) -> HandcraftedFusion:
    return HandcraftedFusion(**kw)
