"""Evaluation on the test split of each fold: any model that draws samples of futures.

A *predictor* maps a Batch to absolute future samples (K, B, N, PRED_LEN, 2); it may also give a
deterministic ``mean`` prediction (B, N, PRED_LEN, 2) (AVGCN's z = mu_z). Every sampling path
takes a ``torch.Generator`` so that a seed fixes the result.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import torch

from avgcn.config import NUM_SAMPLES, VARIANTS
from avgcn.data import Batch, Windows, iter_batches
from avgcn.metrics import Totals, best_of_k_pedestrian, best_of_k_window, single
from avgcn.models.baseline import constant_velocity


@dataclass
class Prediction:
    """What a predictor returns for one Batch."""

    samples: torch.Tensor  # (K, B, N, PRED_LEN, 2) absolute positions
    mean: torch.Tensor | None = None  # (B, N, PRED_LEN, 2) deterministic prediction, if any
    extras: dict[str, torch.Tensor] = field(default_factory=dict)  # e.g. attention (B, N, N)


class Predictor(Protocol):
    name: str

    def predict(self, batch: Batch, num_samples: int, generator: torch.Generator) -> Prediction: ...


class ConstantVelocity:
    """The constant-velocity baseline as a (deterministic) predictor."""

    name = "cv"

    def predict(self, batch: Batch, num_samples: int, generator: torch.Generator) -> Prediction:
        mean = constant_velocity(batch.obs)
        return Prediction(samples=mean[None], mean=mean)


@dataclass
class SceneResult:
    """Metrics of one predictor on one scene's test split."""

    scene: str
    best: Totals  # best-of-K, minimum per window (the Social-GAN protocol)
    best_ped: Totals  # best-of-K, minimum per pedestrian
    mean: Totals | None  # the deterministic prediction, if the predictor has one

    def as_dict(self) -> dict:
        d = {"ade": self.best.ade, "fde": self.best.fde, "windows": self.best.windows,
             "pedestrians": self.best.peds,
             "per_pedestrian": {"ade": self.best_ped.ade, "fde": self.best_ped.fde}}
        if self.mean is not None:
            d["mean_ade"], d["mean_fde"] = self.mean.ade, self.mean.fde
        return d


EVAL_BATCH_WINDOWS = 128  # windows per batch of the evaluation (sorted by size: little padding)


@torch.no_grad()
def evaluate(predictor: Predictor, windows: Windows, scene: str, num_samples: int = NUM_SAMPLES,
             seed: int = 0, batch_size: int = EVAL_BATCH_WINDOWS) -> SceneResult:
    """Best-of-``num_samples`` ADE/FDE of ``predictor`` on ``windows``."""
    gen = torch.Generator().manual_seed(seed)
    best, best_ped, mean = Totals(), Totals(), Totals()
    has_mean = True
    for batch in iter_batches(windows, batch_size, by_size=True):
        pred = predictor.predict(batch, num_samples, gen)
        best.add(*best_of_k_window(pred.samples, batch.fut, batch.mask), batch.mask)
        best_ped.add(*best_of_k_pedestrian(pred.samples, batch.fut, batch.mask), batch.mask)
        if pred.mean is None:
            has_mean = False
        else:
            mean.add(*single(pred.mean, batch.fut, batch.mask), batch.mask)
    return SceneResult(scene, best, best_ped, mean if has_mean else None)


class ModelError(ValueError):
    """A model cannot be built (unknown name, missing or bad checkpoint); one-line message."""


def make_predictor(model: str, scene: str, **options) -> Predictor:
    """Build the predictor named ``model`` for the fold whose test scene is ``scene``.

    ``options`` carries model-specific settings from the CLI (``variant``, ``checkpoint``,
    ``sgan_dir``, ...); each model takes what it needs.
    """
    if model == "cv":
        return ConstantVelocity()
    if model.startswith("sgan"):
        return _make_sgan(model, scene, **options)
    if model == "avgcn" or model.startswith("avgcn:"):
        variant = model.partition(":")[2] or options.get("variant") or "avgcn"
        return AvgcnPredictor.from_checkpoint(scene, variant, options.get("checkpoint"))
    raise ModelError(f"unknown model {model!r}; valid models: cv, sgan, avgcn")


def _make_sgan(model: str, scene: str, **options) -> Predictor:
    """A released Social-GAN generator: ``model`` is ``sgan``, ``sgan-models`` or ``sgan-p-models``;
    options ``sgan_dir`` (else $AVGCN_SGAN_DIR), ``sgan_set``, ``sgan_checkpoint`` (one file)."""
    from avgcn.models.sgan import sgan_predictor  # lazy: sgan imports this module

    return sgan_predictor(model, scene, **options)


def expand_models(models: list[str], **options) -> list[str]:
    """``models`` with ``sgan`` replaced by the checkpoint sets it stands for, so that each name
    gives one predictor: both ``sgan-models`` and ``sgan-p-models`` when the Social-GAN folder
    holds both (unless ``sgan_set`` picks one); unchanged when ``sgan_checkpoint`` names a file."""
    if options.get("variant") == "all":
        models = [name for m in models for name in ([f"avgcn:{v}" for v in VARIANTS] if m == "avgcn" else [m])]
    if "sgan" not in models:
        return list(models)
    from avgcn.models.sgan import sgan_model_names

    return [name for m in models for name in (sgan_model_names(**options) if m == "sgan" else [m])]


class AvgcnPredictor:
    """A trained GCN predictor (any variant): 20 samples of z, and z = mu_z for the mean."""

    def __init__(self, model, meta: dict, checkpoint: str) -> None:
        self.model, self.meta = model, {**meta, "checkpoint": checkpoint}
        self.name = model.cfg.variant

    @classmethod
    def from_checkpoint(cls, scene: str, variant: str, checkpoint: str | None = None) -> AvgcnPredictor:
        """The committed checkpoint of the fold (or ``checkpoint``); one-line ModelError if unusable."""
        from avgcn.checkpoint import CheckpointError, default_checkpoint
        from avgcn.train import load_predictor

        if variant not in VARIANTS:
            raise ModelError(f"unknown variant {variant!r}; valid variants: {', '.join(VARIANTS)}, all")
        path = Path(checkpoint) if checkpoint else default_checkpoint(scene, variant)
        named_file = path.is_file() and checkpoint is not None  # a file the user named may hold any variant
        if path.is_dir():  # a folder laid out as the package's: SCENE-VARIANT.pt
            path = path / default_checkpoint(scene, variant).name
        try:
            model, meta = load_predictor(path)
        except CheckpointError as e:
            raise ModelError(str(e)) from None
        if model.cfg.variant != variant and not named_file:
            raise ModelError(f"{path}: holds variant {model.cfg.variant}, expected {variant}")
        return cls(model, meta, str(path))

    def predict(self, batch: Batch, num_samples: int, generator: torch.Generator) -> Prediction:
        enc = self.model.encode(batch)
        samples = self.model.decode(self.model.sample_z(enc, num_samples, generator), enc, batch)
        mean = self.model.decode(enc.mu_z[None], enc, batch)[0]
        extras = {"adjacency": enc.adjacency}
        if enc.attention is not None:
            extras["attention"] = enc.attention
        if enc.visual_field is not None:
            extras["visual_field"] = enc.visual_field
        return Prediction(samples, mean, extras)
