"""Per-iteration training statistics reported to callbacks and kept with the policy."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class IterationStats:
    """What one BCND iteration did, for one fit.

    Attributes:
        iteration: 1-based iteration index (1 is plain BC with R = 1).
        loss: mean over the final epoch's minibatches of the weighted loss
            -(1/B) sum_b w_b log pi_k(a_b|s_b), averaged over the fit's members.
        weight_mean: mean over D of the pair weights used in this iteration (1 in iteration 1).
            These are the weights before any minibatch normalisation: R * eta for
            ``weight_norm="eta"``, the raw mixture density R otherwise.
        weight_max: their maximum.
        ess: effective-sample-size fraction (sum w)^2 / (n sum w^2) of those weights, in (0, 1].
        wall_s: wall-clock seconds of the iteration (weight computation included). Fits batched
            by ``fit_many`` share one program, so they report the same shared time.
        grad_steps: optimiser steps each member took in the iteration (the largest split's
            member; all members step in lockstep, a member with a shorter split sits out the
            last step of an epoch).
        member_grad_steps: optimiser steps summed over the fit's members.
        fit_index: position of the fit in ``fit_many``'s list (0 for ``fit``).
        lr_scale: factor applied to the base learning rate (eta_bar for ``"eta_lr"``, else 1).
    """

    iteration: int
    loss: float
    weight_mean: float
    weight_max: float
    ess: float
    wall_s: float
    grad_steps: int
    member_grad_steps: int = 0
    fit_index: int = 0
    lr_scale: float = 1.0

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> IterationStats:
        """Inverse of :meth:`to_dict`."""
        return cls(**data)
