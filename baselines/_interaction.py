"""Shared parts of the environment-interaction baselines of Table 1 (GAIL, DRIL, 2IWIL, IC-GAIL,
T-REX): vector environments, the PPO learner and its settings per profile, env-step
accounting, a policy adapter for the harness, the variable-horizon decision and a weighted
GAIL discriminator.

Environment stack (innermost first), the same for every method::

    DummyVecEnv(n_envs x data.make_env())     raw observations, true rewards (never used)
    [imitation BufferingWrapper]              GAIL family: records the agent's transitions
    RewardVecEnvWrapper(reward_fn)            learned reward, computed on RAW observations
    [_FixedHorizonCheck]                      horizon="fixed" without imitation's own check
    VecNormalize(norm_obs, norm_reward)       what the PPO policy sees

The learned reward sits *inside* the observation normalisation on purpose: the reward model
was fitted on raw demonstration observations, so it must score raw agent observations (an
imitation trap: a ``VecNormalize`` under ``BufferingWrapper`` would hand the discriminator
normalised agent observations next to raw demonstrations).  T-REX's reference builds the same
stack (custom reward wrapper, then ``VecNormalize``).

Variable horizon (``horizon``, a config field of every method):

* ``"variable"`` (default): episodes end when the task terminates them (Hopper, Walker2d and
  Ant fall over), and imitation's adversarial trainers get ``allow_variable_horizon=True``.
  This is what every reference implementation did (they ran on the early-terminating gym
  tasks with no absorbing states).  Known bias: termination leaks reward information.  A
  learned reward that is always positive (GAIL's ``-log(1 - D)``, DRIL's +1 inside the
  demonstrations' support) is a survival bonus, so the agent is paid for not falling whatever
  it imitates; on Hopper and Ant, whose true reward also pays for staying alive, this flatters
  the GAIL family.  A mostly negative reward would instead pay for falling early.  The
  principled fix is absorbing states (Kostrikov et al. 2019, DAC), which would also need the
  demonstrations padded with absorbing transitions; it is not implemented.
* ``"fixed"``: refuse variable-length episodes (imitation's default check; for T-REX and DRIL
  a wrapper that raises on an early termination).  Right for tasks that never terminate early
  (HalfCheetah), where it changes nothing but guards the assumption.

PPO per profile (:class:`InteractionConfig` holds the sources of each value):

==========  ==========  ======  =======  ======  =====================================
profile     env steps   n_envs  n_steps  epochs  everything else
==========  ==========  ======  =======  ======  =====================================
paper       1,000,000   16      128      10      minibatch 64, Adam 3e-4, gamma 0.99,
quick       200,000     16      128      10      GAE 0.95, clip 0.2, ent 0, vf 0.5,
smoke       2,048       2       1024     2       grad clip 0.5, 64x64 tanh actor/critic
==========  ==========  ======  =======  ======  =====================================

The references step one environment for 2,048 steps per update (the config's defaults); the
profiles split the same 2,048 steps over 16 environments (:data:`FAST_SPLIT`, a named
deviation for speed).  Whole rollouts only: paper uses 488 rollouts = 999,424 steps, quick
97 = 198,656, smoke 1.
Pre-training budgets (2IWIL's classifier, T-REX's reward nets, DRIL's ensemble and warm
start) scale with the profile's BC epochs (paper 500 = the reference values, quick 100 =
a fifth, smoke 2 = a floor); see :func:`scaled` and each method's ``configure``.

Discriminator convention (GAIL, 2IWIL, IC-GAIL): imitation's.  The discriminator's logit is
HIGH for the "real" class (label 1: the demonstrations; IC-GAIL: the unlabelled
demonstrations) and low for the "fake" class (label 0: the agent), and the agent's reward is
``-log(1 - D) = softplus(logit)``, increasing in the logit: demo-like pairs earn more.  The
Wu et al. (2019) reference code uses the opposite labels (agent = 1) with reward
``-log D_ref``, the same function of the pair; the tests check the sign.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecNormalize

from bench.data.sb3_parts import ACTIVATIONS, vec_normalize_obs
from bench.harness.methods import FitResult, Info, Method, MethodConfig, MethodInput

HORIZONS = ("variable", "fixed")
LR_SCHEDULES = ("constant", "linear")
PAPER_EPOCHS = 500  # the paper profile's BC epochs: the yardstick of scaled pre-training budgets


# --------------------------------------------------------------------------------------------
# configuration


@dataclass(frozen=True)
class InteractionConfig(MethodConfig):
    """Settings every interaction method shares: budget, environments, PPO learner.

    PPO defaults are the classic MuJoCo settings of the PPO paper (Schulman et al. 2017,
    Table 3: horizon 2048, Adam 3e-4, 10 epochs, minibatch 64, gamma 0.99, GAE lambda 0.95,
    clip 0.2), which are also OpenAI baselines' ``ppo2`` MuJoCo defaults (the learner of the
    T-REX reference, with ``vf_coef`` 0.5 and gradient-norm clip 0.5, value net separate) and
    the DRIL reference's ``continous-control`` settings (minus its linear learning-rate decay);
    NOTES section 5: the same settings trained this project's Hopper expert.  The policy is
    SB3's ``MlpPolicy`` default for PPO: separate 64x64 tanh actor and critic, a Gaussian with
    state-independent log std initialised at 0.

    Attributes:
        env_steps: the env-step budget (the profile's; the harness's
            ``data.env_step_budget`` caps it when set).  PPO collects whole rollouts of
            ``ppo_n_steps * n_envs`` steps, so the steps used are the largest multiple of the
            rollout size within the budget (reported in ``FitResult.env_steps``).
        n_envs: environments stepped side by side (``DummyVecEnv``: one process; batching the
            policy's forward passes is its only gain on a busy CPU).
        horizon: ``"variable"`` or ``"fixed"`` (module docstring).
        normalize_obs: ``VecNormalize`` observation normalisation for the policy (the
            PPO-paper MuJoCo practice; the adapter applies the final statistics at test time).
        normalize_reward: ``VecNormalize`` scaling of the learned reward by a running std of
            the discounted return (T-REX's and DRIL's references do this).
        clip_obs: ``VecNormalize`` observation clip.
        ppo_*: SB3 PPO arguments (see above); ``ppo_net_arch`` is the hidden widths of both
            the actor and the critic, ``ppo_activation`` ``"tanh"`` or ``"relu"``.
        ppo_lr_schedule: ``"constant"`` (SB3's default, today's) or ``"linear"``: the learning
            rate decays linearly to 0 over the env-step budget, as the DRIL repository's PPO
            does (``--use-linear-lr-decay``), for every learn call of the run.
        ppo_clip_range_vf: SB3's value-function clip (None: unclipped, SB3's default). The DRIL
            repository clips with PPO's 0.2 and takes the max of the clipped and unclipped
            losses; SB3 uses the clipped one alone (a named deviation).
        vecnorm_reward_clip: ``VecNormalize``'s clip of the normalised reward (its default
            10); the DRIL repository's GAIL does not clip (set a large value).
    """

    env_steps: int = 1_000_000
    n_envs: int = 1
    horizon: str = "variable"
    normalize_obs: bool = True
    normalize_reward: bool = False
    clip_obs: float = 10.0
    ppo_n_steps: int = 2048
    ppo_batch_size: int = 64
    ppo_n_epochs: int = 10
    ppo_learning_rate: float = 3e-4
    ppo_gamma: float = 0.99
    ppo_gae_lambda: float = 0.95
    ppo_clip_range: float = 0.2
    ppo_ent_coef: float = 0.0
    ppo_vf_coef: float = 0.5
    ppo_max_grad_norm: float = 0.5
    ppo_net_arch: tuple[int, ...] = (64, 64)
    ppo_activation: str = "tanh"
    ppo_log_std_init: float = 0.0
    ppo_lr_schedule: str = "constant"
    ppo_clip_range_vf: float | None = None
    vecnorm_reward_clip: float = 10.0

    def __post_init__(self) -> None:
        # JSON round trips turn tuples into lists; keep the config hashable.
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, list):
                object.__setattr__(self, f.name, tuple(value))
        if self.horizon not in HORIZONS:
            raise ValueError(f"horizon must be one of {HORIZONS}, got {self.horizon!r}")
        if self.ppo_lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"ppo_lr_schedule must be one of {LR_SCHEDULES}, "
                             f"got {self.ppo_lr_schedule!r}")
        if self.ppo_activation not in ACTIVATIONS:
            raise ValueError(f"ppo_activation must be one of {sorted(ACTIVATIONS)}, "
                             f"got {self.ppo_activation!r}")
        for name in ("env_steps", "n_envs", "ppo_n_steps", "ppo_batch_size", "ppo_n_epochs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")


#: The rollout split of the harness's ``paper`` and ``quick`` profiles: the references' one
#: environment x 2,048 steps per PPO update becomes 16 environments x 128 steps, the same 2,048
#: samples per update, minibatch size and epochs, at 2.7x the env-step rate on one core
#: (``bench perf interaction``; the policy's forward passes are batched over the 16 envs).
#: What changes: GAE bootstraps from the value net at 16 segment ends per rollout instead of
#: one, and 16 episodes run at once.  A named deviation, recorded in every config
#: (``n_envs``, ``ppo_n_steps``); ``--set <method>.n_envs=1 --set <method>.ppo_n_steps=2048``
#: restores the references' loop (the config's own defaults).
FAST_SPLIT = {"n_envs": 16, "ppo_n_steps": 128}


def profile_overrides(profile: Any) -> dict[str, Any]:
    """The interaction settings a profile implies.

    paper (1M steps) and quick (200k): the defaults (PPO-paper MuJoCo settings) with the
    profile's budget and the :data:`FAST_SPLIT` rollout split.  Budgets of at most one
    standard rollout (smoke: 2,048 steps, a plumbing check whose numbers mean nothing): two
    envs of 1,024 steps, so the budget is exactly one PPO update and the multi-env path is
    exercised, and 2 PPO epochs instead of 10 to keep the test suite fast.
    """
    budget = int(profile.env_steps)
    out: dict[str, Any] = {"env_steps": budget}
    if budget <= InteractionConfig.ppo_n_steps:
        out.update(n_envs=2, ppo_n_steps=max(budget // 2, 1), ppo_n_epochs=2)
    else:
        out.update(FAST_SPLIT)
    return out


def scaled(paper_value: int, profile: Any, minimum: int = 1) -> int:
    """A pre-training budget scaled like the profile's BC epochs (paper 500, quick 100 ...)."""
    return max(int(minimum), int(round(paper_value * profile.epochs / PAPER_EPOCHS)))


def configure_interaction(cls: type, profile: Any, overrides: dict[str, Any],
                          scaled_fields: dict[str, tuple[int, int]] | None = None) -> Any:
    """``cls()`` with the profile's interaction settings, the method's scaled pre-training
    budgets (``{field: (paper value, minimum)}``), then the cell's overrides."""
    changes = profile_overrides(profile)
    for name, (paper_value, minimum) in (scaled_fields or {}).items():
        changes[name] = scaled(paper_value, profile, minimum)
    changes.update(overrides or {})
    return dataclasses.replace(cls(), **changes)


class InteractionMethod(Method):
    """Base of the methods that train a policy by interacting with the environment.

    ``configure`` applies the profile's interaction settings, then the pre-training budgets
    named in :attr:`scaled_fields` (``{field: (paper value, minimum)}``, scaled like the
    profile's BC epochs), then the cell's overrides.
    """

    kind: ClassVar[str] = "imitation"
    needs: ClassVar[frozenset[str]] = frozenset({Info.PAIRS, Info.ENV})
    scaled_fields: ClassVar[dict[str, tuple[int, int]]] = {}
    #: for dry-run estimates: training seconds per env step on Hopper with the profiles'
    #: rollout split, per learner, and pre-training seconds at the paper profile's budgets
    #: (scaled like them); each method sets its own, measured (see its class)
    step_seconds: ClassVar[dict[str, float]] = {"ppo": 1 / 2_200}
    pretrain_seconds: ClassVar[float] = 0.0

    @classmethod
    def configure(cls, profile: Any, overrides: dict[str, Any]) -> Any:
        """Profile interaction settings, scaled pre-training budgets, then the overrides."""
        return configure_interaction(cls.Config, profile, overrides, cls.scaled_fields)

    @classmethod
    def estimate_seconds(cls, profile: Any, cell: Any) -> float:
        """Env steps x (the method's Hopper cost per step, corrected for the split and for
        the task's env step time) + its pre-training, scaled like the profile's budgets."""
        from bench.harness.rates import env_step_extra_seconds, split_slowdown

        cfg = cls.configure(profile, dict(cell.overrides))
        learner = getattr(cfg, "rl_algo", "ppo")
        per_step = cls.step_seconds.get(learner, max(cls.step_seconds.values()))
        per_step = per_step * split_slowdown(cfg.n_envs) + env_step_extra_seconds(cell.task)
        steps = schedule(cfg, int(cfg.env_steps)).env_steps
        return steps * per_step + cls.pretrain_seconds * profile.epochs / PAPER_EPOCHS

    @classmethod
    def estimate_basis(cls) -> str:
        rates = ", ".join(f"{k.upper()} {1 / v:,.0f} env steps/s"
                          for k, v in cls.step_seconds.items())
        pre = (f" + {cls.pretrain_seconds / 60:.1f} min pre-training at the paper budget"
               if cls.pretrain_seconds else "")
        return f"{rates} on Hopper at the profiles' split{pre} (published table1 records)"


# --------------------------------------------------------------------------------------------
# environments, budget and PPO


def env_budget(cfg: InteractionConfig, data: MethodInput) -> int:
    """The env steps this fit may use: the config's, capped by the harness's budget."""
    budget = int(cfg.env_steps)
    if data.env_step_budget > 0:
        budget = min(budget, int(data.env_step_budget))
    return budget


@dataclass(frozen=True)
class Schedule:
    """How a budget is spent: ``n_rounds`` PPO rollouts of ``n_steps`` x ``n_envs`` steps."""

    n_envs: int
    n_steps: int
    n_rounds: int

    @property
    def rollout(self) -> int:
        return self.n_envs * self.n_steps

    @property
    def env_steps(self) -> int:
        return self.rollout * self.n_rounds


def schedule(cfg: InteractionConfig, budget: int) -> Schedule:
    """Whole rollouts within ``budget``; a budget below one rollout shrinks the rollout."""
    n_envs = min(cfg.n_envs, max(budget, 1))
    n_steps = min(cfg.ppo_n_steps, max(budget // n_envs, 1))
    rounds = budget // (n_steps * n_envs)
    if rounds < 1:
        raise ValueError(f"an env-step budget of {budget} cannot pay for one PPO rollout")
    return Schedule(n_envs, n_steps, rounds)


def make_venv(data: MethodInput, n_envs: int, seed: int) -> DummyVecEnv:
    """``n_envs`` fresh training environments from ``data.make_env`` (env i seeded seed + i at
    its first reset; later resets continue each env's own generator, so runs repeat)."""
    venv = DummyVecEnv([data.make_env for _ in range(n_envs)])
    venv.seed(seed)
    return venv


class _FixedHorizonCheck(VecEnvWrapper):
    """Raises when an episode ends by termination instead of the time limit."""

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rews, dones, infos = self.venv.step_wait()
        for done, info in zip(dones, infos):
            if done and not info.get("TimeLimit.truncated", False):
                raise ValueError("an episode terminated before its time limit, but horizon="
                                 "'fixed' refuses variable-length episodes; use "
                                 "horizon='variable' (see baselines/_interaction.py)")
        return obs, rews, dones, infos


def reward_venv(venv: VecEnv, reward_fn: Callable, cfg: InteractionConfig) -> VecNormalize:
    """``venv`` with its reward replaced by ``reward_fn(obs, acts, next_obs, dones)`` (on raw
    observations and the clipped actions the env received), then the horizon check, then
    the observation/reward normalisation the PPO policy sees."""
    from imitation.rewards.reward_wrapper import RewardVecEnvWrapper

    wrapped: VecEnv = RewardVecEnvWrapper(venv, reward_fn)
    if cfg.horizon == "fixed":
        wrapped = _FixedHorizonCheck(wrapped)
    return normalizer(wrapped, cfg)


def normalizer(venv: VecEnv, cfg: InteractionConfig) -> VecNormalize:
    """The policy-side ``VecNormalize`` (a pass-through when both flags are off)."""
    return VecNormalize(venv, norm_obs=cfg.normalize_obs, norm_reward=cfg.normalize_reward,
                        clip_obs=cfg.clip_obs, clip_reward=cfg.vecnorm_reward_clip,
                        gamma=cfg.ppo_gamma)


class BudgetLinearDecay:
    """A learning rate falling linearly from ``lr`` to 0 over ``budget`` env steps of ``model``.

    SB3's own progress counter restarts at every ``learn`` call, and the GAIL family calls
    ``learn`` once per rollout, so the decay reads the model's step count instead.
    """

    def __init__(self, lr: float, budget: int) -> None:
        self.lr, self.budget, self.model = float(lr), max(int(budget), 1), None

    def __call__(self, progress_remaining: float) -> float:
        # SB3 sets the rate in train(), after the rollout's steps were counted: update j
        # (from 0) must run at lr * (1 - j / n_updates), as the DRIL repository's does
        model = self.model
        done = 0 if model is None else max(0, model.num_timesteps - model.n_steps * model.n_envs)
        return self.lr * max(0.0, 1.0 - done / self.budget)


def minibatch(cfg: InteractionConfig, sched: Schedule) -> int:
    """The learner's minibatch: ``ppo_batch_size``, at most one rollout."""
    return min(cfg.ppo_batch_size, sched.rollout)


def policy_kwargs(cfg: InteractionConfig) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` of the learner: separate actor and critic of ``ppo_net_arch``."""
    arch = list(cfg.ppo_net_arch)
    return dict(net_arch=dict(pi=arch, vf=arch), activation_fn=ACTIVATIONS[cfg.ppo_activation],
                log_std_init=cfg.ppo_log_std_init)


def make_ppo(cfg: InteractionConfig, venv: VecEnv, sched: Schedule, seed: int,
             cls: type[PPO] = PPO, **extra: Any) -> PPO:
    """SB3 PPO with ``cfg``'s settings on ``venv`` (seeded: torch, numpy, action space, env)."""
    lr: Any = cfg.ppo_learning_rate
    if cfg.ppo_lr_schedule == "linear":
        lr = BudgetLinearDecay(cfg.ppo_learning_rate, sched.env_steps)
    model = cls(
        "MlpPolicy", venv, n_steps=sched.n_steps,
        batch_size=minibatch(cfg, sched), n_epochs=cfg.ppo_n_epochs,
        learning_rate=lr, gamma=cfg.ppo_gamma,
        gae_lambda=cfg.ppo_gae_lambda, clip_range=cfg.ppo_clip_range,
        ent_coef=cfg.ppo_ent_coef, vf_coef=cfg.ppo_vf_coef, clip_range_vf=cfg.ppo_clip_range_vf,
        max_grad_norm=cfg.ppo_max_grad_norm,
        policy_kwargs=policy_kwargs(cfg), seed=seed, device="cpu", verbose=0, **extra)
    if isinstance(lr, BudgetLinearDecay):
        lr.model = model
    return model


LEARNERS = ("ppo", "trpo")


@dataclass(frozen=True)
class LearnerChoice:
    """The RL learner of a method whose reference used TRPO (2IWIL and IC-GAIL).

    Mixed into a config beside :class:`InteractionConfig`, whose ``ppo_*`` fields also set
    the shared values of TRPO (rollout ``ppo_n_steps`` x ``n_envs``, ``ppo_gamma``,
    ``ppo_gae_lambda``, ``ppo_net_arch``, ``ppo_activation``, ``ppo_log_std_init``, and the
    critic's Adam ``ppo_learning_rate`` and minibatch ``ppo_batch_size``).  PPO-only fields
    (``ppo_lr_schedule``, ``ppo_clip_range_vf``) must stay at their defaults under TRPO;
    ``ppo_n_epochs``, ``ppo_clip_range``, ``ppo_ent_coef``, ``ppo_vf_coef`` and
    ``ppo_max_grad_norm`` have no TRPO meaning and are not read.

    Attributes:
        rl_algo: ``"ppo"`` (SB3; the default, shared with the other methods) or ``"trpo"``
            (SB3-contrib's ``TRPO``: a natural-gradient step within a KL trust region).
        trpo_target_kl: the trust region's KL bound (Wu et al.'s reference: ``max_kl`` 0.01).
        trpo_cg_damping: the Fisher-vector product's damping (reference 0.1).
        trpo_cg_max_steps: conjugate-gradient iterations (SB3-contrib 15; reference 10).
        trpo_line_search_shrinking_factor: step shrink per backtracking try (SB3-contrib 0.8;
            the reference halves).  The reference accepts a try when its improvement is at
            least 0.1 of the expected one; SB3-contrib when the surrogate improves and the KL
            is within the bound (a named deviation, not an option).
        trpo_n_critic_updates: passes of minibatches of ``ppo_batch_size`` over the rollout
            for the value net, per update (SB3-contrib 10; the reference one pass of 30
            minibatches, Adam 3e-4).
    """

    rl_algo: str = "ppo"
    trpo_target_kl: float = 0.01
    trpo_cg_damping: float = 0.1
    trpo_cg_max_steps: int = 15
    trpo_line_search_shrinking_factor: float = 0.8
    trpo_n_critic_updates: int = 10

    def check_learner(self) -> None:
        """Refuse an unknown learner and PPO-only settings under TRPO (call from
        ``__post_init__``)."""
        if self.rl_algo not in LEARNERS:
            raise ValueError(f"rl_algo must be one of {LEARNERS}, got {self.rl_algo!r}")
        for name in ("trpo_cg_max_steps", "trpo_n_critic_updates"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        for name in ("trpo_target_kl", "trpo_cg_damping"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 0 < self.trpo_line_search_shrinking_factor < 1:
            raise ValueError("trpo_line_search_shrinking_factor must lie in (0, 1), got "
                             f"{self.trpo_line_search_shrinking_factor!r}")
        if self.rl_algo == "trpo":
            if getattr(self, "ppo_lr_schedule", "constant") != "constant":
                raise ValueError("ppo_lr_schedule='linear' is PPO's; with rl_algo='trpo' "
                                 "leave it 'constant'")
            if getattr(self, "ppo_clip_range_vf", None) is not None:
                raise ValueError("ppo_clip_range_vf is PPO's; with rl_algo='trpo' leave it "
                                 "None")


def make_trpo(cfg: Any, venv: VecEnv, sched: Schedule, seed: int) -> Any:
    """SB3-contrib TRPO with ``cfg``'s settings on ``venv`` (seeded like :func:`make_ppo`)."""
    from sb3_contrib import TRPO

    with warnings.catch_warnings():
        # 5,000 / 167 leaves a short last minibatch, as the reference's 30 slices do
        warnings.filterwarnings("ignore", message="You have specified a mini-batch size")
        return TRPO(
            "MlpPolicy", venv, n_steps=sched.n_steps, batch_size=minibatch(cfg, sched),
            learning_rate=cfg.ppo_learning_rate, gamma=cfg.ppo_gamma,
            gae_lambda=cfg.ppo_gae_lambda, target_kl=cfg.trpo_target_kl,
            cg_damping=cfg.trpo_cg_damping, cg_max_steps=cfg.trpo_cg_max_steps,
            line_search_shrinking_factor=cfg.trpo_line_search_shrinking_factor,
            n_critic_updates=cfg.trpo_n_critic_updates, policy_kwargs=policy_kwargs(cfg),
            seed=seed, device="cpu", verbose=0)


def make_learner(cfg: InteractionConfig, venv: VecEnv, sched: Schedule, seed: int) -> Any:
    """PPO, or TRPO where the config chooses it (:class:`LearnerChoice`)."""
    if getattr(cfg, "rl_algo", "ppo") == "trpo":
        return make_trpo(cfg, venv, sched, seed)
    return make_ppo(cfg, venv, sched, seed)


def learner_grad_steps(cfg: InteractionConfig, sched: Schedule) -> int:
    """Optimiser steps of the learner: PPO's minibatch steps, or TRPO's one policy step plus
    its critic's minibatch steps per rollout."""
    if getattr(cfg, "rl_algo", "ppo") == "trpo":
        per_epoch = math.ceil(sched.rollout / minibatch(cfg, sched))
        return sched.n_rounds * (1 + cfg.trpo_n_critic_updates * per_epoch)
    return ppo_grad_steps(cfg, sched)


def run_ppo_on_reward(cfg: InteractionConfig, data: MethodInput, reward_fn: Callable, *,
                      ppo_cls: type[PPO] = PPO,
                      before_learn: Callable[[PPO, VecNormalize], dict] | None = None,
                      after_learn: Callable[[PPO], tuple[int, dict]] | None = None
                      ) -> FitResult:
    """PPO on a learned reward within the env-step budget (DRIL, T-REX).

    Budget, whole-rollout schedule, training envs, the reward wrapper and normalisation
    (:func:`reward_venv`), PPO (``ppo_cls``), learning, the budget check and the harness's
    policy adapter.  ``before_learn(ppo, env)`` runs after PPO is built (a warm start, say)
    and returns info entries; ``after_learn(ppo)`` returns (extra gradient steps, info).
    """
    budget = env_budget(cfg, data)
    sched = schedule(cfg, budget)
    venv = make_venv(data, sched.n_envs, data.seed)
    env = reward_venv(venv, reward_fn, cfg)
    ppo = make_ppo(cfg, env, sched, data.seed, cls=ppo_cls)
    info: dict[str, Any] = {"rounds": sched.n_rounds, "rollout": sched.rollout,
                            "horizon": cfg.horizon}
    if before_learn is not None:
        info.update(before_learn(ppo, env))
    ppo.learn(total_timesteps=sched.env_steps)
    used = check_budget(ppo.num_timesteps, budget)
    grad = ppo_grad_steps(cfg, sched)
    if after_learn is not None:
        extra, more = after_learn(ppo)
        grad += extra
        info.update(more)
    return FitResult(SB3PolicyAdapter.from_model(ppo, data.action_space), grad_steps=grad,
                     env_steps=used, info=info)


def ppo_grad_steps(cfg: InteractionConfig, sched: Schedule) -> int:
    """Optimiser steps PPO took: epochs x minibatches per rollout, per round."""
    per_epoch = math.ceil(sched.rollout / minibatch(cfg, sched))
    return sched.n_rounds * cfg.ppo_n_epochs * per_epoch


def check_budget(used: int, budget: int) -> int:
    """``used`` if it is within ``budget`` (a method overspending is a bug, not a result)."""
    if used > budget:
        raise RuntimeError(f"used {used} env steps, over the budget of {budget}")
    return int(used)


# --------------------------------------------------------------------------------------------
# the harness's view of a trained SB3 policy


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


# --------------------------------------------------------------------------------------------
# demonstrations as arrays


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


# --------------------------------------------------------------------------------------------
# adversarial imitation (imitation's GAIL, and a weighted discriminator for 2IWIL / IC-GAIL)


@dataclass(frozen=True)
class AdversarialConfig(InteractionConfig):
    """Discriminator settings of the GAIL family (defaults: the Wu et al. 2019 reference).

    Attributes:
        disc_hidden: hidden widths of imitation's ``BasicRewardNet`` on (s, a), inputs
            normalised by ``RunningNorm`` (reference discriminator: 2 x 100 tanh).
        disc_activation: ``"tanh"`` (reference) or ``"relu"``.
        disc_lr: Adam learning rate of the discriminator (reference: 1e-3).
        demo_batch_size: demonstration (and agent) samples per discriminator update; capped
            by the rollout and the demonstrations available (the reference updates on a
            whole iteration's agent samples against as many demonstration samples).
        n_disc_updates_per_round: discriminator steps after each PPO rollout (reference: one
            per policy iteration); used when ``disc_epochs`` is 0.
        disc_input_norm: imitation's ``RunningNorm`` on the discriminator's (s, a) inputs
            (True, imitation's default); False feeds raw observations and actions, as the
            DRIL repository's discriminator sees them.
        disc_epochs: when > 0, each round trains the discriminator for this many passes over
            the rollout's agent samples in minibatches of ``demo_batch_size`` (each step
            draws its agent samples at random from the rollout, imitation's replay buffer);
            the first ``disc_warmup_rounds`` rounds take ``disc_warmup_epochs`` passes
            (DRIL repository: 5 epochs, 10 in the first 10 updates, minibatch 128).
    """

    disc_hidden: tuple[int, ...] = (100, 100)
    disc_activation: str = "tanh"
    disc_lr: float = 1e-3
    demo_batch_size: int = 2048
    n_disc_updates_per_round: int = 1
    disc_input_norm: bool = True
    disc_epochs: int = 0
    disc_warmup_rounds: int = 0
    disc_warmup_epochs: int = 0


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


def run_adversarial(cfg: AdversarialConfig, data: MethodInput, demonstrations: Any,
                    n_demo_rows: int, trainer_cls: type | None = None,
                    **trainer_kwargs: Any) -> FitResult:
    """Train imitation's GAIL (or ``trainer_cls``) with SB3 PPO within the env-step budget."""
    from imitation.algorithms.adversarial.gail import GAIL
    from imitation.util import logger as imit_logger
    from imitation.util import networks

    budget = env_budget(cfg, data)
    sched = schedule(cfg, budget)
    torch.manual_seed(data.seed)
    venv = make_venv(data, sched.n_envs, data.seed)
    ppo = make_learner(cfg, venv, sched, data.seed)
    reward_net = basic_reward_net(cfg, data)
    batch = max(1, min(cfg.demo_batch_size, sched.rollout, n_demo_rows))
    cls = trainer_cls or GAIL
    with tempfile.TemporaryDirectory(prefix="noisyil-gail-") as tmp:
        trainer = cls(
            demonstrations=demonstrations, demo_batch_size=batch, venv=venv, gen_algo=ppo,
            reward_net=reward_net, n_disc_updates_per_round=cfg.n_disc_updates_per_round,
            disc_opt_kwargs={"lr": cfg.disc_lr}, gen_train_timesteps=sched.rollout,
            custom_logger=imit_logger.configure(tmp, format_strs=[]),
            allow_variable_horizon=cfg.horizon == "variable", **trainer_kwargs)
        # the policy sees normalised observations; the discriminator's buffer stays raw
        ppo.set_env(normalizer(trainer.venv_train, cfg))
        disc_losses = []
        for r in range(sched.n_rounds):
            trainer.train_gen(sched.rollout)
            for _ in range(disc_updates(cfg, r, sched.rollout, batch)):
                with networks.training(trainer.reward_train):
                    disc_losses.append(trainer.train_disc()["disc_loss"])
    used = check_budget(ppo.num_timesteps, budget)
    info = {"rounds": sched.n_rounds, "rollout": sched.rollout, "demo_batch_size": batch,
            "disc_loss_first": disc_losses[0], "disc_loss_last": disc_losses[-1],
            "horizon": cfg.horizon, "learner": type(ppo).__name__}
    grad = learner_grad_steps(cfg, sched) + len(disc_losses)
    return FitResult(SB3PolicyAdapter.from_model(ppo, data.action_space), grad_steps=grad,
                     env_steps=used, info=info)
