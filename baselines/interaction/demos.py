"""Demonstrations as arrays: (s, a) features, episode ends and imitation transitions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from bench.harness.methods import MethodInput


def pair_features(obs: np.ndarray, acts: np.ndarray, action_space: gym.Space) -> np.ndarray:
    """(s, a) rows for classifiers: observations next to actions (one-hot for Discrete)."""
    obs = np.asarray(obs, np.float32).reshape(len(obs), -1)
    if isinstance(action_space, gym.spaces.Discrete):
        idx = np.asarray(acts, np.int64).reshape(-1) - int(action_space.start)
        a = np.eye(int(action_space.n), dtype=np.float32)[idx]
    else:
        a = np.asarray(acts, np.float32).reshape(len(acts), -1)
    return np.concatenate([obs, a], axis=1)


def episode_ends(data: MethodInput) -> np.ndarray:
    """(n,) bool: True on the last pair of every episode (imitation's ``dones``)."""
    ends = np.zeros(len(data.actions), bool)
    ends[np.asarray(data.episode_starts, np.int64)[1:] - 1] = True
    ends[-1] = True
    return ends


def demo_rows(data: MethodInput, rows: np.ndarray) -> dict[str, np.ndarray]:
    """The demonstration pairs ``rows`` as imitation's transition fields (no infos)."""
    rows = np.asarray(rows)
    return {"obs": np.asarray(data.observations[rows], np.float32),
            "acts": np.asarray(data.actions[rows]),
            "next_obs": np.asarray(data.next_observations[rows], np.float32),
            "dones": episode_ends(data)[rows]}


def demo_transitions(data: MethodInput, rows: np.ndarray | None = None):
    """imitation ``Transitions`` of the demonstrations (``rows``: a subset of pairs)."""
    from imitation.data.types import Transitions

    from bench.data.convert import transitions_from_arrays

    if rows is None:
        return transitions_from_arrays(data.observations, data.actions, data.episode_starts,
                                       data.next_observations, data.terminations)
    return Transitions(infos=np.array([{}] * len(rows)), **demo_rows(data, rows))
