"""``bench perf interaction``: GAIL's training env-step rate, one environment against a split
rollout, side by side with the raw Hopper step rate.

Both loops solve the same learning problem per PPO update: ``rollout`` env steps (the paper
profile's 2,048), the same minibatch size (64) and epochs (10), the same discriminator; the
split loop collects them as ``n_envs`` environments x ``rollout / n_envs`` steps in one
``DummyVecEnv``, so the policy, the discriminator's reward and ``VecNormalize`` run once per
``n_envs`` env steps.  (GAE then bootstraps at ``n_envs`` rollout ends instead of one, which is
why the split is a recorded config choice, ``n_envs`` x ``ppo_n_steps``, and not a silent
default.)  Measurements alternate between the two loops over ``rounds`` rounds; the speedup is
the median of the per-round ratios.  The last two lines are for scripts:
``speedup: X`` (split over one env) and ``ratio to raw: Y`` (split loop over the raw rate).
"""

from __future__ import annotations

import statistics
import time

import torch

from bench.data.rollout import raw_step_rate
from bench.data.tasks import get_task


def gail_rate(ds, n_envs: int, rollout: int, env_steps: int, seed: int = 0) -> float:
    """GAIL (paper-profile settings) training env steps per second on ``ds``."""
    from bench.harness.access import method_input
    from bench.harness.methods import get_method
    from bench.harness.suites import PROFILES

    cls = get_method("gail")
    cfg = cls.configure(PROFILES.spec("paper"), {
        "env_steps": env_steps, "n_envs": n_envs, "ppo_n_steps": rollout // n_envs})
    data = method_input(ds, cls.needs, seed=seed, env_step_budget=env_steps)
    start = time.perf_counter()
    res = cls(cfg).fit(data)
    return res.env_steps / (time.perf_counter() - start)


def run(task: str = "Hopper-v4", quick: bool = False, n_envs: int = 8, rollout: int = 2048,
        pairs: int = 5_000) -> dict:
    """Measure and print the three rates; returns them."""
    from bench.data.datasets import DatasetSpec, build

    torch.set_num_threads(1)
    env_steps = rollout * (4 if quick else 12)
    rounds = 2 if quick else 3
    ds = build(DatasetSpec(task, "uniform", 0.3, pairs, seed=0))
    t = get_task(task)
    raws, ones, splits = [raw_step_rate(t, steps=10_000)], [], []
    for r in range(rounds):
        order = [(1, ones), (n_envs, splits)]
        for n, out in order if r % 2 == 0 else order[::-1]:
            out.append(gail_rate(ds, n, rollout, env_steps))
        raws.append(raw_step_rate(t, steps=10_000))
    ratios = [s / o for s, o in zip(splits, ones)]
    raw = statistics.median(raws)
    out = {"task": task, "rollout": rollout, "n_envs": n_envs, "env_steps": env_steps,
           "rounds": rounds, "raw_steps_per_s": raw,
           "one_env_steps_per_s": statistics.median(ones),
           "split_steps_per_s": statistics.median(splits),
           "speedup": statistics.median(ratios), "speedup_range": (min(ratios), max(ratios)),
           "ratio_to_raw": statistics.median(splits) / raw}
    print(f"{task}: raw env {raw:,.0f} steps/s (random actions, one env, no policy; median of "
          f"{len(raws)})")
    print(f"GAIL, paper settings, rollout {rollout}: one env "
          f"{out['one_env_steps_per_s']:,.0f} steps/s | {n_envs} envs x {rollout // n_envs} "
          f"steps {out['split_steps_per_s']:,.0f} steps/s  ({rounds} alternating rounds of "
          f"{env_steps:,} env steps; per-round speedups "
          + ", ".join(f"{q:.2f}" for q in ratios) + ")")
    print(f"speedup: {out['speedup']:.2f}")
    print(f"ratio to raw: {out['ratio_to_raw']:.3f}")
    return out
