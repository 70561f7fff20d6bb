"""Measured rates behind ``bench run --dry-run``'s estimates that are not one method's own.

Every figure is from one core of the development machine (2 cores; the other one busy with
another long job, as suites run there), with its source beside it.  Methods keep their own
training rates (``estimate_seconds`` / ``estimate_basis`` of each method class); the
:func:`rate_source` a dry run is made under says whether a method that can measure its rate
on the machine at hand (the BC family) does so.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

from bench.core.errors import InputError
from bench.core.task_names import base_task

#: evaluation env steps/s per task (16 envs, one batched policy call per step, both acting
#: protocols): medians of the published records' ``eval_steps_per_s``
#: (results/published/*/records as of commit 62fe8fe); other tasks take the slowest
EVAL_STEPS_PER_S = {"Hopper-v4": 11_000, "Walker2d-v4": 8_300, "HalfCheetah-v4": 20_000,
                    "Ant-v4": 4_900}
EVAL_STEPS_PER_S_OTHER = 4_900
#: evaluation env steps per episode per task: the published table2 records' medians of
#: ``eval_env_steps`` over 100 episodes (50 per acting protocol; learners fall early on
#: Hopper, Walker2d and Ant); other tasks take their time limit, an upper bound
EVAL_STEPS_PER_EPISODE = {"Hopper-v4": 245, "Walker2d-v4": 225, "HalfCheetah-v4": 1_000,
                          "Ant-v4": 785}
#: dataset collection pairs/s (``bench perf data``, Hopper, commit 62fe8fe: 0.77 of a raw
#: step rate of about 13,000), for datasets the store does not hold yet
BUILD_PAIRS_PER_S = 8_000
#: GAIL's training env-step rate with N environments over one environment, the same 2,048
#: samples per PPO update (``bench perf interaction --quick``, commit ed3e322: 2.12 at 8, 2.68
#: at 16)
SPLIT_SPEEDUP = {1: 1.0, 8: 2.12, 16: 2.68}
#: the split the interaction methods' per-step costs were measured at
MEASURED_SPLIT = 16
REFERENCE_TASK = "Hopper-v4"


def split_slowdown(n_envs: int) -> float:
    """Cost per env step with ``n_envs`` environments relative to the measured split."""
    known = max(k for k in SPLIT_SPEEDUP if k <= max(1, n_envs))
    return SPLIT_SPEEDUP[MEASURED_SPLIT] / SPLIT_SPEEDUP[known]


def env_step_extra_seconds(task: str) -> float:
    """Seconds per env step that ``task`` costs beyond Hopper (negative where cheaper), from
    the evaluation rates (an env step plus a small policy call)."""
    rate = EVAL_STEPS_PER_S.get(base_task(task), EVAL_STEPS_PER_S_OTHER)
    return 1.0 / rate - 1.0 / EVAL_STEPS_PER_S[REFERENCE_TASK]


#: where the dry run's matrix-product rate of the BC family comes from: ``"machine"``, a
#: short probe of the trainer on the machine the dry run runs on, or ``"development"``, the
#: development machine's published fits (a constant, the same on every machine)
RATE_SOURCES = ("machine", "development")
_RATE_SOURCE: ContextVar[str] = ContextVar("rate_source", default="development")


@contextmanager
def rate_source(name: str) -> Iterator[None]:
    """Estimate with the rates of ``name`` (one of :data:`RATE_SOURCES`) inside the block."""
    if name not in RATE_SOURCES:
        raise InputError(f"unknown rate source {name!r}; use one of {', '.join(RATE_SOURCES)}")
    token = _RATE_SOURCE.set(name)
    try:
        yield
    finally:
        _RATE_SOURCE.reset(token)


def current_rate_source() -> str:
    """The rate source estimates are made with now (:func:`rate_source`)."""
    return _RATE_SOURCE.get()


def busy_note() -> str:
    """What a probe's reading means on a busy machine ('' when the load leaves a core)."""
    load, cores = os.getloadavg()[0], os.cpu_count() or 1
    return (f"; the machine was busy (load {load:.1f} on {cores} cores), so this reads low if "
            "the run will have a core to itself" if load > cores - 0.5 else "")


def best_seconds(run: Callable[[], object], repeats: int,
                 warm_up: Callable[[], object] | None = None) -> float:
    """The shortest wall time of ``repeats`` calls of ``run`` after one untimed call of
    ``warm_up`` (compilation, caches, allocator), all on one torch thread, as suites' jobs
    run; the caller's thread count is restored.  The probes behind the machine's rates."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        (warm_up or run)()
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            run()
            best = min(best, time.perf_counter() - start)
        return best
    finally:
        torch.set_num_threads(threads)
