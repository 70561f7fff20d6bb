"""``bench perf profile``: where one suite cell's fit spends its time, phase by phase.

The cell is a suite row as the runner defines it (overrides and ``--set`` included, e.g.
Table 1's DRIL on Hopper, seed 0) with its env-step budget cut to ``--env-steps``, so a
1M-step method can be read in minutes.  A sampling profiler (a thread that reads the fit's
stack every ``interval`` seconds; no tracing, so the fit runs at its own speed) charges each
sample to the outermost *fixed* phase on the stack if there is one (a fit before the
interaction owns everything it calls, e.g. DRIL's warm start its BC steps), else to the
deepest of the :data:`PHASES` on the stack, else to "other".  Torch and MuJoCo
release the GIL in their kernels, so a sample taken there lands on the Python frame that
called them.

Each phase is either *per env step* (rollouts, updates, the learned reward, interleaved BC,
discriminator steps: their time grows with the budget) or *fixed* (fits before the
interaction: DRIL's ensemble and warm start, T-REX's reward nets, 2IWIL's classifier), and the
report extrapolates the per-step phases to the profile's own budget (samples in no phase,
mostly setup, are kept as measured), so the last line
(``fit at budget: X s``, which ``bench.perf.ab`` compares) reads as the cell's full fit.  A
``--set`` that shrinks a fixed phase (``dril.ensemble_epochs=10``) is not scaled back: the
fixed phases are reported as measured.  Learning-curve evaluations are not part of the fit
profiled here (records time them separately, ``compute.curve_wall_s``).
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass

import torch

from bench.core.errors import InputError


@dataclass(frozen=True)
class Phase:
    """A part of a fit, recognised by one function on the stack."""

    label: str
    #: the end of the function's file path (``/`` separated) and its name
    file: str
    func: str
    #: True where the phase's time grows with the env-step budget
    per_step: bool = True


#: matched by file and function name; a sample goes to its outermost fixed phase, else its deepest
PHASES: tuple[Phase, ...] = (
    Phase("environment steps (MuJoCo, wrappers)", "vec_env/dummy_vec_env.py", "step_wait"),
    Phase("learned reward in rollouts", "imitation/rewards/reward_wrapper.py", "step_wait"),
    Phase("reward / observation normalisation", "vec_env/vec_normalize.py", "step_wait"),
    Phase("policy forward in rollouts", "stable_baselines3/common/policies.py", "forward"),
    Phase("policy forward in rollouts", "baselines/interaction/learners.py", "forward"),
    Phase("rollout bookkeeping (buffer, GAE, callbacks)",
          "stable_baselines3/common/on_policy_algorithm.py", "collect_rollouts"),
    Phase("policy update (PPO)", "stable_baselines3/ppo/ppo.py", "train"),
    Phase("policy update (TRPO)", "sb3_contrib/trpo/trpo.py", "train"),
    Phase("DRIL interleaved BC steps", "baselines/dril.py", "bc_step"),
    Phase("discriminator updates", "imitation/algorithms/adversarial/common.py", "train_disc"),
    Phase("discriminator updates", "baselines/interaction/adversarial.py", "train_disc"),
    Phase("discriminator updates", "baselines/gail.py", "train_disc"),
    Phase("DRIL ensemble fit", "baselines/dril.py", "fit_bootstrap_ensemble", per_step=False),
    Phase("DRIL demonstrations' cost and threshold", "baselines/dril.py", "clipped_reward",
          per_step=False),
    Phase("DRIL BC warm start", "baselines/dril.py", "warm_start", per_step=False),
    Phase("T-REX reward-net fit", "baselines/trex.py", "fit_reward_ensemble", per_step=False),
    Phase("2IWIL confidence classifier", "baselines/confidence.py",
          "train_confidence_classifier", per_step=False),
)
OTHER = "other (setup, logging, Python between phases)"


class StackSampler:
    """Counts, every ``interval`` seconds, the phase of the stack of the thread that entered
    it (``with StackSampler() as s: ...``; ``s.counts``): its outermost fixed phase, else its
    deepest :data:`PHASES` entry, else :data:`OTHER`."""

    def __init__(self, phases: tuple[Phase, ...] = PHASES, interval: float = 0.005) -> None:
        self.interval = interval
        self._index = {(p.func, p.file): p for p in phases}
        self._funcs = {p.func for p in phases}
        self.counts: Counter[str] = Counter()
        #: for the samples in no phase: up to three calls below the outermost ``fit`` on
        #: their stack (else their innermost call), i.e. which part of the fit they were in
        self.other: Counter[str] = Counter()
        self.samples = 0
        self._stop = threading.Event()
        self._target = 0
        self._thread: threading.Thread | None = None

    def _label(self, frame) -> str:
        stack, deepest, fixed = [], None, None
        while frame is not None:
            code = frame.f_code
            if code.co_name in self._funcs:
                path = code.co_filename.replace("\\", "/")
                for (func, file), phase in self._index.items():
                    if func == code.co_name and path.endswith(file):
                        deepest = deepest or phase
                        fixed = phase if not phase.per_step else fixed
            stack.append(code)
            frame = frame.f_back
        # what runs inside a fit before the interaction (DRIL's warm start takes BC steps)
        # is that fit's cost; elsewhere the deepest phase names the work
        if fixed is not None or deepest is not None:
            return (fixed or deepest).label
        # the innermost frames say little (a tensor op); the first ones below the fit say
        # which part of it ran
        names = ["/".join(c.co_filename.replace("\\", "/").split("/")[-2:]) + ":" + c.co_name
                 for c in reversed(stack)]
        fit = next((i for i, n in enumerate(names) if n.endswith(":fit")), None)
        self.other[" > ".join(names[fit + 1:fit + 4]) if fit is not None else names[-1]] += 1
        return OTHER

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            frame = sys._current_frames().get(self._target)
            if frame is not None:
                self.counts[self._label(frame)] += 1
                self.samples += 1

    def __enter__(self) -> StackSampler:
        self._target = threading.get_ident()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


def profile_cell(suite: str, label: str, task: str = "Hopper-v4", env_steps: int = 50_000,
                 sets: tuple[str, ...] = (), seed: int = 0, interval: float = 0.005) -> dict:
    """Fit suite ``suite``'s row ``label`` on ``task`` (paper profile, seed ``seed``) for
    ``env_steps`` env steps under the sampler; returns seconds per phase and the
    extrapolation to the paper budget."""
    from bench.harness.cells import make_method
    from bench.harness.definition import cell_definition
    from bench.harness.jobs import cell_input, ensure_datasets
    from bench.harness.runner import resolve
    from bench.harness.suites import PROFILES

    paper = PROFILES.spec("paper")
    _, every = resolve(suite, "paper", None, list(sets))  # a registered suite or a TOML file
    # --set renames the rows it changes ("DRIL [ensemble_epochs=10]")
    cells = [c for c in every if c.label.split(" [", 1)[0] == label and c.task == task
             and c.seed == seed]
    if len(cells) != 1:
        rows = ", ".join(sorted({c.label.split(" [", 1)[0] for c in every if c.task == task})
                         ) or "none"
        raise InputError(f"suite {suite} has no single row {label!r} on {task}, seed {seed} "
                         f"(its rows on {task}: {rows}); pick one with --label")
    cell = cells[0]
    if not 0 < env_steps <= paper.env_steps:
        raise InputError(f"--env-steps must lie in 1..{paper.env_steps:,}, got {env_steps}")
    method = make_method(cell, dataclasses.replace(paper, env_steps=env_steps))
    if "env" not in method.needs:
        raise InputError(f"{label} does not interact with the environment; `bench perf "
                         "profile` cuts an env-step budget (see `bench perf offline-il`)")
    ensure_datasets([cell])
    _, _, data = cell_input(cell, dataclasses.replace(paper, env_steps=env_steps), method,
                            cell_definition(cell, paper))
    torch.set_num_threads(1)
    start = time.perf_counter()
    with StackSampler(interval=interval) as sampler:
        fit = method.fit(data)
    wall = time.perf_counter() - start
    per_step = {p.label for p in PHASES if p.per_step}
    total = max(sampler.samples, 1)
    scale = paper.env_steps / max(fit.env_steps, 1)
    rows = []
    for name, n in sampler.counts.most_common():
        seconds = wall * n / total
        grows = name in per_step  # "other" is mostly setup: kept as measured
        rows.append({"phase": name, "seconds": seconds, "share": n / total,
                     "per_step": grows, "at_budget_s": seconds * (scale if grows else 1.0)})
    return {"cell": cell.cell_id, "label": label, "task": task, "env_steps": int(fit.env_steps),
            "budget": int(paper.env_steps), "wall_s": wall, "samples": sampler.samples,
            "interval_s": interval, "phases": rows,
            "other": [(where, wall * n / total) for where, n in sampler.other.most_common(8)],
            "at_budget_s": sum(r["at_budget_s"] for r in rows)}


def run(suite: str = "table1", label: str = "DRIL", task: str = "Hopper-v4",
        env_steps: int = 50_000, sets: tuple[str, ...] = ()) -> dict:
    """Profile and print the table; the last line is for scripts."""
    out = profile_cell(suite, label, task, env_steps, sets)
    print(f"{out['cell']}: {out['env_steps']:,} env steps of {out['budget']:,}, fit "
          f"{out['wall_s']:.1f} s, {out['samples']:,} stack samples every "
          f"{out['interval_s'] * 1000:.0f} ms" + (f"; --set {' '.join(sets)}" if sets else ""))
    print(f"| phase | grows with env steps | seconds | share | at {out['budget']:,} steps |")
    print("|---|---|---|---|---|")
    for r in out["phases"]:
        print(f"| {r['phase']} | {'yes' if r['per_step'] else 'no'} | {r['seconds']:.1f} | "
              f"{r['share']:.1%} | {r['at_budget_s'] / 60:.1f} min |")
    if out["other"]:
        print("where the 'other' samples were (call path below the fit, seconds):")
        for where, seconds in out["other"]:
            print(f"  {seconds:6.1f} s  {where}")
    print(f"fit at budget: {out['at_budget_s']:.1f} s")
    return out
