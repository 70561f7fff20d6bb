"""The harness's view of a trained SB3 policy."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO

from bench.data.sb3_parts import vec_normalize_obs


class SB3PolicyAdapter:
    """``act(obs, deterministic=True, rng=None)`` for an SB3 actor-critic policy.

    Applies the observation normalisation the policy was trained under (the final
    ``VecNormalize`` statistics, frozen), clips Box actions to the bounds (PPO acts in an
    unbounded Gaussian and SB3 clips before ``env.step``) and returns int64 indices for
    Discrete.  Deterministic acting takes the Gaussian mean / the most probable action;
    stochastic acting samples with ``rng`` (numpy), so it is seeded by the caller.
    """

    def __init__(self, policy: Any, action_space: gym.Space,
                 obs_mean: np.ndarray | None = None, obs_var: np.ndarray | None = None,
                 clip_obs: float = 10.0, epsilon: float = 1e-8) -> None:
        """Wrap ``policy``; ``obs_mean``/``obs_var`` None means raw observations."""
        self.policy = policy
        self.policy.set_training_mode(False)
        self.action_space = action_space
        self.obs_mean = None if obs_mean is None else np.array(obs_mean, np.float64)
        self.obs_var = None if obs_var is None else np.array(obs_var, np.float64)
        self.clip_obs = float(clip_obs)
        self.epsilon = float(epsilon)

    @classmethod
    def from_model(cls, model: PPO, action_space: gym.Space) -> SB3PolicyAdapter:
        """The adapter of a trained PPO model, with its env's ``VecNormalize`` statistics."""
        from stable_baselines3.common.vec_env import unwrap_vec_normalize

        norm = unwrap_vec_normalize(model.get_env())
        if norm is not None and norm.norm_obs:
            return cls(model.policy, action_space, norm.obs_rms.mean, norm.obs_rms.var,
                       norm.clip_obs, norm.epsilon)
        return cls(model.policy, action_space)

    def action_std(self) -> list[float] | None:
        """The Gaussian head's std per action dimension (SB3's is state-independent), rounded
        to 4 digits; None for a discrete policy.  How far a learner's sampled acting strays
        from its mean action: the gap between the two protocols' scores."""
        log_std = getattr(self.policy, "log_std", None)
        if log_std is None:
            return None
        return [round(float(v), 4) for v in torch.exp(log_std.detach()).cpu()]

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """Observations as the policy saw them in training."""
        return vec_normalize_obs(np.asarray(obs, np.float64), self.obs_mean, self.obs_var,
                                 self.clip_obs, self.epsilon)

    @torch.no_grad()
    def act(self, obs: Any, deterministic: bool = True,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """Actions for a batch (n, obs_dim) or one observation (obs_dim,)."""
        arr = np.asarray(obs)
        single = arr.ndim == 1
        x = torch.as_tensor(self.normalize(arr[None] if single else arr))
        dist = self.policy.get_distribution(x).distribution
        if isinstance(self.action_space, gym.spaces.Discrete):
            probs = dist.probs.double().numpy()
            if deterministic:
                idx = probs.argmax(-1)
            else:
                rng = np.random.default_rng() if rng is None else rng
                cdf = np.cumsum(probs, axis=1)
                u = rng.random(len(probs))[:, None] * cdf[:, -1:]
                idx = np.minimum((cdf < u).sum(axis=1), probs.shape[1] - 1)
            actions = idx.astype(np.int64) + int(self.action_space.start)
        else:
            mean = dist.mean.double().numpy()
            if deterministic:
                actions = mean
            else:
                rng = np.random.default_rng() if rng is None else rng
                actions = mean + dist.stddev.double().numpy() * rng.standard_normal(mean.shape)
            actions = np.clip(actions.reshape(len(mean), *self.action_space.shape),
                              self.action_space.low, self.action_space.high
                              ).astype(np.float32)
        return actions[0] if single else actions

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-style ``predict`` so SB3/imitation evaluation helpers accept the adapter."""
        del state, episode_start
        return self.act(observation, deterministic=deterministic), None
