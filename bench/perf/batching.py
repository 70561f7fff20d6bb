"""What batching BCND fits buys: the cost per fit with 1, 2, 4 and 8 fits in one program.

A suite's BC-family cells are many small independent fits of the same shape (seeds, eps
levels).  ``BCND.fit_many`` trains G of them as one stacked ensemble of G x K members, so a
step is the same ~22 kernel calls on G-times-larger tensors: per-call overhead and the small
layers' products are shared, the large products are not (their FLOPs grow with G).  This
measures, in alternating rounds (the order of G rotates every round, since this machine's speed
drifts), the wall time of one unweighted iteration of G fits at the paper's shapes
(Hopper-shaped synthetic data, N = 50,000, K = 5, batch 128) divided by G, and each G's ratio
to G = 1 within its round.  The runner batches as many cells as the measurement says pays
(:data:`bench.harness.runner.MAX_BATCH`).

Usage: ``bench perf batching [--quick]``; the last line reads
``per-fit cost vs one fit: x2 R2, x4 R4, x8 R8``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from bcnd import BCND, BCNDConfig
from bench.perf.bcnd import synthetic_hopper

SIZES = (1, 2, 4, 8)


def _fit_seconds(obs: np.ndarray, acts: np.ndarray, n_fits: int, epochs: int) -> float:
    space = spaces.Box(-1.0, 1.0, (acts.shape[1],), dtype=np.float32)
    cfg = BCNDConfig(n_iterations=1, epochs=epochs)
    start = time.perf_counter()
    BCND(cfg, space).fit_many([(obs, acts)] * n_fits)
    return time.perf_counter() - start


def run(quick: bool = False, sizes: tuple[int, ...] = SIZES, n_pairs: int = 50_000
        ) -> dict[str, Any]:
    """Measure and print the per-fit cost of each batch size; returns the numbers."""
    torch.set_num_threads(1)
    obs, acts = synthetic_hopper(n_pairs)
    epochs, rounds = (2, 2) if quick else (20, 5)
    for g in sizes:  # warm-up: TorchScript compilation and its specialisation per shape
        _fit_seconds(obs, acts, g, 1)
    per_fit: dict[int, list[float]] = {g: [] for g in sizes}
    for r in range(rounds):
        order = sizes[r % len(sizes):] + sizes[:r % len(sizes)]
        for g in order:
            per_fit[g].append(_fit_seconds(obs, acts, g, epochs) / g)
    base = np.asarray(per_fit[sizes[0]])
    out: dict[str, Any] = {"epochs": epochs, "rounds": rounds, "n_pairs": n_pairs, "sizes": {}}
    print(f"BCND fits batched with fit_many: one unweighted iteration, K=5, N={n_pairs:,}, "
          f"{epochs} epochs, {rounds} rounds (median; range over rounds)")
    for g in sizes:
        ratios = np.asarray(per_fit[g]) / base
        row = {"per_fit_s": float(np.median(per_fit[g])), "ratio": float(np.median(ratios)),
               "ratio_min": float(ratios.min()), "ratio_max": float(ratios.max())}
        out["sizes"][g] = row
        spread = f"{row['ratio_min']:.3f}-{row['ratio_max']:.3f}"
        print(f"  {g} fit{'s' if g > 1 else ' '} batched: {row['per_fit_s']:7.3f} s per fit, "
              f"{row['ratio']:.3f} of one fit alone ({spread})")
    tail = ", ".join(f"x{g} {out['sizes'][g]['ratio']:.3f}" for g in sizes[1:])
    print(f"per-fit cost vs one fit: {tail}")  # the last line, for scripts
    return out
