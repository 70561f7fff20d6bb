"""Noise models: how the noisy demonstrator departs from the expert (paper section 6.1).

At every step the demonstrator draws z ~ U(0, 1) and acts with the (sampled) expert action
when z >= eps(s), otherwise with the episode's non-optimal policy pi.  A noise model is one
registered :class:`NoiseModel` subclass: it gives eps(s) and pi's action.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np

from bench.core.errors import InputError
from bench.core.registry import Registry

NOISE: Registry[type[NoiseModel]] = Registry("noise model")


def register_noise(cls: type[NoiseModel]) -> type[NoiseModel]:
    """Class decorator adding a noise model to the registry under ``cls.name``."""
    NOISE.register(cls.name, cls)
    return cls


@dataclass(frozen=True)
class NoiseModel:
    """Base class.  ``eps`` is the probability of acting with the non-optimal policy."""

    eps: float
    action_space: gym.Space

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    supports_discrete: ClassVar[bool] = False
    supports_box: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not (0.0 <= float(self.eps) <= 1.0) or np.isnan(self.eps):
            raise InputError(f"eps must lie in [0, 1], got {self.eps}; pass e.g. --eps 0.3")
        discrete = isinstance(self.action_space, gym.spaces.Discrete)
        if discrete and not self.supports_discrete:
            raise InputError(f"noise model {self.name!r} needs a Box action space; "
                             "use --noise uniform for discrete tasks")
        if not discrete and not self.supports_box:
            raise InputError(f"noise model {self.name!r} needs a Discrete action space")

    def eps_at(self, obs: np.ndarray) -> float:
        """Probability of a non-optimal action in state ``obs`` (constant by default)."""
        return float(self.eps)

    def nonoptimal_action(self, obs: np.ndarray, expert_action: np.ndarray,
                          rng: np.random.Generator) -> np.ndarray:
        """The non-optimal policy's action."""
        raise NotImplementedError

    def step(self, obs: np.ndarray, expert_action: np.ndarray,
             rng: np.random.Generator) -> tuple[np.ndarray, bool]:
        """(action taken, whether the non-optimal policy produced it) for one step."""
        eps = self.eps_at(obs)
        z = rng.random()
        if z >= eps:
            return expert_action, False
        return self.nonoptimal_action(obs, expert_action, rng), True


@register_noise
@dataclass(frozen=True)
class UniformNoise(NoiseModel):
    """U(-u, u) for Box actions; a uniformly random action for Discrete ones."""

    name: ClassVar[str] = "uniform"
    description: ClassVar[str] = "pi = U(-u, u) (Box) or a uniformly random action (Discrete)"
    supports_discrete: ClassVar[bool] = True

    def nonoptimal_action(self, obs, expert_action, rng):
        space = self.action_space
        if isinstance(space, gym.spaces.Discrete):
            return np.asarray(space.start + rng.integers(space.n), dtype=np.int64)
        return rng.uniform(space.low, space.high).astype(space.dtype)


@register_noise
@dataclass(frozen=True)
class GaussianNoise(NoiseModel):
    """N(a*, I) around the expert's sampled action, clipped to the action bounds."""

    name: ClassVar[str] = "gaussian"
    description: ClassVar[str] = "pi = N(a*, I) around the sampled expert action, clipped"

    def nonoptimal_action(self, obs, expert_action, rng):
        space = self.action_space
        a = expert_action + rng.standard_normal(space.shape)
        return np.clip(a, space.low, space.high).astype(space.dtype)


@register_noise
@dataclass(frozen=True)
class ZeroNoise(NoiseModel):
    """The deterministic non-optimal policy a = 0."""

    name: ClassVar[str] = "zero"
    description: ClassVar[str] = "pi = the deterministic action a = 0"

    def nonoptimal_action(self, obs, expert_action, rng):
        return np.zeros(self.action_space.shape, dtype=self.action_space.dtype)


@register_noise
@dataclass(frozen=True)
class RegionUniformNoise(UniformNoise):
    """State-dependent eps(s): uniform noise with probability eps only in one state region.

    The region is ``obs[dim] > threshold`` (by default the first observation coordinate
    above its value 0); outside it the demonstrator errs with ``eps_outside``.  This is the
    paper's future-work setting, where mistakes cluster in part of the state space.
    """

    dim: int = 0
    threshold: float = 0.0
    eps_outside: float = 0.0

    name: ClassVar[str] = "region-uniform"
    description: ClassVar[str] = "state-dependent eps(s): uniform noise where obs[dim] > threshold"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.eps_outside <= 1.0:
            raise InputError(f"eps_outside must lie in [0, 1], got {self.eps_outside}")

    def eps_at(self, obs: np.ndarray) -> float:
        return float(self.eps) if obs[self.dim] > self.threshold else float(self.eps_outside)


def make_noise(name: str, eps: float, action_space: gym.Space, **params) -> NoiseModel:
    """Instantiate the registered noise model ``name``."""
    return NOISE.spec(name)(eps=eps, action_space=action_space, **params)
