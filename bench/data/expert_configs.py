"""PPO settings used to train each shipped expert.

Starting point: rl-baselines3-zoo's ``hyperparams/ppo.yml`` (MuJoCo ``-v3`` entries, which the
zoo reuses for ``-v4``).  Where that start is known to fail here, the deviation is named in
``note`` and written into the expert's card.  ``normalize`` means VecNormalize on
observations (and rewards during training); the observation statistics ship with the expert.

:data:`SETTINGS` holds settings that apply to any task, for candidates trained with
``bench experts train TASK --settings NAME`` (e.g. named experts of another strength).
"""

from __future__ import annotations

from typing import Any

# rl-zoo's ``mujoco-defaults`` used for Ant: PPO defaults under VecNormalize.
PPO_CONFIGS: dict[str, dict[str, Any]] = {
    "Hopper-v4": {
        # rl-zoo's tuned Hopper entry ends at the "stand still for the alive bonus" optimum
        # (return ~1,000) on this stack; the PPO paper's MuJoCo settings reached ~2,700.
        "note": "PPO-paper MuJoCo settings instead of rl-zoo's Hopper entry (see module doc)",
        "n_timesteps": 1_000_000,
        "normalize": True,
        "n_envs": 1,
        "ppo": dict(n_steps=2048, batch_size=64, n_epochs=10, learning_rate=3e-4, gamma=0.99,
                    gae_lambda=0.95, clip_range=0.2, ent_coef=0.0),
        "policy_kwargs": {},
    },
    "HalfCheetah-v4": {
        "note": "rl-zoo HalfCheetah-v3 entry",
        "n_timesteps": 1_000_000,
        "normalize": True,
        "n_envs": 1,
        "ppo": dict(batch_size=64, n_steps=512, gamma=0.98, learning_rate=2.0633e-05,
                    ent_coef=0.000401762, clip_range=0.1, n_epochs=20, gae_lambda=0.92,
                    max_grad_norm=0.8, vf_coef=0.58096),
        "policy_kwargs": dict(log_std_init=-2, ortho_init=False, activation_fn="relu",
                              net_arch=dict(pi=[256, 256], vf=[256, 256])),
    },
    "Walker2d-v4": {
        "note": "rl-zoo Walker2d-v3 entry",
        "n_timesteps": 1_000_000,
        "normalize": True,
        "n_envs": 1,
        "ppo": dict(batch_size=32, n_steps=512, gamma=0.99, learning_rate=5.05041e-05,
                    ent_coef=0.000585045, clip_range=0.1, n_epochs=20, gae_lambda=0.95,
                    max_grad_norm=1.0, vf_coef=0.871923),
        "policy_kwargs": {},
    },
    "Ant-v4": {
        "note": "rl-zoo Ant-v3 entry (mujoco-defaults: PPO defaults, normalize)",
        "n_timesteps": 1_000_000,
        "normalize": True,
        "n_envs": 1,
        "ppo": {},
        "policy_kwargs": {},
    },
    "CartPole-v1": {
        "note": "rl-zoo CartPole-v1 entry",
        "n_timesteps": 100_000,
        "normalize": False,
        "n_envs": 8,
        "ppo": dict(n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20,
                    ent_coef=0.0, learning_rate="lin_0.001", clip_range="lin_0.2"),
        "policy_kwargs": {},
    },
    "Acrobot-v1": {
        "note": "rl-zoo Acrobot-v1 entry",
        "n_timesteps": 1_000_000,
        "normalize": True,
        "n_envs": 16,
        "ppo": dict(n_steps=256, gae_lambda=0.94, gamma=0.99, n_epochs=4, ent_coef=0.0),
        "policy_kwargs": {},
    },
    "MountainCar-v0": {
        "note": "rl-zoo MountainCar-v0 entry",
        "n_timesteps": 1_000_000,
        "normalize": True,
        "n_envs": 16,
        "ppo": dict(n_steps=16, gae_lambda=0.98, gamma=0.99, n_epochs=4, ent_coef=0.0),
        "policy_kwargs": {},
    },
    "LunarLander-v2": {
        "note": "rl-zoo LunarLander-v2 entry",
        "n_timesteps": 1_000_000,
        "normalize": False,
        "n_envs": 16,
        "ppo": dict(n_steps=1024, batch_size=64, gae_lambda=0.98, gamma=0.999, n_epochs=4,
                    ent_coef=0.01),
        "policy_kwargs": {},
    },
}


#: task-independent PPO settings (``bench experts train --settings NAME``)
SETTINGS: dict[str, dict[str, Any]] = {
    # what a PPO user of 2020 had without tuning: SB3's PPO defaults (n_steps 2048, batch 64,
    # 10 epochs, lr 3e-4, clip 0.2, GAE 0.95, 64 x 64 tanh nets) on raw observations, 1M steps
    "sb3-default": {
        "note": "stable-baselines3 PPO defaults, no VecNormalize, 1M steps",
        "n_timesteps": 1_000_000,
        "normalize": False,
        "n_envs": 1,
        "ppo": {},
        "policy_kwargs": {},
    },
}


def ppo_settings(task: str, settings: str | None = None) -> dict[str, Any]:
    """The PPO settings a candidate of ``task`` trains with: the task's own entry of
    :data:`PPO_CONFIGS`, or the named entry of :data:`SETTINGS`."""
    if settings is None:
        return PPO_CONFIGS[task]
    return SETTINGS[settings]
