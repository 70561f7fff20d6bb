"""BC-Clean: the oracle that knows which demonstration actions were noise.

Plain BC (BC-Single's configuration of the ``bcnd`` trainer) fitted only on the pairs whose
action the expert produced, i.e. ``noise_flags`` is False.  It shows what a BC learner gets
from filtering the noisy pairs out perfectly: the same demonstrations, fewer pairs.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from baselines.bc import BCFamily, pairs_of
from bench.harness.methods import Info, MethodInput, register_method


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
class BCClean(BCFamily):
    """BC-Single on the clean pairs only (an oracle: it reads the noise flags)."""

    name = "bc-clean"
    description = "oracle: plain BC trained only on the pairs the expert produced (noise flags)"
    kind: ClassVar[str] = "oracle"
    needs: ClassVar[frozenset[str]] = frozenset({Info.PAIRS, Info.NOISE_FLAGS})
    preset = "bc_single"

    @classmethod
    def estimated_pairs(cls, cell: Any) -> float:
        """The expected clean share: 1 - eps, averaged over the levels of pooled data."""
        return pairs_of(cell) * (1.0 - cell.dataset.mean_eps)

    def training_pairs(self, data: MethodInput) -> tuple[np.ndarray, np.ndarray]:
        """Only the clean pairs (see :func:`clean_pairs`)."""
        return clean_pairs(data)
