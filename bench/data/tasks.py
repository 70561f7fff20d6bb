"""The task registry: which environments the benchmark runs, and what each one knows.

A :class:`Task` names its gymnasium environment, its action bound ``u`` (Box tasks), the
folder of its expert and, once the expert has been measured, its reference returns for score
normalisation (read from the expert's card, so they always match the expert).

A task name may name a *named expert* besides the shipped one: ``"Hopper-v4@sb3-default"`` is
Hopper with the expert in ``datasets/experts/named/Hopper-v4/sb3-default/``.  Everything that
depends on the expert (datasets, their ids, normalisation references) follows the name, so such
cells and records never mix with the shipped expert's.
"""

from __future__ import annotations

import copy
import json
import os
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from bench.core.errors import ExpertError, InputError
from bench.core.provenance import REPO_ROOT
from bench.core.registry import Registry
from bench.core.task_names import SHIPPED, split_task_name, task_name
from bench.data import acrobot

EXPERTS_DIR = Path(os.environ.get("NOISYIL_EXPERTS", REPO_ROOT / "datasets" / "experts"))
#: folder of the named experts: ``<NAMED_DIR>/<Task>/<expert>/``
NAMED_DIR = "named"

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
        expert: ``"shipped"`` or the name of a named expert (then :attr:`name` is
            ``"<base>@<expert>"``).
    """

    name: str
    env_id: str
    family: str
    expert: str = SHIPPED

    def __post_init__(self) -> None:
        if self.family not in ("mujoco", "classic"):
            raise ValueError(f"task family must be 'mujoco' or 'classic', got {self.family!r}")

    @property
    def base(self) -> str:
        """The registered task name, without the expert (``"Hopper-v4"``)."""
        return split_task_name(self.name)[0]

    def with_expert(self, expert: str) -> Task:
        """This task with the expert ``expert`` (``"shipped"`` for the shipped one)."""
        return Task(task_name(self.base, expert), self.env_id, self.family, expert)

    def make_env(self, **kwargs) -> gym.Env:
        """A fresh environment instance (with its registered time limit)."""
        return gym.make(self.env_id, **kwargs)

    @property
    def slug(self) -> str:
        """Lower-case name without version dots, usable in file names and dataset ids
        (a named expert adds ``-<expert>`` without its punctuation)."""
        slug = self.base.lower().replace(".", "")
        if self.expert != SHIPPED:
            slug += "-" + "".join(c for c in self.expert.lower() if c.isalnum())
        return slug

    @property
    def expert_dir(self) -> Path:
        """Folder of the task's expert: weights, normalisation statistics and card."""
        if self.expert == SHIPPED:
            return EXPERTS_DIR / self.name
        return EXPERTS_DIR / NAMED_DIR / self.base / self.expert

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
        if not path.exists() and self.expert != SHIPPED:
            raise ExpertError(named_expert_missing(self.base, self.expert))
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


def named_experts(base: str) -> list[str]:
    """Names of the named experts of task ``base`` (folders holding a card)."""
    root = EXPERTS_DIR / NAMED_DIR / base
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / "card.json").exists())


def named_expert_missing(base: str, expert: str) -> str:
    """The one-line error for a named expert that does not exist."""
    have = ", ".join(named_experts(base)) or "none"
    return (f"{base} has no named expert {expert!r} (named experts: {have}); train a candidate "
            f"with `bench experts train {base} --settings sb3-default --run RUN` and name it "
            f"with `bench experts promote {base} RUN --as {expert}`")


def valid_expert_name(expert: str) -> bool:
    """A named expert's name: letters, digits, ``-`` and ``_``, not ``shipped``."""
    return (bool(expert) and expert != SHIPPED and expert[0].isalnum()
            and all(c.isalnum() or c in "-_" for c in expert))


def get_task(name: str) -> Task:
    """The registered task called ``name``, or ``"<task>@<expert>"`` for a named expert
    (one-line error listing known tasks, or the task's named experts, otherwise)."""
    base, expert = split_task_name(name)
    task = TASKS.spec(base)
    if expert == SHIPPED:
        return task
    if not valid_expert_name(expert):
        raise InputError(f"task {name!r}: expert name {expert!r} must be letters, digits, '-' "
                         f"or '_' (e.g. {base}@sb3-default)")
    if not (EXPERTS_DIR / NAMED_DIR / base / expert / "card.json").exists():
        raise InputError(named_expert_missing(base, expert))
    return task.with_expert(expert)

