"""Observation standardisation, fitted on a dataset and stored with the policy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Below this std a feature is treated as constant: dividing by it would blow up noise.
MIN_STD = 1e-6


@dataclass(frozen=True)
class ObsStandardizer:
    """x -> (x - mean) / std per feature; the identity when built with ``enabled=False``.

    Attributes:
        mean: per-feature mean (float64).
        std: per-feature std, with near-constant features set to 1 (float64).
    """

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, obs: np.ndarray, enabled: bool = True) -> ObsStandardizer:
        """Statistics of ``obs`` (n, d); zeros/ones when ``enabled`` is False."""
        dim = obs.shape[1]
        if not enabled:
            return cls(mean=np.zeros(dim), std=np.ones(dim))
        mean = obs.mean(axis=0)
        std = obs.std(axis=0)
        std = np.where(std < MIN_STD, 1.0, std)
        return cls(mean=mean.astype(np.float64), std=std.astype(np.float64))

    def apply(self, obs: np.ndarray) -> np.ndarray:
        """Standardised float32 copy of ``obs``."""
        return ((obs - self.mean) / self.std).astype(np.float32)
