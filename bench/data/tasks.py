"""The task registry: which environments the benchmark runs, and what each one knows.

A :class:`Task` names its gymnasium environment, its action bound ``u`` (Box tasks), the
folder of its expert and, once the expert has been measured, its reference returns for score
normalisation (read from the expert's card, so they always match the shipped expert).
"""

from __future__ import annotations

import copy
import json
import os
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from bench.core.errors import ExpertError
from bench.core.provenance import REPO_ROOT
from bench.core.registry import Registry
from bench.data import acrobot

EXPERTS_DIR = Path(os.environ.get("NOISYIL_EXPERTS", REPO_ROOT / "datasets" / "experts"))

if acrobot.ENV_ID not in gym.registry:
    gym.register(
        id=acrobot.ENV_ID,
        entry_point="bench.data.acrobot:PatchedAcrobotEnv",
        max_episode_steps=500,
        reward_threshold=-100.0,
    )


#: spaces per env id, read once per process (see :meth:`Task.spaces`)
_SPACES: dict[str, tuple[gym.Space, gym.Space]] = {}


@dataclass(frozen=True)
class Task:
    """One benchmark task.

    Attributes:
        name: the public name (the upstream gymnasium id, e.g. ``"Hopper-v4"``).
        env_id: the id actually passed to ``gym.make`` (differs only for patched envs).
        family: ``"mujoco"`` or ``"classic"``.
    """

    name: str
    env_id: str
    family: str

    def __post_init__(self) -> None:
        if self.family not in ("mujoco", "classic"):
            raise ValueError(f"task family must be 'mujoco' or 'classic', got {self.family!r}")

    def make_env(self, **kwargs) -> gym.Env:
        """A fresh environment instance (with its registered time limit)."""
        return gym.make(self.env_id, **kwargs)

    @property
    def slug(self) -> str:
        """Lower-case name without version dots, usable in file names and dataset ids."""
        return self.name.lower().replace(".", "")

    @property
    def expert_dir(self) -> Path:
        """Folder of the shipped expert: weights, normalisation statistics and card."""
        return EXPERTS_DIR / self.name

    def spaces(self) -> tuple[gym.Space, gym.Space]:
        """(observation space, action space), read once from a throwaway env instance
        (building a MuJoCo env parses its XML: a few ms, which a suite of 1,000 cells asks
        for several times per cell); copies, so callers cannot change the cached ones."""
        if self.env_id not in _SPACES:
            env = self.make_env()
            try:
                _SPACES[self.env_id] = (env.observation_space, env.action_space)
            finally:
                env.close()
        obs_space, act_space = _SPACES[self.env_id]
        return copy.deepcopy(obs_space), copy.deepcopy(act_space)

    @property
    def discrete(self) -> bool:
        """True for tasks with a ``Discrete`` action space."""
        return isinstance(self.spaces()[1], gym.spaces.Discrete)

    def action_bound(self) -> np.ndarray | None:
        """The bound ``u`` of U(-u, u) (the Box's high); ``None`` for discrete tasks."""
        space = self.spaces()[1]
        return None if isinstance(space, gym.spaces.Discrete) else np.asarray(space.high)

    def stand_still_return(self) -> float | None:
        """Return of a full episode spent standing still: the alive bonus alone.

        Hopper, Walker2d and Ant pay 1 per step while healthy (1,000 over the time limit);
        HalfCheetah pays none (0).  A learner that scores about this much may not move at
        all, which the score alone cannot show.  None for the classic-control tasks.
        """
        if self.family != "mujoco":
            return None
        env = self.make_env()
        try:
            return float(getattr(env.unwrapped, "_healthy_reward", 0.0) or 0.0) * float(
                env.spec.max_episode_steps)
        finally:
            env.close()

    def card(self) -> dict:
        """The expert's card (raises a one-line error naming the fix when it is missing)."""
        path = self.expert_dir / "card.json"
        if not path.exists():
            started = (self.expert_dir / "_checkpoints" / "model.zip").exists()
            resume = " --resume" if started else ""
            raise ExpertError(
                f"no expert for {self.name} at {self.expert_dir}; train a candidate with "
                f"`bench experts train {self.name}{resume}` and promote it"
            )
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ExpertError(f"the card of {self.name} ({path}) cannot be read ({exc}); "
                              f"restore it with `git checkout -- {path}`") from None

    def reference_returns(self) -> tuple[float, float]:
        """(random return, expert return) used to normalise scores."""
        refs = self.card().get("references")
        if not refs:
            raise ExpertError(
                f"expert card of {self.name} has no reference returns; "
                f"run `bench experts eval {self.name} --write-card`"
            )
        return float(refs["random"]["mean"]), float(refs["expert"]["mean"])

    def normalize(self, ret: float | np.ndarray) -> float | np.ndarray:
        """Normalised score (R - R_random) / (R_expert - R_random)."""
        r_random, r_expert = self.reference_returns()
        return (np.asarray(ret) - r_random) / (r_expert - r_random)


TASKS: Registry[Task] = Registry("task")

for _name, _env_id, _family in [
    ("Hopper-v4", "Hopper-v4", "mujoco"),
    ("HalfCheetah-v4", "HalfCheetah-v4", "mujoco"),
    ("Walker2d-v4", "Walker2d-v4", "mujoco"),
    ("Ant-v4", "Ant-v4", "mujoco"),
    ("CartPole-v1", "CartPole-v1", "classic"),
    ("Acrobot-v1", acrobot.ENV_ID, "classic"),
    ("MountainCar-v0", "MountainCar-v0", "classic"),
    ("LunarLander-v2", "LunarLander-v2", "classic"),
]:
    TASKS.register(_name, Task(_name, _env_id, _family))


def get_task(name: str) -> Task:
    """The registered task called ``name`` (one-line error listing known tasks otherwise)."""
    return TASKS.spec(name)
