"""One epoch of minibatch steps of the stacked ensemble, as a TorchScript program.

At batch 128 on one CPU core a training step is about 25 ATen calls on small tensors, and the
Python interpreter between them is a measurable share of the step: run from Python, an epoch
of steps took 1.10x as long as the same calls run from TorchScript (median of 30 paired
measurements, interquartile range 1.09-1.13; K=5, Hopper shapes). So the common case, every
member sharing the learning rate and step count with the fused Adam available, runs each
epoch's whole loop of steps inside one scripted call. The rest of the step's time is in the
kernels themselves: MKL's bmm (about 60%), tanh and its backward, and the fused Adam.

The scripted function and the Python fallback are the same source: :func:`epoch_shared` is
ordinary Python that TorchScript can compile, built from the functions the Python path uses
(:func:`bcnd.networks.mlp_forward_train`, :func:`bcnd.networks.mlp_backward`, the heads of
:mod:`bcnd.distributions`). The arithmetic and its order are identical, so both give the same
numbers (the tests compare them bit for bit). ``BCNDConfig(program="eager")`` runs
:func:`epoch_shared` as plain Python, as does a failed compilation and any non-CPU device: with
this CPU build of torch TorchScript fuses no ops, so it runs exactly the ATen calls eager runs,
while on CUDA its GPU fuser could merge elementwise chains with different rounding (CUDA is
untested here). Steps whose members differ in step count or learning rate run from the
trainer's Python loop, which shares :func:`train_step`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import torch

from bcnd.bundles import AdamState, Ensemble, EpochBatches
from bcnd.distributions import categorical_loss_grad, gaussian_loss_grad
from bcnd.networks import mlp_backward, mlp_forward_train
from bcnd.optim import fused_adam


def train_step(
    x: torch.Tensor,
    acts: torch.Tensor,
    coef: torch.Tensor,
    coef_sum: torch.Tensor,
    weights: list[torch.Tensor],
    biases: list[torch.Tensor],
    grad_weights: list[torch.Tensor],
    grad_biases: list[torch.Tensor],
    log_std: torch.Tensor | None,
    grad_log_std: torch.Tensor | None,
    tanh: bool,
    want_loss: bool,
) -> torch.Tensor | None:
    """Forward, head gradient and backward of one minibatch for every member.

    Writes every gradient into the ensemble's gradient buffer (``grad_weights``,
    ``grad_biases`` and, for a Gaussian head, ``grad_log_std``). ``log_std`` is ``None`` for a
    Discrete (softmax) head, whose ``acts`` are (E, B, 1) int64 indices.

    Returns:
        The per-member loss (E,) if ``want_loss``, else ``None``.
    """
    hidden, out = mlp_forward_train(weights, biases, x, tanh)
    if log_std is not None and grad_log_std is not None:
        grad_out, loss = gaussian_loss_grad(
            out, log_std, acts, coef, coef_sum, grad_log_std, want_loss
        )
    else:
        grad_out, loss = categorical_loss_grad(out, acts, coef, want_loss)
    mlp_backward(weights, grad_weights, grad_biases, x, hidden, grad_out, tanh)
    return loss


def epoch_shared(
    batches: EpochBatches,
    net: Ensemble,
    adam: AdamState,
    tanh: bool,
    want_loss: bool,
    loss_sum: torch.Tensor,
) -> None:
    """All lockstep steps of one epoch, each followed by one fused Adam update of the buffer.

    The step counter ``adam.step[0]`` is incremented here. When ``want_loss``, each step's
    per-member loss is added to ``loss_sum`` (E,).
    """
    # Per-step views taken in one call each, and a tensor 1 for the step counter: indexing and
    # wrapping a Python scalar cost a few microseconds per call, in a step of about 600.
    steps = zip(batches.obs.unbind(0), batches.acts.unbind(0), batches.coef.unbind(0),
                batches.coef_sum.unbind(0))
    one = torch.ones_like(adam.step[0])
    for x, a, c, c_sum in steps:
        loss = train_step(
            x,
            a,
            c,
            c_sum,
            net.weights,
            net.biases,
            net.grad_weights,
            net.grad_biases,
            net.log_std,
            net.grad_log_std,
            tanh,
            want_loss,
        )
        adam.step[0].add_(one)
        fused_adam(adam.params, adam.grads, adam.exp_avg, adam.exp_avg_sq, adam.step, adam.lr,
                   adam.beta1, adam.beta2, adam.eps)
        if loss is not None:
            loss_sum.add_(loss)


_SCRIPTED: dict[str, Any] = {}


def scripted_epoch_shared() -> Callable[..., None] | None:
    """:func:`epoch_shared` compiled by TorchScript (once per process), or ``None`` if it fails.

    A failure (a torch build without TorchScript, a future torch that drops it) is warned
    about once and the caller falls back to the Python function. Why not ``torch.compile``:
    inductor needs a C++ compiler at run time (our CI machines have only Python and pip) and
    was no faster here, since the step's time is in MKL's bmm and the calls between them.
    """
    if "fn" not in _SCRIPTED:
        try:
            with warnings.catch_warnings():
                # torch 2.10+ marks torch.jit.script deprecated; torch is pinned, and the
                # fallback below keeps a future torch without it working.
                warnings.simplefilter("ignore", DeprecationWarning)
                _SCRIPTED["fn"] = torch.jit.script(epoch_shared)
        except Exception as exc:  # noqa: BLE001 - any compile failure means "use Python"
            warnings.warn(
                f"TorchScript could not compile the BCND epoch ({type(exc).__name__}: {exc}); "
                "using the Python loop (same results, slower)",
                RuntimeWarning,
                stacklevel=2,
            )
            _SCRIPTED["fn"] = None
    return _SCRIPTED["fn"]
