"""Flushing float32 subnormals to zero while a fit runs (``BCNDConfig.flush_denormals``).

From iteration 2 on, pairs far from the old ensemble's modes get weights R(s,a) below float32's
smallest normal number (1.2e-38), and the gradients they feed are subnormal too. x86 cores
compute with subnormals through a slow microcode path: one paper-scale iteration on Hopper-shaped
data took 149 s with them against 35-50 s without (``bench perf bcnd`` prints per-iteration
times). Flushing (the CPU's FTZ/DAZ modes, set by ``torch.set_flush_denormal``) replaces those
values by zero. That changes nothing float32 could resolve as long as the minibatch also holds
a pair of ordinary weight (above about 1e-30): a subnormal term is then below float32's
relative precision (6e-8) of the sum it is added to.

``torch.set_flush_denormal`` sets the mode of the calling thread, which runs every op when torch
uses one thread (as the benchmark does); with more threads, worker threads keep their own mode.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch


def flushing_subnormals() -> bool:
    """Whether this thread currently flushes float32 subnormals to zero."""
    # 2**-140 is subnormal in float32; with DAZ/FTZ on, it reads back (or multiplies) to zero.
    probe = torch.tensor([2.0**-140], dtype=torch.float32)
    return bool((probe * 1.0)[0] == 0.0)


@contextmanager
def subnormals_flushed(enabled: bool) -> Iterator[None]:
    """Flush subnormals inside the block (if ``enabled``), then restore the previous mode."""
    if not enabled or flushing_subnormals():
        yield
        return
    if not torch.set_flush_denormal(True):  # a CPU without the SSE3 modes: nothing to do
        yield
        return
    try:
        yield
    finally:
        torch.set_flush_denormal(False)
