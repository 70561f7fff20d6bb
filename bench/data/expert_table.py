"""The expert table (returns reached vs rl-baselines3-zoo's published PPO returns).

``python -m bench.data.expert_table`` prints a Markdown table from the shipped cards.
"""

from __future__ import annotations

import json

from bench.data.tasks import TASKS

# rl-baselines3-zoo PPO, 1M steps (MuJoCo numbers are its -v3 entries)
RL_ZOO_PPO = {"Hopper-v4": 2410, "HalfCheetah-v4": 5819, "Walker2d-v4": 3479, "Ant-v4": 1327,
              "CartPole-v1": 500, "Acrobot-v1": -73.5, "MountainCar-v0": -110.4,
              "LunarLander-v2": 242}


def rows() -> list[str]:
    """Markdown rows, one per task with a card."""
    out = ["| task | steps (selected) | stochastic return | deterministic return | random "
           "| rl-zoo PPO | settings |", "|---|---|---|---|---|---|---|"]
    for name in TASKS:
        path = TASKS.spec(name).expert_dir / "card.json"
        if not path.exists():
            out.append(f"| {name} | not trained | | | | {RL_ZOO_PPO[name]} | |")
            continue
        c = json.loads(path.read_text())
        st, de = c["returns"]["stochastic"], c["returns"]["deterministic"]
        sel = c.get("selected_checkpoint_steps")
        steps = f"{c['timesteps']:,}" + (f" ({sel:,})" if sel else "")
        out.append(f"| {name} | {steps} | {st['mean']:.1f} ± {st['std']:.1f} | "
                   f"{de['mean']:.1f} ± {de['std']:.1f} | {c['references']['random']['mean']:.1f} "
                   f"| {RL_ZOO_PPO[name]} | {c['settings'].get('note', '')} |")
    return out


if __name__ == "__main__":
    print("\n".join(rows()))
