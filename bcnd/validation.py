"""Input checks with one-line ValueErrors, shared by training and inference."""

from __future__ import annotations

from typing import Any

import numpy as np

from bcnd.spaces import ActionSpec

# Relative tolerance on Box bounds: float32 round trips of bound values must still pass.
BOUND_TOLERANCE = 1e-5


def check_observations(obs: Any, obs_dim: int | None = None, what: str = "obs") -> np.ndarray:
    """Return ``obs`` as a finite float64 array of shape (n, obs_dim).

    Args:
        obs: array-like of shape (n, d); a single observation must be passed as (1, d).
        obs_dim: the expected d, or ``None`` to accept any d >= 1.
        what: the name used in error messages.
    """
    arr = _as_numeric(obs, what)
    if arr.ndim != 2:
        raise ValueError(f"{what} must be 2-D (n, obs_dim), got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"{what} is empty (shape {arr.shape})")
    if obs_dim is not None and arr.shape[1] != obs_dim:
        raise ValueError(f"{what} has {arr.shape[1]} features, expected {obs_dim}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} contains NaN or inf")
    return arr.astype(np.float64, copy=False)


def check_actions(
    acts: Any, spec: ActionSpec, n: int | None = None, what: str = "acts"
) -> np.ndarray:
    """Return actions in the head's form, checked against the action space.

    Box actions come back as float64 (n, dim); (n,) is accepted when dim == 1. Discrete actions
    come back as int64 indices in [0, n_actions) (gymnasium's ``start`` subtracted); (n,) and
    (n, 1) are accepted, and float arrays holding integral values are too.
    """
    arr = _as_numeric(acts, what)
    if arr.ndim == 0 or arr.shape[0] == 0:
        raise ValueError(f"{what} is empty (shape {arr.shape})")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{what} has {arr.shape[0]} rows but obs has {n}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} contains NaN or inf")
    if spec.is_box:
        return _check_box(arr, spec, what)
    return _check_discrete(arr, spec, what)


def check_dataset(
    obs: Any, acts: Any, spec: ActionSpec, min_pairs: int = 1, what: str = ""
) -> tuple[np.ndarray, np.ndarray]:
    """Check one demonstration set; returns (obs float64 (N, d), actions in head form)."""
    prefix = f"{what}: " if what else ""
    try:
        obs_arr = check_observations(obs, what="obs")
        act_arr = check_actions(acts, spec, n=obs_arr.shape[0], what="acts")
    except ValueError as exc:
        raise ValueError(f"{prefix}{exc}") from None
    if obs_arr.shape[0] < min_pairs:
        raise ValueError(
            f"{prefix}{obs_arr.shape[0]} pairs is fewer than the {min_pairs} disjoint splits"
        )
    return obs_arr, act_arr


def _as_numeric(value: Any, what: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise ValueError(f"{what} must be a numeric array, got dtype {arr.dtype}")
    return arr


def _check_box(arr: np.ndarray, spec: ActionSpec, what: str) -> np.ndarray:
    if arr.ndim == 1 and spec.dim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] != spec.dim:
        raise ValueError(f"{what} must have shape (n, {spec.dim}), got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    low = np.asarray(spec.low)
    high = np.asarray(spec.high)
    with np.errstate(invalid="ignore"):
        # inf bounds give inf (or nan for inf*0) slack, which the comparisons treat as no bound.
        slack_low = BOUND_TOLERANCE * np.maximum(1.0, np.abs(low))
        slack_high = BOUND_TOLERANCE * np.maximum(1.0, np.abs(high))
        below = arr < (low - slack_low)
        above = arr > (high + slack_high)
    if below.any() or above.any():
        bad = int(np.argmax(below.any(axis=1) | above.any(axis=1)))
        raise ValueError(
            f"{what} row {bad} lies outside the action space bounds "
            f"[{spec.low}, {spec.high}]: {arr[bad].tolist()}"
        )
    return arr


def _check_discrete(arr: np.ndarray, spec: ActionSpec, what: str) -> np.ndarray:
    if arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr[:, 0]
    if arr.ndim != 1:
        raise ValueError(f"{what} for a Discrete space must have shape (n,), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer) and not np.all(arr == np.round(arr)):
        raise ValueError(f"{what} for a Discrete space must be integers")
    idx = arr.astype(np.int64) - spec.start
    if idx.min() < 0 or idx.max() >= spec.dim:
        raise ValueError(
            f"{what} must lie in [{spec.start}, {spec.start + spec.dim - 1}], "
            f"got values in [{idx.min() + spec.start}, {idx.max() + spec.start}]"
        )
    return idx
