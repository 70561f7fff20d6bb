"""BCND: Behavioral Cloning from Noisy Demonstrations (Sasaki & Yamashina, ICLR 2021).

A standalone implementation (torch, numpy, gymnasium.spaces) of Algorithm 1: an ensemble of K
policies trained by weighted behavioural cloning, where each iteration weights every
demonstration pair by the previous ensemble's mixture density. All members (and optionally
several independent fits) train as one batched tensor program.

Public API::

    from bcnd import BCND, BCNDConfig
    policy = BCND(BCNDConfig(), action_space=space).fit(obs, acts)
    policy.act(obs_batch)              # deterministic ensemble action
    policy.save("p.pt"); EnsemblePolicy.load("p.pt")
"""

from bcnd.config import BCNDConfig
from bcnd.policy import EnsemblePolicy
from bcnd.spaces import ActionSpec
from bcnd.stats import IterationStats
from bcnd.trainer import BCND

__all__ = ["BCND", "BCNDConfig", "EnsemblePolicy", "IterationStats", "ActionSpec"]
