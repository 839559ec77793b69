"""Parameter count and output shape of each top-level module of a model, from one forward pass."""

from __future__ import annotations

import torch
from torch import nn


def example_batch(model: nn.Module, frames: int = 1) -> dict:
    """Random inputs of the shapes a model asks for (camera poses: the nuScenes ring)."""
    spec = getattr(model, "input_spec", None)
    w, h = (spec.image.width, spec.image.height) if spec and spec.image else (160, 96)  # image-free: any
    g = torch.Generator().manual_seed(0)
    k = torch.tensor([[w / 2, 0, w / 2], [0, w / 2, h / 2], [0, 0, 1.0]]).repeat(frames, 6, 1, 1)
    yaw = torch.deg2rad(torch.tensor([0, -55, -110, 180, 110, 55.0]))
    cam = torch.eye(4).repeat(frames, 6, 1, 1)
    cam[..., 0, 0], cam[..., 1, 0], cam[..., 0, 2], cam[..., 1, 2] = yaw.cos(), -yaw.sin(), yaw.sin(), yaw.cos()
    cam[..., 1, 1], cam[..., 2, 1], cam[..., 2, 2] = 0, -1, 0
    lidar_range = torch.rand(frames, 5, 32, 1056, generator=g)
    lidar_range[:, 0] = lidar_range[:, 0] * 40 + 2
    range_bev = torch.rand(frames, 10, 32, 1056, generator=g) * 20
    sparse = torch.rand(frames, 6, h, w, generator=g) * 30
    sparse[torch.rand(frames, 6, h, w, generator=g) > 0.05] = 0
    lidar_to_ego = torch.eye(4).repeat(frames, 1, 1)
    lidar_to_ego[:, :3, 3] = torch.tensor([0.94, 0, 1.84])
    return {"images": torch.randn(frames, 6, 3, h, w, generator=g), "lidar_range": lidar_range,
            "range_bev": range_bev, "occupancy": (torch.rand(frames, 72, 72, 48, generator=g) > 0.97).to(torch.uint8),
            "sparse_depth": sparse, "points": [torch.randn(30000, 4, generator=g) * 20 for _ in range(frames)],
            "calib": {"intrinsics": k, "cam_to_lidar": cam, "lidar_to_ego": lidar_to_ego}}


def _shape(x) -> str:
    if isinstance(x, torch.Tensor):
        return "x".join(map(str, x.shape))
    if isinstance(x, dict):
        return ", ".join(f"{k}: {_shape(v)}" for k, v in x.items() if isinstance(v, torch.Tensor))
    if isinstance(x, (list, tuple)) and x and isinstance(x[0], torch.Tensor):
        return _shape(x[0]) + f" (x{len(x)})"
    return type(x).__name__


def summarize(model: nn.Module) -> list[tuple[str, int, str]]:
    """(module name, parameters, output shape of its last call) per child, plus the whole model."""
    shapes: dict[str, str] = {}
    hooks = [child.register_forward_hook(lambda m, i, o, name=name: shapes.__setitem__(name, _shape(o)))
             for name, child in model.named_children()]
    model.eval()
    with torch.no_grad():
        out = model(example_batch(model))
    for h in hooks:
        h.remove()
    rows = [(name, sum(p.numel() for p in child.parameters()), shapes.get(name, "(training only)"))
            for name, child in model.named_children()]
    rows.append(("total", sum(p.numel() for p in model.parameters()), _shape(out["descriptor"])))
    return rows
