"""GAIL (Ho & Ermon 2016) on all noisy demonstrations, no screening (Table 1's GAIL column).

imitation 1.0.1's ``GAIL`` with a ``BasicRewardNet`` discriminator on (s, a) (inputs
normalised by ``RunningNorm``) and SB3 PPO as the generator; shared plumbing, PPO settings,
the variable-horizon choice and the discriminator convention are in
``baselines/_interaction.py``.

Discriminator convention (imitation's): logit high = demonstration (label 1), agent label 0;
the PPO reward is ``-log(1 - D) = softplus(logit)``, so demo-like pairs are rewarded more.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from baselines._interaction import (
    AdversarialConfig,
    InteractionMethod,
    demo_transitions,
    run_adversarial,
)
from bench.harness.methods import FitResult, MethodInput, register_method


@dataclass(frozen=True)
class GAILConfig(AdversarialConfig):
    """GAIL's settings: exactly the shared interaction and discriminator settings."""


@register_method
class GAILMethod(InteractionMethod):
    """GAIL with imitation's trainer; every demonstration pair is treated as expert."""

    name = "gail"
    description = "GAIL (imitation + SB3 PPO) on all noisy demonstrations, no screening"
    Config: ClassVar[type] = GAILConfig

    def fit(self, data: MethodInput) -> FitResult:
        """Adversarial training within ``data.env_step_budget`` env steps."""
        demos = demo_transitions(data)
        return run_adversarial(self.config, data, demos, len(demos))
