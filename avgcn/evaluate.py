"""Evaluation on the test split of each fold: best-of-K ADE/FDE of any predictor
(see ``avgcn.predictors`` for what a predictor is and how one is built by name).
"""
from __future__ import annotations

from dataclasses import dataclass

from avgcn.config import EVAL_BATCH_WINDOWS, NUM_SAMPLES
from avgcn.data import Windows
from avgcn.metrics import Totals, best_of_k_pedestrian, best_of_k_window, single
from avgcn.predictors import Predictor, predict_windows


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


def evaluate(predictor: Predictor, windows: Windows, scene: str, num_samples: int = NUM_SAMPLES,
             seed: int = 0, batch_size: int = EVAL_BATCH_WINDOWS) -> SceneResult:
    """Best-of-``num_samples`` ADE/FDE of ``predictor`` on ``windows``."""
    best, best_ped, mean = Totals(), Totals(), Totals()
    has_mean = True
    for batch, pred in predict_windows(predictor, windows, num_samples, seed, batch_size):
        best.add(*best_of_k_window(pred.samples, batch.fut, batch.mask), batch.mask)
        best_ped.add(*best_of_k_pedestrian(pred.samples, batch.fut, batch.mask), batch.mask)
        if pred.mean is None:
            has_mean = False
        else:
            mean.add(*single(pred.mean, batch.fut, batch.mask), batch.mask)
    return SceneResult(scene, best, best_ped, mean if has_mean else None)

