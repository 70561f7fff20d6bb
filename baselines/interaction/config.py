"""Settings of the environment-interaction baselines: the shared config, its values per
profile, the pre-training budgets scaled like the profile, the TRPO learner choice and the
adversarial (GAIL family) discriminator settings.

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
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from bench.data.sb3_parts import ACTIVATIONS
from bench.harness.methods import MethodConfig

HORIZONS = ("variable", "fixed")
LR_SCHEDULES = ("constant", "linear")
PAPER_EPOCHS = 500  # the paper profile's BC epochs: the yardstick of scaled pre-training budgets


@dataclass(frozen=True)
class InteractionConfig(MethodConfig):
    """Settings every interaction method shares: budget, environments, PPO learner.

    PPO defaults are the classic MuJoCo settings of the PPO paper (Schulman et al. 2017,
    Table 3: horizon 2048, Adam 3e-4, 10 epochs, minibatch 64, gamma 0.99, GAE lambda 0.95,
    clip 0.2), which are also OpenAI baselines' ``ppo2`` MuJoCo defaults (the learner of the
    T-REX reference, with ``vf_coef`` 0.5 and gradient-norm clip 0.5, value net separate) and
    the DRIL reference's ``continous-control`` settings, minus two settings of both references
    that Table 1's rows add (``PAPER_TREX``, ``PAPER_DRIL``): the linear learning-rate decay
    and the clipped value loss;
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
        horizon: ``"variable"`` or ``"fixed"`` (see :mod:`baselines.interaction.envs`).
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
        ppo_lr_horizon: env steps over which the linear decay reaches 0 (None: the run's
            budget).  The DRIL repository decays over its own budget (MuJoCo: 20M env steps
            for DRIL, 10M for its GAIL), so under a shorter budget its rate hardly falls.
        ppo_clip_range_vf: SB3's value-function clip (None: unclipped, SB3's default). The DRIL
            repository clips with PPO's 0.2 and takes the max of the clipped and unclipped
            losses; SB3 uses the clipped one alone (a named deviation).
        vecnorm_reward_clip: ``VecNormalize``'s clip of the normalised reward (its default
            10); the DRIL repository's GAIL does not clip (set a large value).
        rollout_mode_prob: the probability that a rollout step takes the policy's mean action
            instead of a sample (per environment and step; 0: always sample, SB3's way).  The
            DRIL repository's policy does so at 10% of its steps (``epsilon = 0.1``,
            hard-coded, for DRIL and its GAIL).  PPO only.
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
    ppo_lr_horizon: int | None = None
    ppo_clip_range_vf: float | None = None
    vecnorm_reward_clip: float = 10.0
    rollout_mode_prob: float = 0.0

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
        if self.ppo_lr_horizon is not None and (
                isinstance(self.ppo_lr_horizon, bool) or not isinstance(self.ppo_lr_horizon, int)
                or self.ppo_lr_horizon < 1):
            raise ValueError("ppo_lr_horizon must be a positive number of env steps or None, "
                             f"got {self.ppo_lr_horizon!r}")
        if self.ppo_lr_horizon is not None and self.ppo_lr_schedule != "linear":
            raise ValueError("ppo_lr_horizon sets the linear decay's length; it needs "
                             "ppo_lr_schedule='linear'")
        if not 0.0 <= self.rollout_mode_prob <= 1.0:
            raise ValueError("rollout_mode_prob must lie in [0, 1], got "
                             f"{self.rollout_mode_prob!r}")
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


LEARNERS = ("ppo", "trpo")


@dataclass(frozen=True)
class LearnerChoice:
    """The RL learner of a method whose reference used TRPO (2IWIL and IC-GAIL).

    Mixed into a config beside :class:`InteractionConfig`, whose ``ppo_*`` fields also set
    the shared values of TRPO (rollout ``ppo_n_steps`` x ``n_envs``, ``ppo_gamma``,
    ``ppo_gae_lambda``, ``ppo_net_arch``, ``ppo_activation``, ``ppo_log_std_init``, and the
    critic's Adam ``ppo_learning_rate`` and minibatch ``ppo_batch_size``).  PPO-only fields
    (``ppo_lr_schedule``, ``ppo_lr_horizon``, ``ppo_clip_range_vf``, ``rollout_mode_prob``)
    must stay at their defaults under TRPO;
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
            if getattr(self, "rollout_mode_prob", 0.0) != 0.0:
                raise ValueError("rollout_mode_prob is PPO's; with rl_algo='trpo' leave it 0")
            if getattr(self, "ppo_clip_range_vf", None) is not None:
                raise ValueError("ppo_clip_range_vf is PPO's; with rl_algo='trpo' leave it "
                                 "None")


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
