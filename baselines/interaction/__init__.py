"""Shared parts of the environment-interaction baselines of Table 1 (GAIL, DRIL, 2IWIL,
IC-GAIL, T-REX).  What lives where:

* :mod:`~baselines.interaction.config`: ``InteractionConfig`` (budget, environments, PPO),
  its values per profile (``profile_overrides``, ``FAST_SPLIT``), pre-training budgets scaled
  like the profile (``scaled``), the TRPO ``LearnerChoice`` and the GAIL family's
  ``AdversarialConfig``.
* :mod:`~baselines.interaction.method`: ``InteractionMethod``, the harness base class
  (configure per profile, dry-run estimates).
* :mod:`~baselines.interaction.envs`: the environment stack (vector env, learned-reward
  wrapper, fixed-horizon check, ``VecNormalize``) and the variable-horizon decision.
* :mod:`~baselines.interaction.learners`: the env-step budget and its whole-rollout
  ``schedule``, PPO / TRPO construction, learning-rate decay, gradient-step accounting and
  ``run_on_reward`` (DRIL, T-REX, ``rl-env-reward``).
* :mod:`~baselines.interaction.policy`: ``SB3PolicyAdapter``, the harness's view of a trained
  SB3 policy.
* :mod:`~baselines.interaction.demos`: demonstrations as arrays (pair features, episode ends,
  imitation transitions).
* :mod:`~baselines.interaction.adversarial`: the discriminator convention, the weighted
  discriminator loss and GAIL subclass (2IWIL, IC-GAIL) and ``run_adversarial``.

The package itself imports nothing, so naming one part loads only what that part needs.
"""
