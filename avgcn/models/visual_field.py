"""Visual-field filter (paper II.C.2): pedestrian i attends only to those inside its field of view.

The heading of i is its last observed velocity. j is kept when the angle between that heading and
x_j - x_i is at most half the field angle (the boundary is kept); i always keeps itself.
A near-stationary pedestrian (speed below ``STATIONARY_SPEED``) has no defined heading: it may be
looking anywhere, so it keeps everyone (a 360° field) rather than losing its neighbours.
"""
from __future__ import annotations

import math

import torch

from avgcn.config import DT, FIELD_ANGLE_DEG, STATIONARY_SPEED


def heading(obs: torch.Tensor) -> torch.Tensor:
    """(B, N, T, 2) observed positions -> (B, N, 2) last observed velocity in m/s."""
    return (obs[..., -1, :] - obs[..., -2, :]) / DT


def visual_field_mask(obs: torch.Tensor, mask: torch.Tensor, field_angle_deg: float = FIELD_ANGLE_DEG) -> torch.Tensor:
    """(B, N, N) float mask: [b, i, j] = 1 when i can see j (padded slots are 0)."""
    pos = obs[..., -1, :]  # (B, N, 2)
    vel = heading(obs)  # (B, N, 2)
    speed = torch.linalg.vector_norm(vel, dim=-1)  # (B, N)
    rel = pos[:, None, :, :] - pos[:, :, None, :]  # (B, N_i, N_j, 2): x_j - x_i
    dist = torch.linalg.vector_norm(rel, dim=-1)
    cos = (rel * vel[:, :, None, :]).sum(-1) / (dist * speed[..., None]).clamp_min(1e-12)
    inside = cos >= math.cos(math.radians(field_angle_deg) / 2) - 1e-6
    eye = torch.eye(obs.shape[1], dtype=torch.bool, device=obs.device)[None]
    keep = inside | eye | (speed < STATIONARY_SPEED)[..., None] | (dist < 1e-6)
    pair = mask[:, :, None] & mask[:, None, :]
    return (keep & pair).to(obs.dtype)


def apply_visual_field(attention: torch.Tensor, vis: torch.Tensor) -> torch.Tensor:
    """Mask attention rows (B, N, N) by the visual field and renormalise each row to sum to one."""
    a = attention * vis
    return a / a.sum(-1, keepdim=True).clamp_min(1e-12)


def uniform_rows(mask: torch.Tensor) -> torch.Tensor:
    """(B, N, N) plain adjacency: every pedestrian of the window, rows summing to one."""
    pair = (mask[:, :, None] & mask[:, None, :]).float()
    return pair / pair.sum(-1, keepdim=True).clamp_min(1.0)
