"""What every model gives the evaluation, the training's validation and the dashboard.

A *predictor* maps a Batch to absolute future samples (K, B, N, PRED_LEN, 2); it may also give a
deterministic ``mean`` prediction (B, N, PRED_LEN, 2) (AVGCN's z = mu_z). Every sampling path
takes a ``torch.Generator`` so that a seed fixes the result. The registry that builds one by
name is :func:`avgcn.predictors.make_predictor`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import torch

from avgcn.data import Batch
from avgcn.errors import ModelError  # noqa: F401  (raised by the models, defined without torch)


@dataclass
class Prediction:
    """What a predictor returns for one Batch."""

    samples: torch.Tensor  # (K, B, N, PRED_LEN, 2) absolute positions
    mean: torch.Tensor | None = None  # (B, N, PRED_LEN, 2) deterministic prediction, if any
    extras: dict[str, torch.Tensor] = field(default_factory=dict)  # e.g. attention (B, N, N)


class Predictor(Protocol):
    name: str

    def predict(self, batch: Batch, num_samples: int, generator: torch.Generator) -> Prediction: ...
