"""Adversarial imitation: imitation's GAIL with SB3 PPO (or TRPO) within the env-step budget,
and a weighted discriminator loss for 2IWIL and IC-GAIL.

Discriminator convention (GAIL, 2IWIL, IC-GAIL): imitation's.  The discriminator's logit is
HIGH for the "real" class (label 1: the demonstrations; IC-GAIL: the unlabelled
demonstrations) and low for the "fake" class (label 0: the agent), and the agent's reward is
``-log(1 - D) = softplus(logit)``, increasing in the logit: demo-like pairs earn more.  The
Wu et al. (2019) reference code uses the opposite labels (agent = 1) with reward
``-log D_ref``, the same function of the pair; the tests check the sign.
"""

from __future__ import annotations

import functools
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from baselines.interaction.config import AdversarialConfig
from baselines.interaction.demos import use_shuffled_batches
from baselines.interaction.envs import make_venv, normalizer
from baselines.interaction.learners import (
    check_budget,
    env_budget,
    learner_grad_steps,
    make_learner,
    report_curve,
    schedule,
)
from baselines.interaction.policy import SB3PolicyAdapter
from bench.data.sb3_parts import ACTIVATIONS
from bench.harness.methods import FitResult, MethodInput


@dataclass
class DiscTerm:
    """One term of a weighted discriminator loss: ``coef * mean(w * BCE(logit, label))``.

    ``real`` True: label 1 (BCE = softplus(-logit)); False: label 0 (softplus(logit)).
    ``weights`` None means 1 for every row.
    """

    obs: np.ndarray
    acts: np.ndarray
    next_obs: np.ndarray
    dones: np.ndarray
    real: bool
    coef: float = 1.0
    weights: np.ndarray | None = None


def weighted_disc_loss(logits: Sequence[torch.Tensor], terms: Sequence[DiscTerm]) -> torch.Tensor:
    """Sum over terms of ``coef * mean(w * BCE)`` for each term's logits (real: label 1)."""
    total = torch.zeros((), dtype=logits[0].dtype)
    for lg, term in zip(logits, terms):
        per = torch.nn.functional.softplus(-lg if term.real else lg)
        if term.weights is not None:
            per = per * torch.as_tensor(term.weights, dtype=per.dtype)
        total = total + float(term.coef) * per.mean()
    return total


def make_weighted_gail_class():
    """The GAIL subclass whose discriminator step is :func:`weighted_disc_loss` (lazy import
    of imitation keeps module import light)."""
    from imitation.algorithms.adversarial.gail import GAIL
    from imitation.data import types

    class WeightedGAIL(GAIL):
        """imitation's GAIL with the discriminator loss replaced by weighted BCE terms.

        ``term_fn(batch_size, gen)`` returns the terms of one update, given the agent samples
        ``gen`` (a dict with obs/acts/next_obs/dones from the generator replay buffer).
        Everything else (rollouts, replay buffer, the reward ``softplus(logit)`` given to
        PPO, ``RunningNorm`` updates in training mode) is imitation's.
        """

        def __init__(self, *, term_fn: Callable[[int, dict], list[DiscTerm]],
                     **kwargs: Any) -> None:
            self._term_fn = term_fn
            super().__init__(**kwargs)

        def train_disc(self, *, expert_samples: Any = None,
                       gen_samples: Any = None) -> dict[str, float]:
            del expert_samples  # the terms bring their own demonstration samples
            n = self.demo_batch_size
            if gen_samples is None:
                gen_samples = types.dataclass_quick_asdict(self._gen_replay_buffer.sample(n))
            terms = self._term_fn(n, gen_samples)
            cat = [np.concatenate([getattr(t, k) for t in terms])
                   for k in ("obs", "acts", "next_obs", "dones")]
            # one forward pass over all terms, as imitation's own step does
            state, action, next_state, done = self.reward_train.preprocess(*cat)
            logits = self.logits_expert_is_high(state, action, next_state, done)
            sizes = [len(t.obs) for t in terms]
            loss = weighted_disc_loss(torch.split(logits, sizes), terms)
            self._disc_opt.zero_grad()
            loss.backward()
            self._disc_opt.step()
            self._disc_step += 1
            return {"disc_loss": float(loss.detach())}

    return WeightedGAIL


def basic_reward_net(cfg: AdversarialConfig, data: MethodInput):
    """imitation's ``BasicRewardNet`` on (s, a) with ``RunningNorm`` inputs (the logits)."""
    from imitation.rewards.reward_nets import BasicRewardNet
    from imitation.util.networks import RunningNorm

    if cfg.disc_activation not in ACTIVATIONS:
        raise ValueError(f"disc_activation must be one of {sorted(ACTIVATIONS)}")
    return BasicRewardNet(data.observation_space, data.action_space,
                          normalize_input_layer=RunningNorm if cfg.disc_input_norm else None,
                          hid_sizes=list(cfg.disc_hidden),
                          activation=ACTIVATIONS[cfg.disc_activation])


def disc_updates(cfg: AdversarialConfig, round_index: int, rollout: int, batch: int) -> int:
    """Discriminator steps after rollout ``round_index`` (see :class:`AdversarialConfig`)."""
    if cfg.disc_epochs <= 0:
        return cfg.n_disc_updates_per_round
    epochs = cfg.disc_warmup_epochs if round_index < cfg.disc_warmup_rounds else cfg.disc_epochs
    return epochs * max(1, rollout // batch)


@functools.cache
def without_policy_log_probs(cls: type) -> type:
    """``cls`` (imitation's GAIL or a subclass) without the generator's log-probabilities of
    every discriminator minibatch: imitation computes them (a policy pass over the batch)
    for AIRL's discriminator, and GAIL's ignores them, so the records are unchanged (tested)
    and each discriminator step is cheaper. One class per trainer class (cached)."""
    from imitation.algorithms.adversarial.gail import GAIL

    if not issubclass(cls, GAIL):
        raise TypeError(f"{cls.__name__} is not a GAIL trainer; its discriminator may read "
                        "the policy's log-probabilities")

    class Trainer(cls):
        def _get_log_policy_act_prob(self, obs_th: torch.Tensor, acts_th: torch.Tensor) -> None:
            del obs_th, acts_th
            return None

    Trainer.__name__ = Trainer.__qualname__ = cls.__name__
    return Trainer


def run_adversarial(cfg: AdversarialConfig, data: MethodInput, demonstrations: Any,
                    n_demo_rows: int, trainer_cls: type | None = None,
                    **trainer_kwargs: Any) -> FitResult:
    """Train imitation's GAIL (or ``trainer_cls``) with SB3 PPO within the env-step budget."""
    from imitation.algorithms.adversarial.gail import GAIL
    from imitation.data.types import Transitions
    from imitation.util import logger as imit_logger
    from imitation.util import networks

    budget = env_budget(cfg, data)
    sched = schedule(cfg, budget)
    torch.manual_seed(data.seed)
    venv = make_venv(data, sched.n_envs, data.seed)
    ppo = make_learner(cfg, venv, sched, data.seed)
    reward_net = basic_reward_net(cfg, data)
    batch = max(1, min(cfg.demo_batch_size, sched.rollout, n_demo_rows))
    cls = without_policy_log_probs(trainer_cls or GAIL)
    with tempfile.TemporaryDirectory(prefix="noisyil-gail-") as tmp:
        trainer = cls(
            demonstrations=demonstrations, demo_batch_size=batch, venv=venv, gen_algo=ppo,
            reward_net=reward_net, n_disc_updates_per_round=cfg.n_disc_updates_per_round,
            disc_opt_kwargs={"lr": cfg.disc_lr}, gen_train_timesteps=sched.rollout,
            custom_logger=imit_logger.configure(tmp, format_strs=[]),
            allow_variable_horizon=cfg.horizon == "variable", **trainer_kwargs)
        if isinstance(demonstrations, Transitions):
            use_shuffled_batches(trainer, demonstrations, batch)
        # the policy sees normalised observations; the discriminator's buffer stays raw
        ppo.set_env(normalizer(trainer.venv_train, cfg))
        disc_losses = []
        for r in range(sched.n_rounds):
            trainer.train_gen(sched.rollout)
            for _ in range(disc_updates(cfg, r, sched.rollout, batch)):
                with networks.training(trainer.reward_train):
                    disc_losses.append(trainer.train_disc()["disc_loss"])
            report_curve(ppo, data, sched.env_steps, final=r == sched.n_rounds - 1)
    used = check_budget(ppo.num_timesteps, budget)
    info = {"rounds": sched.n_rounds, "rollout": sched.rollout, "demo_batch_size": batch,
            "disc_loss_first": disc_losses[0], "disc_loss_last": disc_losses[-1],
            "horizon": cfg.horizon, "learner": type(ppo).__name__}
    grad = learner_grad_steps(cfg, sched) + len(disc_losses)
    policy = SB3PolicyAdapter.from_model(ppo, data.action_space)
    return FitResult(policy, grad_steps=grad, env_steps=used,
                     info={**info, "action_std": policy.action_std()})
