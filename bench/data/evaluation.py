"""Seeded evaluation: episodes on a vector of environments with batched policy inference.

Every evaluation (methods, the expert's and the random policy's reference returns) uses the
same episodes: episode ``i`` resets with :func:`bench.data.rollout.episode_seed` ``(base, i, 1)``,
so reference returns and method scores are measured under one protocol.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from bench.core.errors import InputError
from bench.data.rollout import rollout
from bench.data.tasks import Task

EVAL_STREAM = 1
EVAL_BASE_SEED = 0  # every cell is evaluated on the same episodes as the reference returns
EVAL_ENVS = 16
#: the evaluation protocol of every record; any change to how cells are evaluated bumps
#: ``version`` so that records made under the old protocol become stale
PROTOCOL = {
    "version": 2,
    "base_seed": EVAL_BASE_SEED,
    "stream": EVAL_STREAM,
    "n_envs": EVAL_ENVS,
    "score": "deterministic acting (mean action / argmax)",
    "also": "stochastic acting on the same episodes; x distance per episode",
}
# (observations, per-episode generators) -> actions
ActFn = Callable[[np.ndarray, list[np.random.Generator]], np.ndarray]


@dataclass(frozen=True)
class EvalResult:
    """Per-episode returns and lengths of one evaluation."""

    returns: tuple[float, ...]
    lengths: tuple[int, ...]
    wall_s: float
    x_distances: tuple[float | None, ...] = ()

    @property
    def mean(self) -> float:
        return float(np.mean(self.returns))

    @property
    def std(self) -> float:
        return float(np.std(self.returns))

    @property
    def env_steps(self) -> int:
        return int(sum(self.lengths))

    @property
    def steps_per_second(self) -> float:
        return self.env_steps / self.wall_s if self.wall_s > 0 else float("nan")


def evaluate(task: Task, act: ActFn, n_episodes: int, *, base_seed: int = EVAL_BASE_SEED,
             n_envs: int = EVAL_ENVS, stream: int = EVAL_STREAM) -> EvalResult:
    """Run ``n_episodes`` seeded episodes of ``act`` on ``task``.

    ``stream`` other than the default is for model selection during expert training, whose
    episodes must differ from the ones every reported number is measured on.
    """
    if n_episodes <= 0:
        raise InputError(f"the number of evaluation episodes must be positive, got {n_episodes}; "
                         "pass e.g. --episodes 10")

    def step(obs, rngs):
        return act(obs, rngs), np.zeros(len(rngs), bool)

    start = time.perf_counter()
    episodes = rollout(task, step, base_seed=base_seed, stream=stream,
                       n_episodes=n_episodes, n_envs=min(n_envs, n_episodes), record=False)
    return EvalResult(tuple(e.ret for e in episodes), tuple(e.length for e in episodes),
                      time.perf_counter() - start, tuple(e.x_distance for e in episodes))


def random_act(action_space: gym.Space) -> ActFn:
    """The uniform-random reference policy: U(-u, u), or uniform over discrete actions."""

    def act(obs, rngs):
        if isinstance(action_space, gym.spaces.Discrete):
            return np.array([action_space.start + r.integers(action_space.n) for r in rngs])
        return np.stack([r.uniform(action_space.low, action_space.high) for r in rngs]
                        ).astype(action_space.dtype)

    return act


def policy_act(policy, deterministic: bool = True) -> ActFn:
    """Adapter for policies with ``act(obs, deterministic=..., rng=...)`` (e.g. bcnd's).

    Stochastic acting draws from the first active episode's generator, so it is seeded but,
    unlike the expert's per-row sampling, depends on the batch composition.
    """

    def act(obs, rngs):
        return policy.act(obs, deterministic=deterministic, rng=rngs[0])

    return act
