"""Converters from a :class:`bench.data.datasets.NoisyDataset` to the field's data types.

- :func:`to_numpy`: observations, actions and episode boundaries (what BC-style methods see);
- :func:`to_trajectories` / :func:`to_transitions`: ``imitation`` types for its trainers
  (:func:`trajectories_from_arrays` / :func:`transitions_from_arrays` build them from the
  arrays a method is given);
- :func:`to_mdp_dataset` / :func:`arrays_to_mdp_dataset`: a d3rlpy ``MDPDataset`` with the
  action space given explicitly (d3rlpy otherwise guesses DISCRETE whenever all actions
  happen to be integers).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from bench.data.datasets import NoisyDataset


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


def trajectories_from_arrays(observations: np.ndarray, actions: np.ndarray,
                             episode_starts: np.ndarray, next_observations: np.ndarray,
                             terminations: np.ndarray,
                             rewards: np.ndarray | None = None) -> list:
    """One ``imitation`` Trajectory per episode from flat per-pair arrays.

    A :class:`~bench.harness.methods.MethodInput` carries exactly these arrays, so methods convert
    from what they were given rather than from a dataset.  ``episode_starts`` are the indices
    of each episode's first pair; an episode's observations are its pairs' observations plus
    the last pair's next observation.  ``terminal`` is True only for episodes that ended by
    termination, so time-limit and budget cuts stay non-terminal as imitation expects.
    ``rewards`` given: TrajectoryWithRew (reward-using references only).
    """
    from imitation.data.types import Trajectory, TrajectoryWithRew

    n = len(actions)
    starts = [int(s) for s in np.asarray(episode_starts).tolist()]
    trajs = []
    for start, end in zip(starts, starts[1:] + [n]):
        obs = np.concatenate([observations[start:end],
                              next_observations[end - 1: end]]).astype(np.float32)
        kwargs = dict(obs=obs, acts=actions[start:end], infos=None,
                      terminal=bool(terminations[end - 1]))
        if rewards is not None:
            trajs.append(TrajectoryWithRew(rews=np.asarray(rewards[start:end], np.float32),
                                           **kwargs))
        else:
            trajs.append(Trajectory(**kwargs))
    return trajs


def transitions_from_arrays(observations: np.ndarray, actions: np.ndarray,
                            episode_starts: np.ndarray, next_observations: np.ndarray,
                            terminations: np.ndarray):
    """``imitation`` Transitions (obs, acts, next_obs, dones) from flat per-pair arrays."""
    from imitation.data.rollout import flatten_trajectories

    return flatten_trajectories(trajectories_from_arrays(
        observations, actions, episode_starts, next_observations, terminations))


def to_trajectories(ds: NoisyDataset, with_rewards: bool = False) -> list:
    """One ``imitation`` Trajectory per episode (TrajectoryWithRew if ``with_rewards``).

    See :func:`trajectories_from_arrays` (which this calls) for the conventions.
    """
    return trajectories_from_arrays(ds.observations, ds.actions, ds.episode_starts,
                                    ds.next_observations, ds.terminations,
                                    ds.rewards if with_rewards else None)


def to_transitions(ds: NoisyDataset):
    """``imitation`` Transitions (obs, acts, next_obs, dones) without rewards."""
    return transitions_from_arrays(ds.observations, ds.actions, ds.episode_starts,
                                   ds.next_observations, ds.terminations)


def arrays_to_mdp_dataset(observations: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                          terminations: np.ndarray, truncations: np.ndarray,
                          action_space: gym.Space):
    """A d3rlpy ``MDPDataset`` from flat per-pair arrays, with the action space explicit.

    Everything is cast to float32 (Discrete actions: int64 indices from 0, i.e. ``action -
    action_space.start``) and d3rlpy is told the action-space type and size, so it never
    guesses them from the data (it guesses DISCRETE whenever every action is an integer,
    and a discrete size from the largest action seen).  Every episode must end with a
    termination or a truncation: d3rlpy silently drops pairs after the last of them.  A step
    both terminated and truncated (gymnasium allows it at the time limit) counts as terminated:
    d3rlpy refuses a step flagged as both.  d3rlpy stores no final next-observation, so it
    samples the last pair of a truncated episode (time limit, or the pair budget ending an
    episode) for no TD transition: each such episode offers one pair fewer to d3rlpy's
    learners than to the imitation methods.  Left as d3rlpy defines it.
    """
    from d3rlpy.constants import ActionSpace
    from d3rlpy.dataset import MDPDataset

    discrete = isinstance(action_space, gym.spaces.Discrete)
    if not discrete and not isinstance(action_space, gym.spaces.Box):
        raise ValueError(f"d3rlpy needs a Box or Discrete action space, got {action_space}")
    if discrete:
        acts = (np.asarray(actions, np.int64) - int(action_space.start)).reshape(-1, 1)
    else:
        acts = np.asarray(actions, np.float32).reshape(len(actions), -1)
    return MDPDataset(
        observations=np.asarray(observations, np.float32),
        actions=acts,
        rewards=np.asarray(rewards, np.float32),
        terminals=np.asarray(terminations, bool).astype(np.float32),
        timeouts=(np.asarray(truncations, bool) & ~np.asarray(terminations, bool)).astype(
            np.float32),
        action_space=ActionSpace.DISCRETE if discrete else ActionSpace.CONTINUOUS,
        action_size=int(action_space.n) if discrete else int(acts.shape[1]),
    )


def to_mdp_dataset(ds: NoisyDataset):
    """A d3rlpy ``MDPDataset`` (with true rewards: for reward-using references only)."""
    _, act_space = ds.spaces()
    return arrays_to_mdp_dataset(ds.observations, ds.actions, ds.rewards, ds.terminations,
                                 ds.truncations, act_space)
