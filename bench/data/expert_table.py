"""The expert table: returns reached, the room they leave, and rl-baselines3-zoo's returns.

``python -m bench.data.expert_table [RESULTS_DIR ...]`` prints a Markdown table from the
shipped cards: stochastic and deterministic returns (100 seeded evaluation episodes), mean
episode length, the uniform-random reference, the stand-still return (the alive bonus alone
over a full episode) and its normalised score.  With results folders, it adds BC-Single's
score at uniform eps = 0.3 under both acting protocols (mean over the records found), so the
margin between the expert and a clone of its noisy data shows.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from bench.core.task_names import SHIPPED, task_name
from bench.data.tasks import TASKS, get_task, named_experts

# rl-baselines3-zoo PPO, 1M steps (MuJoCo numbers are its -v3 entries)
RL_ZOO_PPO = {"Hopper-v4": 2410, "HalfCheetah-v4": 5819, "Walker2d-v4": 3479, "Ant-v4": 1327,
              "CartPole-v1": 500, "Acrobot-v1": -73.5, "MountainCar-v0": -110.4,
              "LunarLander-v2": 242}


def bc_single_scores(folders: list[Path]) -> dict[str, tuple[float, float, int]]:
    """{task: (deterministic, stochastic, cells)} of BC-Single at uniform eps 0.3."""
    acc: dict[str, list[tuple[float, float]]] = {}
    for folder in folders:
        for path in sorted(Path(folder).glob("**/records/*.json")):
            d = json.loads(path.read_text())
            if (d.get("method") == "bc-single" and d.get("status") == "ok"
                    and d.get("noise") == "uniform" and d.get("eps") == 0.3):
                det = sum(d["normalized"]) / len(d["normalized"])
                sto = d.get("stochastic", {}).get("normalized") or []
                acc.setdefault(d["task"], []).append(
                    (det, sum(sto) / len(sto) if sto else float("nan")))
    return {t: (sum(v[0] for v in vals) / len(vals), sum(v[1] for v in vals) / len(vals),
                len(vals)) for t, vals in acc.items()}


def rows(folders: list[Path] | None = None) -> list[str]:
    """Markdown rows, one per task with a card."""
    bc = bc_single_scores(folders or [])
    out = ["| task | steps (selected) | stochastic | deterministic | episode length | random "
           "| stand still (normalised) | BC-Single eps 0.3, det / stoch | rl-zoo PPO |",
           "|---|---|---|---|---|---|---|---|---|"]
    # each task's named experts (``Hopper-v4@sb3-default``) follow its shipped expert
    for name in [task_name(base, e) for base in TASKS for e in (SHIPPED, *named_experts(base))]:
        task = get_task(name)
        path = task.expert_dir / "card.json"
        if not path.exists():
            out.append(f"| {name} | not trained | | | | | | | {RL_ZOO_PPO[name]} |")
            continue
        c = json.loads(path.read_text())
        st, de = c["returns"]["stochastic"], c["returns"]["deterministic"]
        sel = c.get("selected_checkpoint_steps")
        steps = f"{c['timesteps']:,}" + (f" ({sel:,})" if sel else "")
        still = task.stand_still_return()
        still_text = "—" if still is None else f"{still:.0f} ({float(task.normalize(still)):.3f})"
        b = bc.get(name)
        bc_text = "—" if b is None else f"{b[0]:.3f} / {b[1]:.3f} (n={b[2]})"
        out.append(f"| {name} | {steps} | {st['mean']:.1f} ± {st['std']:.1f} | "
                   f"{de['mean']:.1f} ± {de['std']:.1f} | {c['mean_episode_length']:.0f} | "
                   f"{c['references']['random']['mean']:.1f} | {still_text} | {bc_text} | "
                   f"{RL_ZOO_PPO[task.base]} |")
    return out


if __name__ == "__main__":
    print("\n".join(rows([Path(p) for p in sys.argv[1:]])))
