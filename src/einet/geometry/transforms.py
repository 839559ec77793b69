"""Quaternions (w, x, y, z, as nuScenes tables) and 4x4 rigid transforms, NumPy or torch.

Written once against the Array API (array_api_compat), so the same code serves NumPy arrays in the
reader and the synthetic world and torch tensors inside models. Leading batch dimensions broadcast.
"""

from __future__ import annotations

from array_api_compat import array_namespace
from array_api_compat import device as _device


def quat_to_matrix(q):
    """(..., 4) unit quaternions w, x, y, z -> (..., 3, 3) rotation matrices.

    The quaternion is normalised first, so nearly-unit values from JSON tables are fine.
    """
    xp = array_namespace(q)
    q = q / xp.linalg.vector_norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]
    m = xp.stack(rows, axis=-1)
    return xp.reshape(m, (*m.shape[:-1], 3, 3))


def matrix_to_quat(m):
    """(..., 3, 3) rotation matrices -> (..., 4) quaternions w, x, y, z with w >= 0.

    Uses the four-candidate method (largest diagonal term) so it is stable for any rotation.
    """
    xp = array_namespace(m)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # Four squared magnitudes 4w², 4x², 4y², 4z²; pick the largest to divide by.
    cands = xp.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22,
                      1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=-1)
    best = xp.argmax(cands, axis=-1)
    s = xp.sqrt(xp.clip(xp.max(cands, axis=-1), 1e-12, None)) * 2  # = 4 * largest component
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s21, s02, s10 = m[..., 2, 1] + m[..., 1, 2], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 0] + m[..., 0, 1]
    by_best = [
        xp.stack([s / 4, d21 / s, d02 / s, d10 / s], axis=-1),
        xp.stack([d21 / s, s / 4, s10 / s, s02 / s], axis=-1),
        xp.stack([d02 / s, s10 / s, s / 4, s21 / s], axis=-1),
        xp.stack([d10 / s, s02 / s, s21 / s, s / 4], axis=-1),
    ]
    q = by_best[0]
    for k in (1, 2, 3):
        q = xp.where((best == k)[..., None], by_best[k], q)
    sign = xp.where(q[..., :1] < 0, -1.0, 1.0)
    return q * xp.astype(sign, q.dtype)


def make_transform(rotation, translation):
    """Rotation (..., 3, 3) or quaternion (..., 4) and translation (..., 3) -> (..., 4, 4) transform."""
    xp = array_namespace(rotation, translation)
    if rotation.shape[-1] == 4:
        rotation = quat_to_matrix(rotation)
    batch = rotation.shape[:-2]
    top = xp.concat([rotation, translation[..., :, None]], axis=-1)
    bottom = xp.zeros((*batch, 1, 4), dtype=rotation.dtype, device=_device(rotation))
    bottom[..., 0, 3] = 1
    return xp.concat([top, bottom], axis=-2)


def compose(*transforms):
    """compose(A, B, C) = A @ B @ C: apply C first. Reads left to right as frame changes a<-b<-c."""
    result = transforms[0]
    for t in transforms[1:]:
        result = result @ t
    return result


def invert_transform(t):
    """Inverse of (..., 4, 4) rigid transforms, using R^T instead of a general inverse."""
    xp = array_namespace(t)
    rot_t = xp.matrix_transpose(t[..., :3, :3])
    trans = -(rot_t @ t[..., :3, 3:])
    return make_transform(rot_t, trans[..., 0])


def transform_points(t, points):
    """Apply (..., 4, 4) transforms to (..., N, 3) points (extra columns after xyz are kept)."""
    xp = array_namespace(t, points)
    xyz = points[..., :3] @ xp.matrix_transpose(t[..., :3, :3]) + t[..., None, :3, 3]
    if points.shape[-1] == 3:
        return xyz
    return xp.concat([xyz, points[..., 3:]], axis=-1)


def float32_geometry(tensor):
    """A context in which torch's autocast is off on `tensor`'s device: geometry (projections, poses) stays in
    float32 under bfloat16 training, where a bf16 matrix product would move points by centimetres per metre."""
    import torch

    return torch.autocast(tensor.device.type, enabled=False)
