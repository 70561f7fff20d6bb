"""A fused Adam over the flat parameter buffer of a stacked ensemble.

The arithmetic is torch.optim.Adam's (no weight decay, no amsgrad):
``p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)``, with the same operation
order as its single-tensor CPU implementation. It is elementwise, so members
stay independent. It exists because torch's Adam cannot give the members of one tensor
different step sizes (``weight_norm="eta_lr"`` gives each fit its own learning rate) or let a
member sit out a step (a member whose split ran out of minibatches before the longest split's
did) without moving its moments and step count.

Two paths: when every member shares lr and step count (the common case) one fused kernel,
``torch._fused_adam_`` (what ``torch.optim.Adam(fused=True)`` calls), updates the whole buffer
in a single pass; otherwise per-member (E,) step sizes are expanded to the buffer with the
ensemble's member-of-element index and applied with ordinary tensor ops. Both give the same
numbers (the fused kernel follows the same formula; checked in the tests).
"""

from __future__ import annotations

import torch


class StackedAdam:
    """Adam over a flat parameter buffer and its gradient buffer of the same layout.

    Attributes:
        exp_avg, exp_avg_sq: Adam's moments, same layout as ``params``.
        fused_step: the fused kernel's step counter (0-d float tensor) since :meth:`reset`.
        has_fused: whether ``torch._fused_adam_`` runs on this device (else the tensor path).
    """

    def __init__(
        self,
        params: torch.Tensor,
        grads: torch.Tensor,
        member_of_element: torch.Tensor,
        betas: tuple[float, float],
        eps: float,
    ) -> None:
        """Bind to ``params``/``grads`` (updated in place).

        Args:
            params: flat parameter buffer.
            grads: flat gradient buffer, same shape.
            member_of_element: int64 member index of each buffer entry.
            betas: Adam's (beta1, beta2).
            eps: Adam's epsilon.
        """
        self.params = params
        self.grads = grads
        self.member_of_element = member_of_element
        self.beta1, self.beta2 = float(betas[0]), float(betas[1])
        self.eps = float(eps)
        self.exp_avg = torch.zeros_like(params)
        self.exp_avg_sq = torch.zeros_like(params)
        self.fused_step = torch.zeros((), device=params.device)
        self.has_fused = _fused_adam_works(params.device)

    def fused_lists(self) -> tuple[list[torch.Tensor], ...]:
        """([params], [grads], [exp_avg], [exp_avg_sq], [fused_step]) for ``_fused_adam_``."""
        return [self.params], [self.grads], [self.exp_avg], [self.exp_avg_sq], [self.fused_step]

    def reset(self) -> None:
        """Forget the moments (each BCND iteration starts a fresh optimiser)."""
        self.exp_avg.zero_()
        self.exp_avg_sq.zero_()
        self.fused_step.zero_()

    def shared_step(self, lr: float, t: int) -> None:
        """One update with a learning rate and step count t shared by every member.

        Steps must be numbered 1, 2, ... since the last :meth:`reset`, one call per t.
        """
        if self.has_fused:
            self.fused_step.add_(1.0)
            fused_adam(*self.fused_lists(), lr, self.beta1, self.beta2, self.eps)
            return
        step_size, sqrt_bc2 = self.scales(lr, t)
        self.step(step_size, sqrt_bc2)

    def scales(self, lr: float, t: int) -> tuple[float, float]:
        """(lr / (1 - b1^t), sqrt(1 - b2^t)) for a shared learning rate and step count t."""
        return lr / (1.0 - self.beta1**t), (1.0 - self.beta2**t) ** 0.5

    def member_scales(
        self,
        lr: torch.Tensor,
        steps_before: torch.Tensor,
        n_steps: int,
        steps_per_member: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-member factors for a block of ``n_steps`` lockstep steps.

        Member e takes a real step at lockstep index j < ``steps_per_member[e]`` and sits out
        the rest, so its Adam step count after index j is ``steps_before[e] + min(j+1, n_e)``.

        Args:
            lr: (E,) learning rates (float64).
            steps_before: (E,) Adam steps each member took before this block (float64).
            n_steps: lockstep steps in the block.
            steps_per_member: (E,) real steps each member takes in the block (float64).

        Returns:
            (lr / (1 - b1^t), sqrt(1 - b2^t)), each (n_steps, E) float32.
        """
        j = torch.arange(1, n_steps + 1, device=lr.device, dtype=torch.float64)[:, None]
        t = (steps_before[None, :] + torch.minimum(j, steps_per_member[None, :])).clamp_min(1.0)
        step_size = lr[None, :] / (1.0 - self.beta1**t)
        sqrt_bc2 = torch.sqrt(1.0 - self.beta2**t)
        return step_size.float(), sqrt_bc2.float()

    def step(
        self,
        step_size: float | torch.Tensor,
        sqrt_bc2: float | torch.Tensor,
        active: torch.Tensor | None = None,
    ) -> None:
        """One update from the current gradient buffer.

        Args:
            step_size: lr / (1 - b1^t), a float or an (E,) tensor.
            sqrt_bc2: sqrt(1 - b2^t), a float or an (E,) tensor.
            active: (E,) bool, or ``None`` when every member steps. Inactive members keep
                their parameters and moments unchanged.
        """
        g = self.grads
        if isinstance(step_size, torch.Tensor):
            step_size = step_size.index_select(0, self.member_of_element)
            sqrt_bc2 = sqrt_bc2.index_select(0, self.member_of_element)
        if active is None:
            self.exp_avg.lerp_(g, 1.0 - self.beta1)
            self.exp_avg_sq.mul_(self.beta2).addcmul_(g, g, value=1.0 - self.beta2)
            denom = self.exp_avg_sq.sqrt().div_(sqrt_bc2).add_(self.eps)
            if isinstance(step_size, torch.Tensor):
                self.params.addcdiv_(self.exp_avg, denom.div_(step_size), value=-1.0)
            else:
                self.params.addcdiv_(self.exp_avg, denom, value=-step_size)
            return
        keep = active.index_select(0, self.member_of_element)
        exp_avg = torch.lerp(self.exp_avg, g, 1.0 - self.beta1)
        exp_avg_sq = self.exp_avg_sq.mul(self.beta2).addcmul_(g, g, value=1.0 - self.beta2)
        denom = exp_avg_sq.sqrt().div_(sqrt_bc2).add_(self.eps).div_(step_size)
        new_params = torch.addcdiv(self.params, exp_avg, denom, value=-1.0)
        self.exp_avg.copy_(torch.where(keep, exp_avg, self.exp_avg))
        self.exp_avg_sq.copy_(torch.where(keep, exp_avg_sq, self.exp_avg_sq))
        self.params.copy_(torch.where(keep, new_params, self.params))


def fused_adam(
    params: list[torch.Tensor],
    grads: list[torch.Tensor],
    exp_avg: list[torch.Tensor],
    exp_avg_sq: list[torch.Tensor],
    steps: list[torch.Tensor],
    lr: float,
    beta1: float,
    beta2: float,
    eps: float,
) -> None:
    """One ``torch._fused_adam_`` update in place (no weight decay, no amsgrad).

    TorchScript-compatible (:mod:`bcnd.program` compiles it). The lists must come from the
    caller: TorchScript drops the op as dead code when they are built inside a scripted
    function (torch 2.13), missing that their elements alias its inputs.
    """
    torch._fused_adam_(
        params,
        grads,
        exp_avg,
        exp_avg_sq,
        [],
        steps,
        lr=lr,
        beta1=beta1,
        beta2=beta2,
        weight_decay=0.0,
        eps=eps,
        amsgrad=False,
        maximize=False,
    )


def _fused_adam_works(device: torch.device) -> bool:
    # A private op whose device coverage varies across torch versions (CPU since 2.4): probe it.
    if not hasattr(torch, "_fused_adam_"):
        return False
    try:
        t = [[torch.zeros(1, device=device)] for _ in range(4)]
        fused_adam(*t, [torch.ones((), device=device)], 1e-3, 0.9, 0.999, 1e-8)
    except (RuntimeError, NotImplementedError, TypeError):
        return False
    return True
