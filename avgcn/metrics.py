"""ADE/FDE on the Social-GAN protocol: best-of-K with the minimum taken per window.

Shapes: ``pred`` (K, B, N, T, 2) samples, ``fut`` (B, N, T, 2), ``mask`` (B, N) real pedestrians.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch


def errors(pred: torch.Tensor, fut: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(K, B, N, T) Euclidean errors, zero on padded pedestrians."""
    return torch.linalg.vector_norm(pred - fut, dim=-1) * mask[..., None]


def best_of_k_window(pred: torch.Tensor, fut: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per window: min over samples of the summed ADE terms and of the summed FDE terms, (B,) each."""
    err = errors(pred, fut, mask)
    ade = err.sum(dim=(-1, -2)).min(dim=0).values  # sum over steps and pedestrians
    fde = err[..., -1].sum(dim=-1).min(dim=0).values
    return ade, fde


def best_of_k_pedestrian(pred: torch.Tensor, fut: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pedestrian variant (Social-STGCNN, Trajectron++): each pedestrian picks its own sample."""
    err = errors(pred, fut, mask)
    ade = err.sum(dim=-1).min(dim=0).values.sum(dim=-1)
    fde = err[..., -1].min(dim=0).values.sum(dim=-1)
    return ade, fde


def single(pred: torch.Tensor, fut: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """One deterministic prediction (B, N, T, 2): summed ADE and FDE terms per window, (B,) each."""
    return best_of_k_window(pred[None], fut, mask)


@dataclass
class Totals:
    """Running sums of ADE/FDE terms; ``ade`` and ``fde`` give the protocol's averages."""

    ade_sum: float = 0.0
    fde_sum: float = 0.0
    peds: int = 0
    windows: int = 0
    pred_len: int = 12

    def add(self, ade_sum: torch.Tensor, fde_sum: torch.Tensor, mask: torch.Tensor) -> None:
        """Add the per-window sums of one batch."""
        self.ade_sum += float(ade_sum.sum())
        self.fde_sum += float(fde_sum.sum())
        self.peds += int(mask.sum())
        self.windows += int(mask.shape[0])

    @property
    def ade(self) -> float:
        return self.ade_sum / max(self.peds * self.pred_len, 1)

    @property
    def fde(self) -> float:
        return self.fde_sum / max(self.peds, 1)
