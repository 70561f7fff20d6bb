"""Algorithm 1 of Sasaki & Yamashina (2021) in plain PyTorch: the readable definition.

This module is what :mod:`bcnd.trainer` computes, written for a reader rather than for speed:
one fit, one member at a time, ``torch.distributions`` for the densities, ``torch.optim.Adam``
for the updates.  ``tests/test_bcnd_algorithm.py`` checks that the fast trainer (all members
of all fits stacked into one batched program, hand-written backward pass, fused Adam) ends at
the same parameters as this loop, so the fast path is an optimisation of what is below.

Algorithm 1 (paper notation; K members, M iterations, K_old old members)::

    split D into K disjoint sets D^1..D^K
    R(s, a) <- 1 for every pair
    for m = 1..M:
        for k = 1..K:
            initialise pi^k (Glorot-uniform weights, zero biases, log-std at its start value)
            for each epoch: for each minibatch B of D^k:
                minimise  -(1/|B|) sum_{(s,a) in B} R(s,a) * eta(s) * log pi^k(a|s)  with Adam
        R(s, a) <- pi_old(a|s) = (1/K_old) sum_{k <= K_old} pi^k(a|s)          (line 14)
        eta(s)  <- K_old / sum_{k <= K_old} pi^k(mu^k(s)|s)                     (App. A.5)
    return the ensemble pi^1..pi^K

The random protocol matches the trainer's: one ``torch.Generator`` seeded with ``cfg.seed``
draws the split permutation, then per iteration every layer's weights for all members at once,
then per epoch one permutation per member.  Supported: ``weight_norm`` ``"eta"`` (default) and
``"none"``, both splits, any K / K_old / M, Box (Gaussian) and Discrete (softmax) actions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch.distributions import Categorical, Independent, Normal

from bcnd.config import BCNDConfig
from bcnd.preprocessing import ObsStandardizer


@dataclass
class Member:
    """One policy: an MLP's layers and, for Box actions, a state-independent log-std."""

    weights: list[torch.Tensor]
    biases: list[torch.Tensor]
    log_std: torch.Tensor | None

    def parameters(self) -> list[torch.Tensor]:
        return [*[p for wb in zip(self.weights, self.biases) for p in wb],
                *([self.log_std] if self.log_std is not None else [])]

    def flat(self) -> torch.Tensor:
        """Parameters in the trainer's layout: layer by layer (weight, bias), then log-std."""
        return torch.cat([p.detach().reshape(-1) for p in self.parameters()])

    def outputs(self, x: torch.Tensor, activation: str) -> torch.Tensor:
        h = x
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = h @ w + b
            if i < len(self.weights) - 1:
                h = torch.tanh(h) if activation == "tanh" else torch.relu(h)
        return h

    def distribution(self, x: torch.Tensor, activation: str):
        out = self.outputs(x, activation)
        if self.log_std is None:
            return Categorical(logits=out)
        return Independent(Normal(out, self.log_std.exp()), 1)

    def mode(self, dist) -> torch.Tensor:
        return dist.mean if self.log_std is not None else dist.probs.argmax(-1)


def init_members(n: int, sizes: tuple[int, ...], box: bool, cfg: BCNDConfig,
                 gen: torch.Generator) -> list[Member]:
    """``n`` fresh members; each layer's weights for all of them come from one draw."""
    draws = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        bound = math.sqrt(6.0 / (fan_in + fan_out))
        draws.append(torch.rand((n, fan_in, fan_out), generator=gen) * (2 * bound) - bound)
    members = []
    for j in range(n):
        weights = [d[j].clone().requires_grad_(True) for d in draws]
        biases = [torch.zeros(w.shape[1], requires_grad=True) for w in weights]
        log_std = (torch.full((sizes[-1],), float(cfg.init_log_std), requires_grad=True)
                   if box else None)
        members.append(Member(weights, biases, log_std))
    return members


@torch.no_grad()
def pair_weights(old: list[Member], x: torch.Tensor, a: torch.Tensor,
                 cfg: BCNDConfig) -> torch.Tensor:
    """R(s,a) * eta(s) (``weight_norm="eta"``) or R(s,a) (``"none"``) for every pair."""
    dists = [m.distribution(x, cfg.activation) for m in old]
    log_p = torch.stack([d.log_prob(a) for d in dists])  # (K_old, n): log pi^k(a|s)
    log_r = torch.logsumexp(log_p, 0) - math.log(len(old))
    if cfg.weight_norm == "none":
        return torch.exp(log_r)
    log_mode = torch.stack([d.log_prob(m.mode(d)) for d, m in zip(dists, old)])
    log_eta = math.log(len(old)) - torch.logsumexp(log_mode, 0)
    return torch.exp(log_r + log_eta)


def fit_reference(obs: np.ndarray, acts: np.ndarray, action_dim: int, box: bool,
                  cfg: BCNDConfig) -> list[Member]:
    """Run Algorithm 1 on (obs, acts); returns the last iteration's first K members.

    ``action_dim`` is the Box dimension, or the number of Discrete actions (indices from 0).
    """
    if cfg.weight_norm not in ("eta", "none"):
        raise NotImplementedError("the reference implements weight_norm 'eta' and 'none'")
    gen = torch.Generator().manual_seed(cfg.seed)
    x_all = torch.as_tensor(ObsStandardizer.fit(obs, cfg.standardize_obs).apply(obs),
                            dtype=torch.float32)
    a_all = torch.as_tensor(acts, dtype=torch.float32 if box else torch.int64)
    n, k = len(x_all), cfg.n_trained
    perm = torch.randperm(n, generator=gen)
    if cfg.split == "disjoint":  # line 3; each part sorted, so its order is its set's alone
        splits = [p.sort().values for p in torch.tensor_split(perm, k)]
    elif cfg.split == "bootstrap":  # each member: |D| pairs drawn with replacement
        splits = [torch.randint(n, (n,), generator=gen).sort().values for _ in range(k)]
    else:
        splits = [torch.arange(n)] * k
    sizes = (x_all.shape[1], *cfg.hidden_sizes, action_dim)
    weights = torch.ones(n)
    members: list[Member] = []
    for it in range(cfg.n_iterations):
        if it > 0:
            weights = pair_weights(members[:cfg.k_old], x_all, a_all, cfg)
        members = init_members(k, sizes, box, cfg, gen)
        opts = [torch.optim.Adam(m.parameters(), lr=cfg.learning_rate, betas=cfg.adam_betas,
                                 eps=cfg.adam_eps) for m in members]
        for _ in range(cfg.passes):
            orders = [split[torch.randperm(len(split), generator=gen)] for split in splits]
            for member, opt, order in zip(members, opts, orders):
                for start in range(0, len(order), cfg.batch_size):
                    idx = order[start:start + cfg.batch_size]
                    log_p = member.distribution(x_all[idx], cfg.activation).log_prob(a_all[idx])
                    loss = -(weights[idx] * log_p).mean()
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
    return members[:cfg.n_members]
