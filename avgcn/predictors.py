"""Predictors by name, and the one loop that runs a predictor over windows.

Everything that uses a model imports it from here: :class:`Prediction`, the :class:`Predictor`
protocol and :class:`ModelError` (defined in ``avgcn.models.base``, which the models depend on),
the registry :func:`make_predictor` (a model name -> a predictor of one fold), and
:func:`predict_windows`, the iteration that ``evaluate.evaluate``, ``train.validate`` and the
dashboard's ``viz.runs.run_model`` share (same batches, same generator, so the same samples).
"""
from __future__ import annotations

from collections.abc import Iterator

import torch

from avgcn.config import EVAL_BATCH_WINDOWS, LARGEST_WINDOW, MAX_SAMPLES, PRED_LEN, VARIANTS
from avgcn.data import Batch, Windows, iter_batches
from avgcn.models.base import ModelError, Prediction, Predictor
from avgcn.models.baseline import ConstantVelocity
from avgcn.models.predictor import AvgcnPredictor
from avgcn.models.sgan import sgan_model_names, sgan_predictor
from avgcn.models.stgcnn import stgcnn_predictor

__all__ = ["ModelError", "Prediction", "Predictor", "make_predictor", "expand_models", "predict_windows", "MODELS",
           "OPTIONS", "EXTRA_OPTIONS"]

MODELS = ("cv", "sgan", "stgcnn", "avgcn")  # the names make_predictor takes (sgan: its checkpoint sets too; avgcn:VARIANT)
# the options make_predictor's models take beyond those `avgcn eval` has flags for (-o KEY=VALUE)
EXTRA_OPTIONS = ("sgan_set", "sgan_checkpoint", "stgcnn_checkpoint")
OPTIONS = ("variant", "checkpoint", "allow_other_fold", "allow_unfinished", "sgan_dir", "stgcnn_dir", *EXTRA_OPTIONS)


def make_predictor(model: str, scene: str, **options) -> Predictor:
    """Build the predictor named ``model`` for the fold whose test scene is ``scene``.

    ``options`` carries model-specific settings from the CLI (``variant``, ``checkpoint``,
    ``sgan_dir``, ...); each model takes what it needs.
    """
    if model == "cv":
        return ConstantVelocity()
    if model.startswith("sgan"):
        # a released Social-GAN generator: ``model`` is sgan, sgan-models or sgan-p-models; options
        # sgan_dir (else $AVGCN_SGAN_DIR), sgan_set, sgan_checkpoint (one file)
        return sgan_predictor(model, scene, **options)
    if model == "stgcnn":
        # the released Social-STGCNN of the fold: options stgcnn_dir (else $AVGCN_STGCNN_DIR, else
        # social-stgcnn/ beside the Social-GAN checkpoints), stgcnn_checkpoint (one file)
        return stgcnn_predictor(scene, **options)
    if model == "avgcn" or model.startswith("avgcn:"):
        variant = model.partition(":")[2] or options.get("variant") or None  # None: the checkpoint file's
        return AvgcnPredictor.from_checkpoint(scene, variant, options.get("checkpoint"),
                                              other_fold=bool(options.get("allow_other_fold")),
                                              allow_unfinished=bool(options.get("allow_unfinished")))
    raise ModelError(f"unknown model {model!r}; valid models: {', '.join(MODELS)}")


def samples_bytes(num_samples: int, pedestrians: int = EVAL_BATCH_WINDOWS * LARGEST_WINDOW) -> int:
    """Bytes of the predicted positions alone (float32) of ``num_samples`` samples for ``pedestrians``: by
    default one batch of the run over windows (``EVAL_BATCH_WINDOWS`` windows of the largest size)."""
    return num_samples * pedestrians * PRED_LEN * 2 * 4


def check_samples(num_samples: int, option: str = "--samples") -> int:
    """``num_samples`` if at most ``MAX_SAMPLES``, else one line with the memory it would need."""
    if num_samples > MAX_SAMPLES:
        raise ModelError(f"{option} {num_samples} is above the limit of {MAX_SAMPLES}: its samples alone would take "
                         f"{samples_bytes(num_samples) / 2**30:.1f} GiB per batch ({EVAL_BATCH_WINDOWS} windows of up to "
                         f"{LARGEST_WINDOW} pedestrians x {PRED_LEN} steps x 2 coordinates x 4 bytes x {num_samples}) before the "
                         f"model's own; {MAX_SAMPLES} is the most the Trajectron++ KDE-NLL protocol draws")
    return num_samples


def expand_models(models: list[str], **options) -> list[str]:
    """``models`` with ``sgan`` replaced by the checkpoint sets it stands for, so that each name
    gives one predictor: both ``sgan-models`` and ``sgan-p-models`` when the Social-GAN folder
    holds both (unless ``sgan_set`` picks one); unchanged when ``sgan_checkpoint`` names a file."""
    if options.get("variant") == "all":
        models = [name for m in models for name in ([f"avgcn:{v}" for v in VARIANTS] if m == "avgcn" else [m])]
    if "sgan" not in models:
        return list(models)
    return [name for m in models for name in (sgan_model_names(**options) if m == "sgan" else [m])]


@torch.no_grad()
def predict_windows(predictor: Predictor, windows: Windows, num_samples: int, seed: int = 0,
                    batch_size: int = EVAL_BATCH_WINDOWS) -> Iterator[tuple[Batch, Prediction]]:
    """(batch, prediction) for every batch of ``windows``: batches of ``batch_size`` windows sorted
    by size (``batch.windows`` says which), one generator seeded once with ``seed``."""
    gen = torch.Generator().manual_seed(seed)
    for batch in iter_batches(windows, batch_size, by_size=True):
        yield batch, predictor.predict(batch, num_samples, gen)
