"""Canonical frame: one rotation per window that lays its main axis of motion along +x.

The predictor's features (displacements, relative positions) are translation-invariant but not
rotation-invariant, so a scene whose people walk along another axis than those of the training
scenes (hotel walks up and down, the others mostly left and right) is out of distribution. In
the canonical frame every window is first rotated so that the principal axis of its pedestrians'
last observed displacements lies along x, the sign chosen so that most of the motion goes +x;
the prediction is rotated back. The principal axis (not the mean velocity) keeps two crowds
walking in opposite directions along the same axis. The rotation uses observed frames only; a
window whose pedestrians all stand still keeps the world frame.
"""
from __future__ import annotations

import torch

from avgcn.config import FRAME_RULES, FRAMES  # noqa: F401


def canonical_rotation(obs_rel: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B, N, T, 2) observed displacements, (B, N) mask -> (B, 2, 2) rotation world -> canonical."""
    v = obs_rel[..., -1, :] * mask[..., None]  # (B, N, 2) last observed displacement
    sxx, syy, sxy = (v[..., 0] ** 2).sum(1), (v[..., 1] ** 2).sum(1), (v[..., 0] * v[..., 1]).sum(1)  # (B,)
    theta = 0.5 * torch.atan2(2 * sxy, sxx - syy)  # principal axis; atan2(0, 0) = 0 keeps still windows
    axis = torch.stack([theta.cos(), theta.sin()], -1)  # (B, 2)
    theta = torch.where((v * axis[:, None]).sum((1, 2)) < 0, theta + torch.pi, theta)
    c, s = theta.cos(), theta.sin()
    # rotation by -theta: the axis goes to +x
    return torch.stack([torch.stack([c, s], -1), torch.stack([-s, c], -1)], -2)


def to_frame(rot: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Rotate vectors x (B, ..., 2) by rot (B, 2, 2)."""
    r = rot.reshape(rot.shape[0], *([1] * (x.dim() - 2)), 2, 2)
    # written out: a broadcast matmul of (B, N, N) 2x2 products is several times slower
    return x[..., :1] * r[..., :, 0] + x[..., 1:] * r[..., :, 1]


def from_frame(rot: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Undo ``to_frame``: rotate x (B, ..., 2) by rot^T."""
    return to_frame(rot.transpose(-1, -2), x)
