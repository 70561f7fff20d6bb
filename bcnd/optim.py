"""A fused Adam for stacked (E, P) parameters with per-member step sizes.

The arithmetic is torch.optim.Adam's (no weight decay, no amsgrad):
``p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)``. It is elementwise, so members
stay independent; what torch's Adam cannot do on one tensor is give members different learning
rates (``weight_norm="eta_lr"`` gives each fit its own) or let a member sit out a step (a member
whose split ran out of minibatches before the longest split's did) without moving its moments.
"""

from __future__ import annotations

import torch


class StackedAdam:
    """Adam over a flat (E, P) parameter tensor and its (E, P) gradient buffer."""

    def __init__(
        self, params: torch.Tensor, grads: torch.Tensor, betas: tuple[float, float], eps: float
    ) -> None:
        """Bind to ``params``/``grads`` (updated in place) with Adam's ``betas`` and ``eps``."""
        self.params = params
        self.grads = grads
        self.beta1, self.beta2 = float(betas[0]), float(betas[1])
        self.eps = float(eps)
        self.exp_avg = torch.zeros_like(params)
        self.exp_avg_sq = torch.zeros_like(params)

    def reset(self) -> None:
        """Forget the moments (each BCND iteration starts a fresh optimiser)."""
        self.exp_avg.zero_()
        self.exp_avg_sq.zero_()

    def step_scales(
        self, lr: torch.Tensor, steps_before: torch.Tensor, n_steps: int, steps_per_member: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-step, per-member factors for the next ``n_steps`` lockstep steps.

        Member e takes a real step at lockstep index j < ``steps_per_member[e]`` and sits out
        the rest, so its Adam step count after index j is ``steps_before[e] + min(j+1, n_e)``.

        Args:
            lr: (E,) learning rates (float64).
            steps_before: (E,) Adam steps each member took before this block (float64).
            n_steps: lockstep steps in the block.
            steps_per_member: (E,) real steps each member takes in the block (float64).

        Returns:
            ``step_size`` = lr / (1 - b1^t) and ``inv_sqrt_bc2`` = 1 / sqrt(1 - b2^t), each
            (n_steps, E, 1) float32, indexed by lockstep step.
        """
        j = torch.arange(1, n_steps + 1, device=lr.device, dtype=torch.float64)[:, None]
        t = steps_before[None, :] + torch.minimum(j, steps_per_member[None, :])
        t = t.clamp_min(1.0)
        step_size = lr[None, :] / (1.0 - self.beta1**t)
        inv_sqrt_bc2 = torch.rsqrt(1.0 - self.beta2**t)
        return step_size.float().unsqueeze(-1), inv_sqrt_bc2.float().unsqueeze(-1)

    def step(
        self, step_size: torch.Tensor, inv_sqrt_bc2: torch.Tensor, active: torch.Tensor | None = None
    ) -> None:
        """One update from the current gradient buffer.

        Args:
            step_size: (E, 1) lr / (1 - b1^t).
            inv_sqrt_bc2: (E, 1) 1 / sqrt(1 - b2^t).
            active: (E, 1) bool, or ``None`` when every member steps. Inactive members keep
                their parameters and moments unchanged.
        """
        g = self.grads
        if active is None:
            self.exp_avg.lerp_(g, 1.0 - self.beta1)
            self.exp_avg_sq.mul_(self.beta2).addcmul_(g, g, value=1.0 - self.beta2)
            denom = self.exp_avg_sq.sqrt().mul_(inv_sqrt_bc2).add_(self.eps).div_(step_size)
            self.params.addcdiv_(self.exp_avg, denom, value=-1.0)
            return
        exp_avg = torch.lerp(self.exp_avg, g, 1.0 - self.beta1)
        exp_avg_sq = self.exp_avg_sq.mul(self.beta2).addcmul_(g, g, value=1.0 - self.beta2)
        denom = exp_avg_sq.sqrt().mul_(inv_sqrt_bc2).add_(self.eps).div_(step_size)
        new_params = torch.addcdiv(self.params, exp_avg, denom, value=-1.0)
        self.exp_avg.copy_(torch.where(active, exp_avg, self.exp_avg))
        self.exp_avg_sq.copy_(torch.where(active, exp_avg_sq, self.exp_avg_sq))
        self.params.copy_(torch.where(active, new_params, self.params))
