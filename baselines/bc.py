"""BC-Single, BC-Ensemble and BCND: one batched trainer (``bcnd``), three configurations.

All three see state-action pairs only.  Several cells of the same variant are trained as
one batched program (``fit_many``), which is how suites call them.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, ClassVar

import numpy as np

from bcnd import BCND, BCNDConfig
from bcnd.networks import train_flops_per_sample
from bench.harness import curves
from bench.harness.cost_rates import best_seconds, busy_note, current_rate_source
from bench.harness.methods import FitResult, Info, Method, MethodInput, register_method
from bench.harness.suites import Cell, Profile

#: for dry-run estimates only: matrix-product FLOP/s of whole paper-scale fits (fits batched 3
#: at a time, evaluation excluded) on one core of the development machine, counted as
#: :func:`train_flops_per_sample` x member-samples / fit wall time.  The 72 published table2
#: records (results/published/table2-paper, run with the other core busy; rate set in commit
#: 62fe8fe) ran 40-62 GFLOP/s, median 58: Hopper 57-61, HalfCheetah 57-60, Ant 41-62,
#: Walker2d 40-58.  Counting FLOPs rather than samples carries
#: the rate across observation and action widths (Ant's first layer is 2.5x Hopper's).
TRAIN_FLOPS_PER_S = 58e9
#: whole fits' FLOP/s over :func:`probe_train_flops`'s, on one machine: the 27 fig2-paper
#: records of Hopper eps 0.3-0.5 (2-core AMD EPYC, torch AVX2, the other core busy) ran a
#: median 20.4 GFLOP/s where the probe, the other core busy as well, measured 28.1-28.8 in
#: three runs (what the probe leaves out: a fit's data set-up, its iterations' reweighting,
#: the batching of 4 fits).  One machine's factor: elsewhere the dry run's figure is a guide
FIT_OVER_PROBE = 0.72
#: the probe's problem: Hopper's widths, the paper configuration's networks and K
PROBE_PAIRS, PROBE_EPOCHS, PROBE_IO = 20_000, 5, (11, 3)


@functools.cache
def probe_train_flops() -> float:
    """Matrix-product FLOP/s of the ``bcnd`` trainer on this machine now: the best of 3
    one-iteration fits (K = 5, :data:`PROBE_EPOCHS` epochs of :data:`PROBE_PAIRS` synthetic
    Hopper-shaped pairs; about 1 s in all) after a warm-up fit, set-up included, on one
    torch thread, as suites' jobs run (:func:`~bench.harness.cost_rates.best_seconds`)."""
    from gymnasium import spaces

    rng = np.random.default_rng(0)
    obs = rng.standard_normal((PROBE_PAIRS, PROBE_IO[0])).astype(np.float32)
    acts = rng.uniform(-1.0, 1.0, (PROBE_PAIRS, PROBE_IO[1])).astype(np.float32)
    space = spaces.Box(-1.0, 1.0, (PROBE_IO[1],), dtype=np.float32)
    cfg = dataclasses.replace(BCNDConfig(), n_iterations=1, epochs=PROBE_EPOCHS, device="cpu")
    seconds = best_seconds(
        lambda: BCND(cfg, space).fit(obs, acts), repeats=3,
        warm_up=lambda: BCND(dataclasses.replace(cfg, epochs=1), space).fit(obs, acts))
    flops = member_samples(cfg, PROBE_PAIRS) * train_flops_per_sample(
        (PROBE_IO[0], *cfg.hidden_sizes, PROBE_IO[1]))
    return flops / seconds


def train_flops_per_s() -> tuple[float, str]:
    """The FLOP/s BC-family estimates divide by, and where it comes from, under the current
    :func:`~bench.harness.cost_rates.rate_source`."""
    if current_rate_source() == "machine":
        probe = probe_train_flops()
        return probe * FIT_OVER_PROBE, (
            f"{probe * FIT_OVER_PROBE / 1e9:.0f} GFLOP/s of matrix products, this machine now "
            f"(a 1 s probe of the trainer, {probe / 1e9:.0f} GFLOP/s, x {FIT_OVER_PROBE}, the "
            f"ratio of published fits to the probe; the development machine's fits ran "
            f"{TRAIN_FLOPS_PER_S / 1e9:.0f}{busy_note()})")
    return TRAIN_FLOPS_PER_S, (f"{TRAIN_FLOPS_PER_S / 1e9:.0f} GFLOP/s of matrix products "
                               "(the development machine's published table2 fit walls)")


def _layer_sizes(cfg: BCNDConfig, task: str) -> tuple[int, ...]:
    return (*io_widths(task)[:1], *cfg.hidden_sizes, io_widths(task)[1])


@functools.cache
def io_widths(task: str) -> tuple[int, int]:
    """(observation width, network outputs) of a task (its spaces build an env: cached)."""
    from bench.data.tasks import get_task

    obs_space, act_space = get_task(task).spaces()
    n_out = int(act_space.n) if hasattr(act_space, "n") else int(np.prod(act_space.shape))
    return int(np.prod(obs_space.shape)), n_out


def pairs_of(cell: Cell) -> int:
    """Pairs a cell trains on (all levels of pooled data)."""
    return cell.dataset.total_pairs


def member_samples(cfg: BCNDConfig, n_pairs: float) -> float:
    """Member-sample updates of one fit: every trained member sees its share every epoch."""
    per_member = n_pairs / cfg.n_trained if cfg.split == "disjoint" else n_pairs
    return cfg.n_trained * per_member * cfg.passes * cfg.n_iterations


class BCFamily(Method):
    """Shared adapter of the ``bcnd`` trainer: the profile sets the epochs, the cell's seed
    seeds the fit; ``preset`` picks the configuration, ``training_pairs`` the data."""

    needs: ClassVar[frozenset[str]] = frozenset({Info.PAIRS})
    Config: ClassVar[type] = BCNDConfig
    supports_batched_fits: ClassVar[bool] = True
    preset: ClassVar[str] = "paper"
    added_config_fields: ClassVar[dict[str, Any]] = {
        "acting": "ensemble",  # a record without it acted with the members' mixture
        "epoch_over": "split",  # a record without it took one pass over D^k per epoch
    }

    @classmethod
    def default_config(cls) -> BCNDConfig:
        if cls.preset == "bc_single":
            return BCNDConfig.bc_single()
        if cls.preset == "bc_ensemble":
            return BCNDConfig.bc_ensemble()
        return BCNDConfig()

    @classmethod
    def configure(cls, profile: Profile, overrides: dict[str, Any]) -> BCNDConfig:
        cfg = dataclasses.replace(cls.default_config(), epochs=profile.epochs)
        return dataclasses.replace(cfg, **overrides) if overrides else cfg

    def __init__(self, config: BCNDConfig | None = None) -> None:
        super().__init__(config if config is not None else self.default_config())

    @classmethod
    def estimate_seconds(cls, profile: Profile, cell: Cell) -> float:
        """Member-samples x FLOPs per sample at :func:`train_flops_per_s`."""
        cfg = cls.configure(profile, dict(cell.overrides))
        flops = member_samples(cfg, cls.estimated_pairs(cell)) * train_flops_per_sample(
            _layer_sizes(cfg, cell.task))
        return flops / train_flops_per_s()[0]

    @classmethod
    def curve_points(cls, profile: Profile, cell: Cell) -> int:
        """One point per iteration when there are several (BCND), else none."""
        n = cls.configure(profile, dict(cell.overrides)).n_iterations
        return n if n > 1 else 0

    @classmethod
    def estimate_basis(cls) -> str:
        return train_flops_per_s()[1]

    @classmethod
    def estimated_pairs(cls, cell: Cell) -> float:
        """Pairs :meth:`training_pairs` will return for ``cell`` (for cost estimates)."""
        return pairs_of(cell)

    def training_pairs(self, data: MethodInput) -> tuple[np.ndarray, np.ndarray]:
        """The (observations, actions) this method clones; subclasses may select a subset."""
        return data.observations, data.actions

    def fit(self, data: MethodInput) -> FitResult:
        """Fit one cell (see :meth:`fit_many`)."""
        return self.fit_many([data])[0]

    def fit_many(self, datas: list[MethodInput]) -> list[FitResult]:
        """Fit several cells as one batched program, each on its own training pairs."""
        subsets = [self.training_pairs(d) for d in datas]
        trainer = BCND(self.config, action_space=datas[0].action_space)
        n_iter = self.config.n_iterations

        def score_iteration(it: int, current: list) -> None:
            if n_iter == 1:  # one iteration: the curve would repeat the final score
                return
            # the curve of a BC-family fit: its ensemble after each of the M iterations
            for g, policy in enumerate(current):
                curves.checkpoint(lambda p=policy: p, it, n_iter, fit_index=g,
                                  unit="iterations", final=it == n_iter)

        policies = trainer.fit_many(subsets, seeds=[d.seed for d in datas],
                                    on_policies=score_iteration)
        return [FitResult(p, grad_steps=p.total_member_grad_steps,
                          info={"training_pairs": int(len(obs)), "pairs": int(len(d.actions)),
                                "iterations": [dataclasses.asdict(s) for s in p.training_stats]})
                for p, (obs, _), d in zip(policies, subsets, datas)]


@register_method
class BCSingle(BCFamily):
    name = "bc-single"
    description = "plain BC: one Gaussian/softmax policy trained on all of D"
    preset = "bc_single"


@register_method
class BCEnsemble(BCFamily):
    name = "bc-ensemble"
    description = "K=5 BC policies, each on all of D from its own initialisation"
    preset = "bc_ensemble"


@register_method
class BCNDMethod(BCFamily):
    name = "bcnd"
    description = "BCND (Sasaki & Yamashina 2021): K=5, M=5, weights pi_old(a|s) * eta"
    preset = "paper"
