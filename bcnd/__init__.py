"""BCND: Behavioral Cloning from Noisy Demonstrations (Sasaki & Yamashina, ICLR 2021).

A standalone implementation (torch, numpy, gymnasium.spaces) of Algorithm 1: an ensemble of K
policies trained by weighted behavioural cloning, where every iteration after the first weights
each demonstration pair by the previous ensemble's mixture density. All members, and optionally
several independent fits, train as one batched tensor program.

Usage::

    from bcnd import BCND, BCNDConfig, EnsemblePolicy
    policy = BCND(BCNDConfig(), action_space=space).fit(obs, acts)
    policy.act(obs_batch)                      # deterministic ensemble action
    policy.save("p.pt"); EnsemblePolicy.load("p.pt")
    policies = BCND(cfg, space).fit_many([(obs1, acts1), (obs2, acts2)], seeds=[0, 1])

Where the paper leaves a choice open, this implementation decides as follows:

* eta (App. A.5): by default (``weight_norm="eta"``) a per-state weight normalisation,
  w(s,a) = pi_old(a|s) * K_old / sum_k pi_old^k(mu_old^k(s)|s); ``"eta_lr"`` is the literal
  learning-rate reading, ``"none"`` and ``"batch_mean"`` are alternatives
  (see :class:`BCNDConfig`). Iteration 1 has no old policy: R = 1 and the base learning rate.
* pi_old is the uniform mixture of the first K_old members of the previous iteration, scored
  once per iteration on every pair of D (not only on a member's own split), frozen meanwhile.
* Observations are standardised with the dataset's mean and std (``standardize_obs``); the
  paper does not say. Actions are used as given.
* Gaussian members: trainable state-independent log-std vector, initialised to 0.0 (std 1) and
  left unclamped. Glorot-uniform weights with gain 1, zero biases.
* The disjoint split is a seeded permutation of D cut into K near-equal parts (sizes differ by
  at most one). An epoch is one shuffled pass over a member's own split in minibatches of 128;
  the last, shorter minibatch is kept. The loss is the minibatch mean of -w log pi
  (Algorithm 1, line 9). Each iteration re-initialises the members and starts a fresh Adam.
* Deterministic action: mean of the members' means (Box, clipped to the bounds) or argmax of
  the members' averaged probabilities (Discrete). Stochastic action: a sample of the mixture.
* No validation split, early stopping or learning-rate schedule (none is described).
"""

from bcnd.config import BCNDConfig
from bcnd.policy import EnsemblePolicy
from bcnd.spaces import ActionSpec
from bcnd.stats import IterationStats
from bcnd.trainer import BCND

__all__ = ["BCND", "BCNDConfig", "EnsemblePolicy", "IterationStats", "ActionSpec"]
