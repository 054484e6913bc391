"""Trajectron++ (Salzmann, Ivanovic, Chakravarty, Pavone, ECCV 2020), to run its released pedestrian weights.

Inference of the released pipeline for one PEDESTRIAN node (``mgcvae.py`` ``predict``), in the
paper's terms, with P nodes (a node = one pedestrian at its current step t):

- State per step: position, velocity, acceleration (6). Standardised: the node's history
  relative to its current position, s_i = ((p - p_i(t)) / 3 m, v / 2, a / 1) (the attention
  radius is the position scale); a neighbour's states relative to the node's whole current
  state, (s_j(tau) - s_i(t)) / (3, 3, 2, 2, 1, 1).
- Node history encoder: LSTM over the 8 standardised steps, its last output h_hist (32).
- Edge encoder (one edge type, PEDESTRIAN->PEDESTRIAN): the neighbours j connected at t (within
  3 m; see :mod:`avgcn.models.tpp.inputs`) are *summed* per step, their sum concatenated with the
  node's own history, an LSTM over the 8 steps, its last output times the edge mask
  min(1, sum_j w_ij), w_ij the edge scaling (a new edge fades in over 4 steps). No neighbour: 0.
- Edge influence encoder: additive attention of h_hist over the encoded edge types; with the one
  type of the pedestrian models its weight is softmax([score]) = 1, the influence is the edge code.
- x = [influence, h_hist] (64). p(z | x): z one of K = 25 categories (N = 1), logits
  W_z relu(W_x x), centred (minus their mean).
- Decoder: h_0 = W_h [z, x]; a_0 = W_a s_i(t) (the "state action"); a GRU cell fed
  [z, x, a_{s-1}] gives per step one bivariate Gaussian (GMM with 1 component) of the *velocity*:
  mu, sigma = exp(log sigma), rho = tanh(.). The velocity fed back is a draw of that Gaussian.
- Output (quirk of the release): the returned velocities are a *second*, independent draw from
  the same per-step Gaussians, not the ones fed back (``p_y_xz``: ``a_dist.rsample()`` after the
  loop). Single-integrator dynamics: p(t + s) = p(t) + dt sum_{u <= s} v_u.
- Best-of-20 draws z from p(z | x) per sample (``full_dist=False``); the deterministic prediction
  here is the most likely z with the Gaussians' means fed back and returned (``z_mode`` and
  ``gmm_mode``; the paper's "most likely" grid search over the 25-component mixture is not done).

The ``_attention_radius_3`` models run the same inference code (their ``pred_state`` and
``distribution`` settings change only the training loss).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from avgcn.config import DT, PRED_LEN
from avgcn.models.base import ModelError

HISTORY = 8  # maximum_history_length 7 + the current step
STATE_DIM = 6  # position, velocity, acceleration
ATTENTION_RADIUS = 3.0  # m, PEDESTRIAN-PEDESTRIAN (experiments/pedestrians/process_data.py)
STATE_STD = (ATTENTION_RADIUS, ATTENTION_RADIUS, 2.0, 2.0, 1.0, 1.0)  # process_data's standardisation, radius for positions
EDGE_ADDITION_FILTER = (0.25, 0.5, 0.75, 1.0)
EDGE_REMOVAL_FILTER = (1.0, 0.0)
ONE_MINUS_RHO2_MIN = 1e-5  # GMM2D clamps 1 - rho^2 here
# noise of one sample of one node: u for z (inverse CDF), the fed-back draws, the returned draws
NOISE_DIM = 1 + 2 * PRED_LEN * 2

# the config.json values this inference implements (anything else is refused)
REQUIRED_CONFIG = {
    "maximum_history_length": HISTORY - 1, "prediction_horizon": PRED_LEN, "N": 1, "GMM_components": 1,
    "edge_encoding": True, "edge_state_combine_method": "sum", "edge_influence_combine_method": "attention",
    "dynamic_edges": "yes", "incl_robot_node": False, "use_map_encoding": False,
    "edge_addition_filter": list(EDGE_ADDITION_FILTER), "edge_removal_filter": list(EDGE_REMOVAL_FILTER),
    "override_attention_radius": [],
}
STATE_SPEC = {"position": ["x", "y"], "velocity": ["x", "y"], "acceleration": ["x", "y"]}


@dataclass
class TppInputs:
    """What the network sees of P nodes (float32)."""

    history: torch.Tensor  # (P, 8, 6) the node's standardised states s_i
    neighbours: torch.Tensor  # (P, 8, 6) sum over connected neighbours of their standardised states
    edge_mask: torch.Tensor  # (P,) min(1, sum_j w_ij)
    position: torch.Tensor  # (P, 2) current position p_i(t), metres

    def select(self, rows: torch.Tensor) -> TppInputs:
        return TppInputs(self.history[rows], self.neighbours[rows], self.edge_mask[rows], self.position[rows])


def check_config(config: dict, where: str) -> None:
    """``config`` (config.json) must describe what this inference implements."""
    for key, want in REQUIRED_CONFIG.items():
        if config.get(key) != want:
            raise ModelError(f"{where}: {key} = {config.get(key)!r}; this Trajectron++ inference implements {want!r}")
    if config.get("state", {}).get("PEDESTRIAN") != STATE_SPEC:
        raise ModelError(f"{where}: the PEDESTRIAN state is not position/velocity/acceleration")
    if config.get("dynamic", {}).get("PEDESTRIAN", {}).get("name") != "SingleIntegrator":
        raise ModelError(f"{where}: the PEDESTRIAN dynamics are not SingleIntegrator")
    if config.get("p_z_x_MLP_dims") is None:
        raise ModelError(f"{where}: p_z_x_MLP_dims is null; this inference implements the MLP before p(z|x)")


class AdditiveAttention(nn.Module):
    """Bahdanau attention: score(e, h) = v . tanh(W1 e + W2 h), softmax over the encoded edge types."""

    def __init__(self, enc_dim: int, dec_dim: int):
        super().__init__()
        internal = (enc_dim + dec_dim) // 2
        self.w1 = nn.Linear(enc_dim, internal, bias=False)
        self.w2 = nn.Linear(dec_dim, internal, bias=False)
        self.v = nn.Linear(internal, 1, bias=False)

    def forward(self, edges: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        """edges (P, E, enc), h (P, dec) -> (P, enc) context."""
        scores = self.v(torch.tanh(self.w1(edges) + self.w2(h)[:, None]))  # (P, E, 1)
        return (F.softmax(scores, dim=1) * edges).sum(dim=1)


class TrajectronPP(nn.Module):
    """The PEDESTRIAN node model's inference parts, sized by config.json."""

    def __init__(self, config: dict):
        super().__init__()
        h_hist, h_edge = config["enc_rnn_dim_history"], config["enc_rnn_dim_edge"]
        h_infl, h_dec, h_mlp = config["enc_rnn_dim_edge_influence"], config["dec_rnn_dim"], config["p_z_x_MLP_dims"]
        self.num_z = config["N"] * config["K"]
        x_size = h_infl + h_hist
        self.node_history_encoder = nn.LSTM(STATE_DIM, h_hist, batch_first=True)
        self.edge_encoder = nn.LSTM(2 * STATE_DIM, h_edge, batch_first=True)
        self.edge_influence_encoder = AdditiveAttention(h_infl, h_hist)
        self.p_z_x = nn.Linear(x_size, h_mlp)
        self.hx_to_z = nn.Linear(h_mlp, self.num_z)
        self.state_action = nn.Linear(STATE_DIM, 2)
        self.rnn_cell = nn.GRUCell(self.num_z + x_size + 2, h_dec)
        self.initial_h = nn.Linear(self.num_z + x_size, h_dec)
        self.proj_to_GMM_mus = nn.Linear(h_dec, 2)
        self.proj_to_GMM_log_sigmas = nn.Linear(h_dec, 2)
        self.proj_to_GMM_corrs = nn.Linear(h_dec, 1)
        # read and kept for completeness; with one component the mixture weight is 1
        self.proj_to_GMM_log_pis = nn.Linear(h_dec, 1)

    def encode(self, inp: TppInputs) -> torch.Tensor:
        """x (P, 64) = [edge influence, history code]."""
        h_hist = self.node_history_encoder(inp.history)[0][:, -1]  # (P, 32)
        joint = torch.cat([inp.neighbours, inp.history], dim=-1)  # (P, 8, 12)
        edge = self.edge_encoder(joint)[0][:, -1] * inp.edge_mask[:, None]  # (P, 32)
        influence = self.edge_influence_encoder(edge[:, None], h_hist)  # (P, 32): one edge type
        return torch.cat([influence, h_hist], dim=-1)

    def z_logits(self, x: torch.Tensor) -> torch.Tensor:
        """Centred logits of p(z | x), (P, 25)."""
        logits = self.hx_to_z(F.relu(self.p_z_x(x)))
        return logits - logits.mean(dim=-1, keepdim=True)

    def gaussian(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """mu (.., 2), sigma (.., 2), rho (..) of the step's velocity."""
        return self.proj_to_GMM_mus(h), torch.exp(self.proj_to_GMM_log_sigmas(h)), torch.tanh(self.proj_to_GMM_corrs(h))[..., 0]

    def decode(self, x: torch.Tensor, z: torch.Tensor, current: torch.Tensor, feedback: torch.Tensor | None
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-step velocity Gaussians of K samples.

        x (P, 64), z (K, P, 25) one-hot, current s_i(t) (P, 6), feedback (K, P, 12, 2) standard
        normal draws of the fed-back velocities (None: feed the means back) ->
        mu (K, P, 12, 2), sigma (K, P, 12, 2), rho (K, P, 12).
        """
        k = z.shape[0]
        zx = torch.cat([z, x.expand(k, -1, -1)], dim=-1)  # (K, P, 89)
        h = self.initial_h(zx)  # (K, P, 128)
        a = self.state_action(current).expand(k, -1, -1)  # (K, P, 2) a_0
        cell = self.rnn_cell
        w_zx, w_a = cell.weight_ih[:, :zx.shape[-1]], cell.weight_ih[:, zx.shape[-1]:]
        gi_zx = F.linear(zx, w_zx, cell.bias_ih)  # (K, P, 384): the input [z, x, a]'s constant part, once
        mus, sigmas, rhos = [], [], []
        for s in range(PRED_LEN):
            h = gru_step(gi_zx + F.linear(a, w_a), F.linear(h, cell.weight_hh, cell.bias_hh), h)
            mu, sigma, rho = self.gaussian(h)
            a = mu if feedback is None else correlated(mu, sigma, rho, feedback[:, :, s])
            mus.append(mu), sigmas.append(sigma), rhos.append(rho)
        return torch.stack(mus, dim=2), torch.stack(sigmas, dim=2), torch.stack(rhos, dim=2)


def gru_step(gi: torch.Tensor, gh: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
    """nn.GRUCell from its input and hidden projections (.., 3H): r, u gates, candidate n."""
    i_r, i_u, i_n = gi.chunk(3, dim=-1)
    h_r, h_u, h_n = gh.chunk(3, dim=-1)
    r, u = torch.sigmoid(i_r + h_r), torch.sigmoid(i_u + h_u)
    n = torch.tanh(i_n + r * h_n)
    return (1 - u) * n + u * h


def correlated(mu: torch.Tensor, sigma: torch.Tensor, rho: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
    """mu + L e with L the Cholesky factor of [[sx^2, rho sx sy], [rho sx sy, sy^2]] (GMM2D.rsample)."""
    root = (1 - rho * rho).clamp(ONE_MINUS_RHO2_MIN, 1).sqrt()
    return torch.stack([mu[..., 0] + sigma[..., 0] * e[..., 0],
                        mu[..., 1] + sigma[..., 1] * (rho * e[..., 0] + root * e[..., 1])], dim=-1)


def integrate(position: torch.Tensor, velocity: torch.Tensor) -> torch.Tensor:
    """Single integrator: position (P, 2), velocity (K, P, 12, 2) -> positions (K, P, 12, 2)."""
    return position[:, None] + velocity.cumsum(dim=-2) * DT


def draw_node_noise(k: int, shape: tuple[int, ...], generator: torch.Generator) -> torch.Tensor:
    """(K, *shape, NOISE_DIM): per sample and node u ~ U(0, 1) for z, then the fed-back and the
    returned standard normal draws (12 x 2 each)."""
    u = torch.rand((k, *shape, 1), generator=generator)
    e = torch.randn((k, *shape, NOISE_DIM - 1), generator=generator)
    return torch.cat([u, e], dim=-1)


@torch.no_grad()
def sample(model: TrajectronPP, inp: TppInputs, noise: torch.Tensor) -> torch.Tensor:
    """K futures of each node from ``noise`` (K, P, NOISE_DIM): positions (K, P, 12, 2)."""
    k = noise.shape[0]
    x = model.encode(inp)  # (P, 64)
    cdf = F.softmax(model.z_logits(x), dim=-1).cumsum(dim=-1)  # (P, 25)
    index = torch.searchsorted(cdf.expand(k, -1, -1).contiguous(), noise[..., :1].contiguous()).clamp(max=model.num_z - 1)
    z = F.one_hot(index[..., 0], model.num_z).to(x.dtype)  # (K, P, 25), z ~ p(z | x)
    draws = noise[..., 1:].reshape(k, -1, 2, PRED_LEN, 2)  # (K, P, fed back | returned, 12, 2)
    mu, sigma, rho = model.decode(x, z, inp.history[:, -1], draws[:, :, 0])
    return integrate(inp.position, correlated(mu, sigma, rho, draws[:, :, 1]))  # the second draw is returned


@torch.no_grad()
def most_likely(model: TrajectronPP, inp: TppInputs) -> torch.Tensor:
    """The most likely z with the Gaussians' means fed back and returned: positions (P, 12, 2)."""
    x = model.encode(inp)
    z = F.one_hot(model.z_logits(x).argmax(dim=-1), model.num_z).to(x.dtype)[None]  # (1, P, 25)
    mu, _, _ = model.decode(x, z, inp.history[:, -1], None)
    return integrate(inp.position, mu)[0]
