"""The typed bundles the scripted epoch (:func:`bcnd.program.epoch_shared`) takes.

TorchScript reads a NamedTuple's field types from its annotations at compile time and cannot
resolve postponed (string) annotations, so this module alone does without
``from __future__ import annotations`` and spells ``Optional`` out.
"""

from typing import NamedTuple, Optional

import torch


class EpochBatches(NamedTuple):
    """An epoch's minibatches, stacked per step along dim 0 (``_epoch_batches``' output):
    observations (S, E, B, d), actions, the pair coefficients (S, E, B, 1) and their sums."""

    obs: torch.Tensor
    acts: torch.Tensor
    coef: torch.Tensor
    coef_sum: torch.Tensor


class Ensemble(NamedTuple):
    """The stacked members' layers and gradient buffers (views of one flat buffer each);
    ``log_std`` / ``grad_log_std`` are the Gaussian head's, ``None`` for a softmax head."""

    weights: list[torch.Tensor]
    biases: list[torch.Tensor]
    grad_weights: list[torch.Tensor]
    grad_biases: list[torch.Tensor]
    log_std: Optional[torch.Tensor]  # noqa: UP045
    grad_log_std: Optional[torch.Tensor]  # noqa: UP045


class AdamState(NamedTuple):
    """The fused Adam's one-element lists (:meth:`bcnd.optim.StackedAdam.fused_lists`: the
    buffer, its gradient, the two moments, the 0-d step counter) and its hyper-parameters.
    See :func:`bcnd.optim.fused_adam` for why the lists come from the caller."""

    params: list[torch.Tensor]
    grads: list[torch.Tensor]
    exp_avg: list[torch.Tensor]
    exp_avg_sq: list[torch.Tensor]
    step: list[torch.Tensor]
    lr: float
    beta1: float
    beta2: float
    eps: float
