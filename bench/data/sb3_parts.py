"""What the PPO experts and the interaction baselines share about SB3 policies.

* :data:`ACTIVATIONS`: the activation names configs use, as torch modules.
* :func:`vec_normalize_obs`: VecNormalize's observation transform with frozen statistics,
  ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` computed in float64 and
  returned as float32, as SB3 feeds its policies.
"""

from __future__ import annotations

import numpy as np
import torch

ACTIVATIONS: dict[str, type[torch.nn.Module]] = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}
OBS_CLIP = 10.0  # VecNormalize's default clip_obs
OBS_EPS = 1e-8  # VecNormalize's default epsilon


def vec_normalize_obs(obs: np.ndarray, mean: np.ndarray | None, var: np.ndarray | None,
                      clip_obs: float = OBS_CLIP, epsilon: float = OBS_EPS) -> np.ndarray:
    """Observations as a policy trained under ``VecNormalize`` saw them (identity without
    statistics)."""
    if mean is None:
        return np.asarray(obs).astype(np.float32)
    out = (np.asarray(obs, np.float64) - mean) / np.sqrt(var + epsilon)
    return np.clip(out, -clip_obs, clip_obs).astype(np.float32)
