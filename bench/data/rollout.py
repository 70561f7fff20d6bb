"""Seeded episodes on a vector of environments with one batched policy call per step.

Every episode owns its environment seed and its own ``np.random.Generator``; the policy
draws each row's randomness from that row's generator, so the data of episode ``i`` does
not depend on how many environments run side by side.  Used by dataset collection (with a
budget of exactly N state-action pairs) and by evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from bench.data.tasks import Task

# (observations of the active episodes, their generators) -> (actions, noise flags)
StepFn = Callable[[np.ndarray, list[np.random.Generator]], tuple[np.ndarray, np.ndarray]]


def episode_seed(base_seed: int, index: int, stream: int) -> tuple[int, np.random.Generator]:
    """(environment reset seed, action generator) of episode ``index``.

    ``stream`` separates uses (0: dataset collection, 1: evaluation, 2: reference returns)
    so evaluation episodes never replay the demonstrations' initial states.
    """
    ss = np.random.SeedSequence([int(base_seed), int(index), int(stream)])
    env_seed = int(ss.generate_state(1)[0] & 0x7FFFFFFF)
    return env_seed, np.random.default_rng(ss.spawn(1)[0])


@dataclass
class Episode:
    """One recorded episode (observations has one more row than actions)."""

    index: int
    seed: int
    observations: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    rewards: list = field(default_factory=list)
    terminations: list = field(default_factory=list)
    truncations: list = field(default_factory=list)
    flags: list = field(default_factory=list)
    done: bool = False
    x_start: float | None = None  # root x position at reset (MuJoCo tasks), metres
    x_end: float | None = None  # ... and at the last step

    @property
    def x_distance(self) -> float | None:
        """Metres travelled along x (None for tasks without a MuJoCo root position)."""
        if self.x_start is None or self.x_end is None:
            return None
        return float(self.x_end - self.x_start)

    @property
    def length(self) -> int:
        return len(self.rewards)

    @property
    def ret(self) -> float:
        return float(np.sum(self.rewards))


def _root_x(env) -> float | None:
    data = getattr(env.unwrapped, "data", None)  # MuJoCo envs expose their MjData
    return None if data is None else float(data.qpos[0])


def rollout(task: Task, step_fn: StepFn, *, base_seed: int, stream: int,
            n_episodes: int | None = None, pair_budget: int | None = None,
            n_envs: int = 16, record: bool = True) -> list[Episode]:
    """Run seeded episodes until ``n_episodes`` finish or exactly ``pair_budget`` pairs exist.

    With a pair budget the result is episodes 0..k in order whose lengths sum to exactly
    ``pair_budget``; the last one is cut (its final step marked truncated).  Episodes that
    cannot contribute (earlier ones already cover the budget) are abandoned early.
    """
    if (n_episodes is None) == (pair_budget is None):
        raise ValueError("give exactly one of n_episodes and pair_budget")
    envs = [task.make_env() for _ in range(n_envs)]
    slots: list[tuple[Episode, np.random.Generator, np.ndarray] | None] = [None] * n_envs
    episodes: list[Episode] = []
    next_index = 0
    # The pair-budget checks ask, for every row of every step, how many pairs the earlier
    # episodes hold and whether they have all ended; summed afresh each time that cost
    # O(episodes) per row, most of a long build's time.  Kept incrementally instead (exact).
    lengths = _PrefixSums()
    first_open = 0  # every episode before this index has ended
    stepped = 0  # pairs recorded so far, all episodes: no check can fire while below budget

    def covered_before(index: int) -> int:
        # lower bound on the pairs that episodes < index will contribute
        return lengths.prefix(index)

    def can_launch() -> bool:
        if n_episodes is not None:
            return next_index < n_episodes
        return covered_before(next_index) < pair_budget

    try:
        while True:
            for i in range(n_envs):
                if slots[i] is None and can_launch():
                    seed, rng = episode_seed(base_seed, next_index, stream)
                    ep = Episode(next_index, seed)
                    episodes.append(ep)
                    lengths.append()
                    next_index += 1
                    obs, _ = envs[i].reset(seed=seed)
                    ep.x_start = _root_x(envs[i])
                    if record:
                        ep.observations.append(obs)
                    slots[i] = (ep, rng, obs)
            active = [i for i in range(n_envs) if slots[i] is not None]
            if not active:
                break
            obs_batch = np.stack([slots[i][2] for i in active])
            actions, flags = step_fn(obs_batch, [slots[i][1] for i in active])
            for row, i in enumerate(active):
                ep, rng, _ = slots[i]
                # earlier episodes hold at most `stepped` pairs, so below the budget neither
                # check below can fire; only this episode's own length changes between them
                full = pair_budget is not None and stepped >= pair_budget
                before = covered_before(ep.index) if full else 0
                if full and before >= pair_budget:
                    slots[i] = None  # abandoned: earlier episodes already fill the budget
                    continue
                action = actions[row]
                obs, reward, term, trunc, _ = envs[i].step(action)
                ep.rewards.append(float(reward))
                if pair_budget is not None:
                    lengths.add_one(ep.index)
                    stepped += 1
                ep.terminations.append(bool(term))
                ep.truncations.append(bool(trunc))
                if record:
                    ep.actions.append(action)
                    ep.flags.append(bool(flags[row]))
                    ep.observations.append(obs)
                budget_hit = False
                if pair_budget is not None and stepped >= pair_budget:
                    if not full:
                        before = covered_before(ep.index)
                    budget_hit = before + ep.length >= pair_budget and first_open >= ep.index
                if term or trunc or budget_hit:
                    if budget_hit and not (term or trunc):
                        ep.truncations[-1] = True
                    ep.done = True
                    ep.x_end = _root_x(envs[i])
                    slots[i] = None
                    while first_open < len(episodes) and episodes[first_open].done:
                        first_open += 1
                else:
                    slots[i] = (ep, rng, obs)
    finally:
        for env in envs:
            env.close()
    if pair_budget is not None:
        episodes = _trim_to_budget(episodes, pair_budget)
    return episodes


class _PrefixSums:
    """Episode lengths in a Fenwick tree: add one step, or ask for a prefix sum, in O(log n)."""

    def __init__(self) -> None:
        self._tree = [0]  # 1-based

    def append(self) -> None:
        """A new last entry, of length 0 (its node also covers earlier entries)."""
        n = len(self._tree)
        self._tree.append(self.prefix(n - 1) - self.prefix(n - (n & -n)))

    def add_one(self, index: int) -> None:
        i = index + 1
        n = len(self._tree)
        while i < n:
            self._tree[i] += 1
            i += i & -i

    def prefix(self, index: int) -> int:
        """Sum of entries ``[0, index)``."""
        total, i = 0, min(index, len(self._tree) - 1)
        while i > 0:
            total += self._tree[i]
            i -= i & -i
        return total


def _trim_to_budget(episodes: list[Episode], budget: int) -> list[Episode]:
    """Keep episodes in order up to exactly ``budget`` steps, cutting the last one."""
    kept, total = [], 0
    for ep in episodes:
        if total >= budget:
            break
        room = budget - total
        if ep.length > room:
            for name in ("actions", "rewards", "terminations", "truncations", "flags"):
                setattr(ep, name, getattr(ep, name)[:room])
            ep.observations = ep.observations[: room + 1]
            ep.truncations[-1] = True
        if not (ep.terminations[-1] or ep.truncations[-1]):
            ep.truncations[-1] = True  # cut by the budget at its last step
        kept.append(ep)
        total += ep.length
    return kept


def raw_step_rate(task: Task, steps: int = 5000, seed: int = 0) -> float:
    """Environment steps per second with uniformly random actions on one env (no policy)."""
    import time

    env = task.make_env()
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate
