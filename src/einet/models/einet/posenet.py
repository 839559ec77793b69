"""EINet's PoseNet (training only, paper §III-C): the relative pose between the query and a positive.

Three conv layers (after a 1x1 squeeze, as Monodepth2's pose decoder) over the concatenated deepest encoder
features of both frames (6 x 512 x 11 x 20 each for the paper preset), averaged over space and the six
cameras (SurroundDepth's joint pose) -> axis-angle and translation of the ego motion, scaled by 0.01 so the
initial prediction is near identity. The LiDAR motion follows through the extrinsics: T_L = L^-1 T_e L.
"""

from __future__ import annotations

import torch
from torch import nn

from ...geometry import float32_geometry


def axis_angle_to_matrix(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """(B, 3) axis-angle and (B, 3) translation -> (B, 4, 4), by Rodrigues' formula."""
    angle = rotation.norm(dim=-1, keepdim=True).clamp(min=1e-8)
    axis = rotation / angle
    x, y, z = axis.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(-1, 3, 3)
    s, c = torch.sin(angle)[..., None], torch.cos(angle)[..., None]
    eye = torch.eye(3, dtype=rotation.dtype, device=rotation.device).expand_as(k)
    rot = eye + s * k + (1 - c) * (k @ k)
    out = torch.eye(4, dtype=rotation.dtype, device=rotation.device).repeat(len(rotation), 1, 1)
    out[:, :3, :3] = rot
    out[:, :3, 3] = translation
    return out


class PoseNet(nn.Module):
    def __init__(self, channels: int = 512, width: int = 256):
        super().__init__()
        self.squeeze = nn.Sequential(nn.Conv2d(2 * channels, width, 1), nn.ReLU(inplace=True))
        self.convs = nn.Sequential(nn.Conv2d(width, width, 3, padding=1), nn.ReLU(inplace=True),
                                   nn.Conv2d(width, width, 3, padding=1), nn.ReLU(inplace=True),
                                   nn.Conv2d(width, 6, 1))

    def forward(self, query: torch.Tensor, positive: torch.Tensor, lidar_to_ego: torch.Tensor) -> torch.Tensor:
        """(B, V, C, h, w) features of both frames, (B, 4, 4) LiDAR extrinsics -> (B, 4, 4) positive -> query
        transform of LiDAR points."""
        b, v = query.shape[:2]
        x = torch.cat([query, positive], dim=2).flatten(0, 1)
        pose = 0.01 * self.convs(self.squeeze(x)).mean(dim=(2, 3)).reshape(b, v, 6).mean(1)
        with float32_geometry(pose):
            pose, lidar_to_ego = pose.float(), lidar_to_ego.float()
            ego = axis_angle_to_matrix(pose[:, :3], pose[:, 3:])
            return torch.linalg.inv(lidar_to_ego) @ ego @ lidar_to_ego
