"""The pair weights R(s,a) = pi_old(a|s) and the eta scaling of App. A.5, in log space.

Narrow Gaussian members have densities far above 1 (and far-off actions far below), so every
product and mixture is formed as a log-sum-exp; only the final weight is exponentiated.

Notation: for old members k = 1..K_old with densities pi^k,

* log R(s,a)  = log (1/K_old) sum_k pi^k(a|s)            (the mixture, Algorithm 1 line 14)
* log eta(s)  = log K_old - log sum_k pi^k(mu^k(s)|s)     (App. A.5; mu^k is member k's mode)

and the weight that multiplies log pi(a|s) in the loss depends on ``weight_norm`` (see
:class:`bcnd.config.BCNDConfig`): ``"eta"`` uses R * eta, the others use R.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from bcnd.distributions import (
    categorical_log_mode,
    categorical_log_prob,
    gaussian_log_mode,
    gaussian_log_prob,
)
from bcnd.networks import StackedMLP


def log_mixture_density(log_probs: torch.Tensor, dim: int = 0) -> torch.Tensor:
    """log of the mean over ``dim`` of exp(log_probs): the uniform mixture's log-density."""
    return torch.logsumexp(log_probs, dim=dim) - math.log(log_probs.shape[dim])


def log_eta(log_modes: torch.Tensor, dim: int = 0) -> torch.Tensor:
    """log eta = log K_old - log sum_k pi^k(mu^k(s)|s), from log-densities at members' modes."""
    return math.log(log_modes.shape[dim]) - torch.logsumexp(log_modes, dim=dim)


def log_pair_weights(
    log_probs: torch.Tensor, log_modes: torch.Tensor, weight_norm: str, dim: int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """log w(s,a) and log eta(s) for every pair.

    Args:
        log_probs: old members' log pi^k(a|s), members along ``dim``.
        log_modes: old members' log pi^k(mu^k(s)|s), members along ``dim``; a size-1 pair axis
            broadcasts (Gaussian members: the same for every state).
        weight_norm: ``"eta"`` gives log R + log eta; ``"none"``, ``"batch_mean"`` and
            ``"eta_lr"`` give log R (batch_mean's division and eta_lr's learning rate are
            applied by the trainer).

    Returns:
        (log_w, log_eta), the member axis reduced; log_eta broadcast to log_w's shape.
    """
    log_r = log_mixture_density(log_probs, dim=dim)
    log_e = log_eta(log_modes, dim=dim).expand_as(log_r)
    if weight_norm == "eta":
        return log_r + log_e, log_e
    if weight_norm in ("none", "batch_mean", "eta_lr"):
        return log_r, log_e
    raise ValueError(f"unknown weight_norm {weight_norm!r}")


def weight_summary(log_w: np.ndarray) -> tuple[float, float, float]:
    """(mean, max, effective-sample-size fraction) of w = exp(log_w), computed in log space.

    The ESS fraction is (sum w)^2 / (n * sum w^2): 1 for uniform weights, about m/n when m of
    the n pairs carry all the weight.
    """
    lw = np.asarray(log_w, dtype=np.float64).ravel()
    n = lw.size
    top = lw.max()
    if not np.isfinite(top):
        return (0.0, 0.0, 0.0) if top == -np.inf else (math.inf, math.inf, float("nan"))
    s1 = top + math.log(np.exp(lw - top).sum())
    s2 = 2 * top + math.log(np.exp(2 * (lw - top)).sum())
    mean = _exp(s1 - math.log(n))
    ess = _exp(2 * s1 - math.log(n) - s2)
    return mean, _exp(top), ess


def _exp(x: float) -> float:
    # math.exp raises instead of returning inf.
    return math.inf if x > 709.0 else math.exp(x)


def member_log_terms(
    net: StackedMLP, is_box: bool, obs: torch.Tensor, acts: torch.Tensor, chunk: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Every member's log pi^k(a|s) and log pi^k(mu^k(s)|s) for a set of pairs.

    Args:
        net: the members (E of them). Box nets carry log-std as their ``extra`` vector.
        is_box: Gaussian (True) or softmax (False) members.
        obs: standardised observations, (n, d) shared by all members or (E, n, d).
        acts: Box (n, A) / (E, n, A) float; Discrete (n,) / (E, n) int64 indices.
        chunk: pairs per forward pass (bounds memory at E * chunk * width floats).

    Returns:
        (log_probs (E, n), log_modes (E, n)); Gaussian log-modes are broadcast over pairs.
    """
    n = obs.shape[-2]
    log_probs, log_modes = [], []
    for start in range(0, n, chunk):
        rows = slice(start, min(start + chunk, n))
        x = obs[..., rows, :]
        a = acts[..., rows, :] if is_box else acts[..., rows]
        out = net.forward(x)
        if is_box:
            log_probs.append(gaussian_log_prob(out, net.extra, a))
        else:
            log_probs.append(categorical_log_prob(out, a))
            log_modes.append(categorical_log_mode(out))
    lp = torch.cat(log_probs, dim=-1)
    if is_box:
        return lp, gaussian_log_mode(net.extra).expand_as(lp)
    return lp, torch.cat(log_modes, dim=-1)
