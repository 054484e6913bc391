"""Counterfactual influence (avgcn/influence.py) and the paired-noise protocol of every predictor."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from avgcn.config import PRED_LEN
from avgcn.data import Batch, Windows, iter_batches, load_split, make_batch
from avgcn.influence import paired_ade, window_influence, window_noise
from avgcn.models.base import Prediction, has_paired_noise
from avgcn.models.baseline import constant_velocity
from avgcn.models.sgan import SGAN_SETS
from avgcn.predictors import make_predictor, model_specs, predict_windows
from tests.synthetic import straight, windows_of

SHARED = Path(__file__).resolve().parents[2] / "shared"
SGAN_DIR = Path(os.environ.get("AVGCN_SGAN_DIR") or SHARED / "external")
needs_sgan = pytest.mark.skipif(not all((SGAN_DIR / s).is_dir() for s in SGAN_SETS),
                                reason=f"Social-GAN checkpoints not in {SGAN_DIR}")
needs_stgcnn = pytest.mark.skipif(not (SGAN_DIR / "social-stgcnn").is_dir(),
                                  reason=f"Social-STGCNN weights not in {SGAN_DIR}/social-stgcnn")
SAMPLING = ["sgan-models", "sgan-p-models", "stgcnn", "avgcn:gcn", "avgcn:agcn", "avgcn:vgcn", "avgcn"]


def model(name: str, scene: str = "zara1"):
    if name.startswith("sgan") and not all((SGAN_DIR / s).is_dir() for s in SGAN_SETS):
        pytest.skip(f"Social-GAN checkpoints not in {SGAN_DIR}")
    if name == "stgcnn" and not (SGAN_DIR / "social-stgcnn").is_dir():
        pytest.skip(f"Social-STGCNN weights not in {SGAN_DIR}/social-stgcnn")
    return make_predictor(model_specs([name], {"sgan_dir": SGAN_DIR if name.startswith(("sgan", "stgcnn")) else None})[0], scene)


# ----------------------------------------------------------------------------- the protocol


@pytest.mark.parametrize("name", ["cv", *SAMPLING])
def test_explicit_noise_gives_the_same_samples_bit_for_bit(name, data_dir):
    """predict(batch, K, g) == predict(batch, K, g', noise=draw_noise(batch, K, g)): the evaluation's
    numbers do not change with the protocol; a differently seeded g' is not used."""
    predictor = model(name)
    windows = load_split(data_dir, "zara1", "test")
    g, g_same, g_other = (torch.Generator().manual_seed(s) for s in (0, 0, 7))
    for batch in list(iter_batches(windows, 128, by_size=True))[::2]:
        with torch.no_grad():
            a = predictor.predict(batch, 20, g)
            b = predictor.predict(batch, 20, g_other, noise=predictor.draw_noise(batch, 20, g_same))
        assert torch.equal(a.samples, b.samples)
        assert (a.mean is None) == (b.mean is None) and (a.mean is None or torch.equal(a.mean, b.mean))


# ----------------------------------------------------------------------------- no social input, no influence


@pytest.mark.parametrize("name", ["cv", "sgan-models"])
def test_models_without_neighbours_have_exactly_zero_influence_and_reliance(name, data_dir):
    predictor = model(name, "eth")
    if name == "sgan-models":  # the checkpoint itself says it pools nothing
        assert predictor.meta["pooling_type"] == "none"
    windows = load_split(data_dir, "eth", "test")
    result = window_influence(predictor, windows, range(windows.num_windows))
    assert [r.window for r in result] == list(range(windows.num_windows))
    for r in result:
        n = len(r.pedestrians)
        off = ~np.eye(n, dtype=bool)
        assert (r.influence[off] == 0).all() and np.isnan(np.diag(r.influence)).all()
        assert (r.best_ade_change[off] == 0).all()
        assert (r.reliance == 0).all() and (r.best_ade_alone == r.best_ade).all()
        assert r.paired and np.array_equal(r.alone, r.samples)


@needs_sgan
def test_social_gan_with_pooling_does_depend_on_neighbours(data_dir):
    predictor = model("sgan-p-models", "eth")
    assert predictor.meta["pooling_type"] == "pool_net"
    windows = load_split(data_dir, "eth", "test")
    result = window_influence(predictor, windows, range(0, windows.num_windows, 7))
    assert max(r.reliance.max() for r in result) > 0.05


# ----------------------------------------------------------------------------- a predictor that looks at one neighbour


class LooksAtTheOneStanding:
    """CV plus noise, shifted 0.5 m in x for everyone but the standing pedestrian when one stands in
    the window: the output depends on that neighbour only."""

    name = "synthetic"

    def draw_noise(self, batch: Batch, num_samples: int, generator: torch.Generator) -> torch.Tensor:
        return torch.randn((num_samples, *batch.mask.shape, 2), generator=generator)

    def predict(self, batch: Batch, num_samples: int, generator: torch.Generator,
                noise: torch.Tensor | None = None) -> Prediction:
        if noise is None:
            noise = self.draw_noise(batch, num_samples, generator)
        speed = torch.linalg.vector_norm(batch.obs[:, :, -1] - batch.obs[:, :, -2], dim=-1)  # (B, N)
        standing = (speed < 1e-3) & batch.mask
        other_stands = (standing.sum(1, keepdim=True) - standing.int()) > 0  # (B, N)
        shift = torch.tensor([0.5, 0.0]) * other_stands[..., None, None]
        cv = constant_velocity(batch.obs)
        return Prediction(samples=(cv + shift + 0.3 * noise[..., None, :]) * batch.mask[..., None, None])


def five_walkers() -> Windows:
    tracks = [straight((0, 0), (1.3, 0)), straight((2, 3), (0, 1.1)), straight((4, 1), (0, 0)),
              straight((6, -2), (-1, 0.5)), straight((-3, 5), (0.8, -0.8))]
    return windows_of([np.stack(tracks)])


def test_a_predictor_that_uses_neighbour_2_only_gives_influence_to_neighbour_2_only():
    [r] = window_influence(LooksAtTheOneStanding(), five_walkers(), [0], num_samples=6, seed=3)
    n = 5
    for i in range(n):
        for j in range(n):
            if i == j:
                assert np.isnan(r.influence[i, j])
            elif j == 2:
                assert r.influence[i, j] == pytest.approx(0.5, abs=1e-5)
            else:
                assert r.influence[i, j] == 0
    assert r.reliance == pytest.approx([0.5, 0.5, 0, 0.5, 0.5], abs=1e-5)
    # the noise is paired: without pairing, the fresh draws alone would move every sample
    assert r.paired and r.alone.shape == (6, n, PRED_LEN, 2)


def test_an_unpaired_predictor_is_said_to_be():
    class Unpaired:  # draws its noise inside predict, gives no draw_noise
        name = "unpaired"

        def predict(self, batch, num_samples, generator, noise=None):
            own = torch.randn((num_samples, *batch.mask.shape, 2), generator=generator)
            return LooksAtTheOneStanding().predict(batch, num_samples, generator, noise=own)

    [r] = window_influence(Unpaired(), five_walkers(), [0], num_samples=6)
    assert not has_paired_noise(Unpaired()) and not r.paired
    assert r.influence[0, 1] > 0.1  # fresh draws: sampling spread, not influence


# ----------------------------------------------------------------------------- leave-one-out = the edited window


def delete(windows: Windows, w: int, j: int) -> Windows:
    """Window ``w`` of ``windows`` alone, with its pedestrian ``j`` deleted by hand."""
    rows = np.delete(np.arange(windows.start[w], windows.start[w + 1]), j)
    return Windows(windows.obs[rows], windows.fut[rows], windows.ped_ids[rows], windows.frames[[w]],
                   np.array([0, len(rows)]), windows.source[[w]], list(windows.files))


@pytest.mark.parametrize("name", ["sgan-p-models", "stgcnn", "avgcn:agcn", "avgcn"])
def test_leave_one_out_equals_predicting_the_edited_window_with_the_same_noise(name, data_dir):
    predictor = model(name)
    windows = load_split(data_dir, "zara1", "test")
    w = int(np.flatnonzero(windows.sizes >= 5)[3])
    [r] = window_influence(predictor, windows, [w], num_samples=20, seed=0)
    # the "with" samples are the evaluation's
    for batch, pred in predict_windows(predictor, windows, 20, seed=0):
        if w in batch.windows:
            b = int(np.flatnonzero(batch.windows == w)[0])
            torch.testing.assert_close(torch.from_numpy(r.samples), pred.samples[:, b, :len(r.pedestrians)],
                                       atol=1e-5, rtol=0)
    noise = window_noise(predictor, windows, [w], 20, seed=0)[w]  # (K, n, ...)
    n = len(r.pedestrians)
    for j in (0, 2, n - 1):
        edited = make_batch(delete(windows, w, j), [0])
        keep = [i for i in range(n) if i != j]
        with torch.no_grad():
            pred = predictor.predict(edited, 20, torch.Generator().manual_seed(99), noise=noise[:, keep][:, None])
        want = paired_ade(torch.from_numpy(r.samples[:, keep]), pred.samples[:, 0])  # (n - 1,)
        np.testing.assert_allclose(r.influence[keep, j], want.numpy(), atol=1e-5, rtol=0)
        assert np.isnan(r.influence[j, j])
    assert np.nanmax(r.influence) > 0
