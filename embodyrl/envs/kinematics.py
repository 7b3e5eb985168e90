"""Quaternion helpers on batched torch tensors (MuJoCo's w-x-y-z convention)."""

from __future__ import annotations

import torch


def rotate_inverse(quat: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """Express world-frame ``vec`` [..., 3] in the body frame of ``quat`` [..., 4]."""
    w, xyz = quat[..., :1], quat[..., 1:]
    t = 2.0 * torch.linalg.cross(xyz, vec, dim=-1)
    return vec - w * t + torch.linalg.cross(xyz, t, dim=-1)


def from_roll_pitch_yaw(rpy: torch.Tensor) -> torch.Tensor:
    """Quaternion [..., 4] of intrinsic z-y-x (yaw, pitch, roll) angles [..., 3]."""
    half = 0.5 * rpy
    cr, cp, cy = torch.cos(half).unbind(-1)
    sr, sp, sy = torch.sin(half).unbind(-1)
    return torch.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        dim=-1,
    )


def yaw_of(quat: torch.Tensor) -> torch.Tensor:
    """Heading (yaw about world z) [...] of quaternions [..., 4]."""
    w, x, y, z = quat.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """``angle`` wrapped into [-pi, pi)."""
    return torch.remainder(angle + torch.pi, 2.0 * torch.pi) - torch.pi
