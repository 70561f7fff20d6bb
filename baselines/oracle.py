"""BC-Clean: the oracle that knows which demonstration actions were noise.

Plain BC (BC-Single's configuration of the ``bcnd`` trainer) fitted only on the pairs whose
action the expert produced, i.e. ``noise_flags`` is False.  It shows what a BC learner gets
from filtering the noisy pairs out perfectly: the same demonstrations, fewer pairs.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np

from bcnd import BCND, BCNDConfig
from bench.methods import FitResult, Info, Method, MethodInput, register_method


def clean_pairs(data: MethodInput) -> tuple[np.ndarray, np.ndarray]:
    """(observations, actions) of the pairs the non-optimal policy did not produce.

    Raises:
        ValueError: when every pair is noisy (e.g. eps = 1), so there is nothing to clone.
    """
    clean = ~np.asarray(data.noise_flags, bool)
    if not clean.any():
        raise ValueError(f"bc-clean has no clean pair to train on: all {clean.size} actions "
                         "came from the non-optimal policy (eps = 1?)")
    return data.observations[clean], data.actions[clean]


@register_method
class BCClean(Method):
    """BC-Single on the clean pairs only (an oracle: it reads the noise flags)."""

    name = "bc-clean"
    description = "oracle: plain BC trained only on the pairs the expert produced (noise flags)"
    kind: ClassVar[str] = "oracle"
    needs: ClassVar[frozenset[str]] = frozenset({Info.PAIRS, Info.NOISE_FLAGS})
    Config: ClassVar[type] = BCNDConfig
    supports_batched_fits: ClassVar[bool] = True

    @classmethod
    def configure(cls, profile: Any, overrides: dict[str, Any]) -> BCNDConfig:
        """BC-Single's config with the profile's epochs, then the cell's overrides."""
        cfg = dataclasses.replace(BCNDConfig.bc_single(), epochs=profile.epochs)
        return dataclasses.replace(cfg, **overrides) if overrides else cfg

    def __init__(self, config: BCNDConfig | None = None) -> None:
        super().__init__(config if config is not None else BCNDConfig.bc_single())

    @classmethod
    def estimate_seconds(cls, profile: Any, cell: Any) -> float:
        from baselines.bc import MEMBER_SAMPLES_PER_S, member_samples, pairs_of

        clean = pairs_of(cell) * (1.0 - (cell.eps if cell.eps is not None else 0.5))
        return member_samples(cls.configure(profile, dict(cell.overrides)),
                              clean) / MEMBER_SAMPLES_PER_S

    def fit(self, data: MethodInput) -> FitResult:
        """Fit one cell (see :meth:`fit_many`)."""
        return self.fit_many([data])[0]

    def fit_many(self, datas: list[MethodInput]) -> list[FitResult]:
        """Fit several cells as one batched program, each on its own clean pairs."""
        subsets = [clean_pairs(d) for d in datas]
        trainer = BCND(self.config, action_space=datas[0].action_space)
        policies = trainer.fit_many(subsets, seeds=[d.seed for d in datas])
        return [FitResult(p, grad_steps=p.total_member_grad_steps,
                          info={"clean_pairs": int(len(obs)), "pairs": int(len(d.actions)),
                                "iterations": [dataclasses.asdict(s) for s in p.training_stats]})
                for p, (obs, _), d in zip(policies, subsets, datas)]
