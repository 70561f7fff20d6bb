"""Throughput of dataset building and evaluation against the raw environment step rate.

``bench perf data`` builds a fresh dataset (not cached) and reports pairs/s next to the
rate of stepping one environment with pre-sampled random actions and no policy, measured in
the same run; ``bench perf eval`` does the same for seeded evaluation of the expert.
"""

from __future__ import annotations

import shutil
import tempfile

from bench.data.rollout import raw_step_rate
from bench.data.tasks import get_task


def run(task: str = "Hopper-v4", pairs: int = 50_000, n_envs: int = 16) -> dict:
    """Build ``pairs`` pairs into a throwaway store; print and return the two rates."""
    import os

    from bench.data import datasets

    t = get_task(task)
    raw_before = raw_step_rate(t, steps=10_000)
    tmp = tempfile.mkdtemp(prefix="perf-store-")
    old = os.environ.get("NOISYIL_DATASETS")
    os.environ["NOISYIL_DATASETS"] = tmp
    try:
        ds = datasets.build(datasets.DatasetSpec(task, "uniform", 0.3, pairs, seed=12345),
                            n_envs=n_envs)
    finally:
        if old is None:
            os.environ.pop("NOISYIL_DATASETS", None)
        else:
            os.environ["NOISYIL_DATASETS"] = old
        shutil.rmtree(tmp, ignore_errors=True)
    raw_after = raw_step_rate(t, steps=10_000)
    raw = (raw_before + raw_after) / 2
    build_rate = ds.meta["pairs_per_second"]
    out = {"task": task, "pairs": pairs, "n_envs": n_envs, "raw_steps_per_s": round(raw),
           "build_pairs_per_s": round(build_rate), "ratio": round(build_rate / raw, 3)}
    print(f"{task}: raw env {raw:,.0f} steps/s (random actions, 1 env, no policy) | "
          f"dataset build {build_rate:,.0f} pairs/s (PPO expert + noise, {n_envs} envs) | "
          f"ratio {build_rate / raw:.2f}")
    print(f"build ratio to raw: {build_rate / raw:.3f}")  # the last line, for scripts
    return out


def run_eval(task: str = "Hopper-v4", episodes: int = 32, n_envs: int = 16) -> dict:
    """Seeded evaluation vs the raw step rate: the expert, and a K=5 BCND ensemble.

    The ensemble is the policy type suites evaluate; it is fitted for 30 epochs on the
    expert's own clean demonstrations (its speed, not its score, is measured).
    """
    import numpy as np

    from bcnd import BCND, BCNDConfig
    from bench.data.evaluation import evaluate, policy_act
    from bench.data.experts import load_expert
    from bench.data.rollout import rollout

    t = get_task(task)
    expert = load_expert(t)
    raw = raw_step_rate(t, steps=10_000)
    res = evaluate(t, expert.sample, episodes, n_envs=n_envs)
    demos = rollout(t, lambda o, r: (expert.sample(o, r), np.zeros(len(r), bool)),
                    base_seed=99, stream=0, pair_budget=5_000, n_envs=n_envs)
    obs = np.concatenate([np.asarray(e.observations[:-1]) for e in demos])
    acts = np.concatenate([np.asarray(e.actions) for e in demos])
    policy = BCND(BCNDConfig(epochs=30, n_iterations=1), action_space=t.spaces()[1]).fit(obs,
                                                                                         acts)
    ens = evaluate(t, policy_act(policy), episodes, n_envs=n_envs)
    out = {"task": task, "raw_steps_per_s": round(raw),
           "expert_eval_steps_per_s": round(res.steps_per_second),
           "ensemble_eval_steps_per_s": round(ens.steps_per_second)}
    for name, r in (("expert (numpy MLP)", res), ("BCND K=5 ensemble", ens)):
        print(f"{task}: raw env {raw:,.0f} steps/s | evaluation of the {name} "
              f"{r.steps_per_second:,.0f} steps/s ({episodes} episodes of mean length "
              f"{np.mean(r.lengths):.0f}, {n_envs} envs, one batched policy call per step, "
              f"env creation included) | ratio {r.steps_per_second / raw:.2f}")
    # the last line, for scripts
    print(f"eval ratio to raw: expert {res.steps_per_second / raw:.3f}, "
          f"ensemble {ens.steps_per_second / raw:.3f}")
    return out
