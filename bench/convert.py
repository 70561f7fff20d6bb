"""Converters from a :class:`bench.datasets.NoisyDataset` to the field's data types.

- :func:`to_numpy`: observations, actions and episode boundaries (what BC-style methods see);
- :func:`to_trajectories` / :func:`to_transitions`: ``imitation`` types for its trainers;
- :func:`to_mdp_dataset`: a d3rlpy ``MDPDataset`` with the action space given explicitly
  (d3rlpy otherwise guesses DISCRETE whenever all actions happen to be integers).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from bench.datasets import NoisyDataset


@dataclass(frozen=True)
class NumpyView:
    """State-action pairs with episode boundaries; nothing a method did not ask for."""

    observations: np.ndarray
    actions: np.ndarray
    episode_starts: np.ndarray

    def __post_init__(self) -> None:
        if len(self.observations) != len(self.actions):
            raise ValueError(f"{len(self.observations)} observations but "
                             f"{len(self.actions)} actions")


def to_numpy(ds: NoisyDataset) -> NumpyView:
    """Plain arrays: float32 observations, actions, episode start indices."""
    return NumpyView(ds.observations.astype(np.float32), ds.actions.copy(),
                     ds.episode_starts.copy())


def to_trajectories(ds: NoisyDataset, with_rewards: bool = False) -> list:
    """One ``imitation`` Trajectory per episode (TrajectoryWithRew if ``with_rewards``).

    ``terminal`` is True only for episodes that ended by termination, so time-limit and
    budget cuts stay non-terminal as imitation expects.
    """
    from imitation.data.types import Trajectory, TrajectoryWithRew

    trajs = []
    for start, end in ds.episode_bounds:
        obs = np.concatenate([ds.observations[start:end],
                              ds.next_observations[end - 1: end]]).astype(np.float32)
        kwargs = dict(obs=obs, acts=ds.actions[start:end], infos=None,
                      terminal=bool(ds.terminations[end - 1]))
        if with_rewards:
            trajs.append(TrajectoryWithRew(rews=ds.rewards[start:end].astype(np.float32),
                                           **kwargs))
        else:
            trajs.append(Trajectory(**kwargs))
    return trajs


def to_transitions(ds: NoisyDataset):
    """``imitation`` Transitions (obs, acts, next_obs, dones) without rewards."""
    from imitation.data.rollout import flatten_trajectories

    return flatten_trajectories(to_trajectories(ds))


def to_mdp_dataset(ds: NoisyDataset):
    """A d3rlpy ``MDPDataset`` (with true rewards: for reward-using references only)."""
    from d3rlpy.constants import ActionSpace
    from d3rlpy.dataset import MDPDataset

    _, act_space = ds.spaces()
    discrete = isinstance(act_space, gym.spaces.Discrete)
    actions = ds.actions.reshape(-1, 1) if discrete else ds.actions.astype(np.float32)
    return MDPDataset(
        observations=ds.observations.astype(np.float32),
        actions=actions,
        rewards=ds.rewards.astype(np.float32),
        terminals=ds.terminations.astype(np.float32),
        timeouts=ds.truncations.astype(np.float32),
        action_space=ActionSpace.DISCRETE if discrete else ActionSpace.CONTINUOUS,
        action_size=int(act_space.n) if discrete else None,
    )
