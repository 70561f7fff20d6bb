"""Policy heads: log-densities and the weighted-likelihood gradient for each member.

The two ``*_loss_grad`` functions are TorchScript-compatible: :mod:`bcnd.program` compiles them
into its scripted epoch.

Box members are Gaussians N(mu(s), diag(exp(log_std))^2) with a state-independent log-std vector;
Discrete members are softmax distributions over the network's logits. The training loss of a
member on a minibatch is ``-sum_b coef_b * log pi(a_b|s_b)`` where ``coef`` already folds in the
pair weight w(s,a), the 1/batch-size mean and a zero for padding.
"""

from __future__ import annotations

import math

import torch

LOG_2PI = math.log(2.0 * math.pi)


def gaussian_log_prob(mu: torch.Tensor, log_std: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
    """log N(acts; mu, std^2) summed over action dims: (E, n) from mu (E, n, A), log_std (E, 1, A).

    ``acts`` is (n, A) (shared by members) or (E, n, A).
    """
    z = (acts - mu) * torch.exp(-log_std)
    return -0.5 * (z * z).sum(-1) - log_std.sum(-1) - 0.5 * mu.shape[-1] * LOG_2PI


def gaussian_log_mode(log_std: torch.Tensor) -> torch.Tensor:
    """log density of each Gaussian member at its own mean: (E, 1), the same for every state."""
    return -log_std.sum(-1) - 0.5 * log_std.shape[-1] * LOG_2PI


def categorical_log_prob(logits: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """log softmax(logits)[idx]: (E, n) from logits (E, n, C) and indices (n,) or (E, n)."""
    logp = torch.log_softmax(logits, dim=-1)
    if idx.dim() == 1:
        idx = idx.expand(logits.shape[0], -1)
    return logp.gather(-1, idx.unsqueeze(-1)).squeeze(-1)


def categorical_log_mode(logits: torch.Tensor) -> torch.Tensor:
    """log probability of each member's own argmax action: (E, n)."""
    return torch.log_softmax(logits, dim=-1).amax(-1)


def gaussian_loss_grad(
    mu: torch.Tensor,
    log_std: torch.Tensor,
    acts: torch.Tensor,
    coef: torch.Tensor,
    coef_sum: torch.Tensor,
    grad_log_std: torch.Tensor,
    want_loss: bool,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Gradient of ``-sum_b coef_b log N(a_b; mu_b, std^2)`` for every member.

    Args:
        mu: (E, B, A) means; acts: (E, B, A) targets; coef: (E, B, 1) per-pair coefficients.
        log_std: (E, 1, A); coef_sum: (E, 1, 1), ``coef.sum(1)``.
        grad_log_std: (E, 1, A) buffer that receives d loss / d log_std.
        want_loss: also return the loss per member (E,).

    Returns:
        (d loss / d mu of shape (E, B, A), loss or ``None``).
    """
    neg_inv_var = torch.exp(-2.0 * log_std).neg_()
    diff = acts - mu
    coef_diff = coef * diff
    # sum_b c_b (1 - d^2/var) = sum_b c_b - (1/var) sum_b c_b d^2
    sq = (coef_diff * diff).sum(1, keepdim=True)
    torch.addcmul(coef_sum, neg_inv_var, sq, out=grad_log_std)
    grad_mu = coef_diff.mul_(neg_inv_var)
    loss: torch.Tensor | None = None
    if want_loss:
        # math.log rather than LOG_2PI: TorchScript cannot read module-level floats.
        const = log_std.sum(-1, keepdim=True) + 0.5 * log_std.shape[-1] * math.log(2.0 * math.pi)
        loss = (-0.5 * (neg_inv_var * sq).sum(-1, keepdim=True) + coef_sum * const).view(-1)
    return grad_mu, loss


def categorical_loss_grad(
    logits: torch.Tensor, idx: torch.Tensor, coef: torch.Tensor, want_loss: bool
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Gradient of ``-sum_b coef_b log softmax(logits_b)[idx_b]``: (E, B, C), loss (E,) or None.

    ``idx`` is (E, B, 1) int64, ``coef`` (E, B, 1).
    """
    loss: torch.Tensor | None = None
    if want_loss:
        logp = torch.log_softmax(logits, dim=-1).gather(-1, idx)
        loss = -(coef * logp).sum((1, 2))
    grad = torch.softmax(logits, dim=-1).mul_(coef)
    grad.scatter_add_(-1, idx, -coef)
    return grad, loss
