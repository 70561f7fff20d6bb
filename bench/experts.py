"""PPO experts: training (``bench experts train``), storage and batched inference.

An expert on disk is three small files in ``datasets/experts/<Task>/``:
``policy.pt`` (the SB3 ``ActorCriticPolicy`` state dict), ``obs_rms.npz`` (VecNormalize
observation statistics, absent when the task trains without normalisation) and ``card.json``
(settings, steps, seed, package versions, returns and reference returns).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from bench.expert_configs import PPO_CONFIGS
from bench.tasks import Task

OBS_CLIP = 10.0  # VecNormalize's default clip_obs
OBS_EPS = 1e-8  # VecNormalize's default epsilon

ACTIVATIONS = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}


def _schedule(value: Any) -> Any:
    """rl-zoo's ``lin_X`` strings: linear decay from X to 0 over training."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def _policy_kwargs(raw: dict[str, Any]) -> dict[str, Any]:
    kwargs = dict(raw)
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = ACTIVATIONS[kwargs["activation_fn"]]
    return kwargs


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def package_versions() -> dict[str, str]:
    """Versions of the packages whose behaviour a stored artefact depends on."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ["gymnasium", "mujoco", "stable-baselines3", "torch", "numpy", "imitation",
                 "d3rlpy", "minari", "box2d"]:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "missing"
    return out


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


@dataclass
class ExpertPolicy:
    """A loaded expert: batched distribution parameters for raw (unnormalised) observations."""

    task: Task
    policy: Any  # stable_baselines3 ActorCriticPolicy
    obs_mean: np.ndarray | None
    obs_var: np.ndarray | None
    sha256: str

    @property
    def discrete(self) -> bool:
        return isinstance(self.policy.action_space, gym.spaces.Discrete)

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """Apply the stored VecNormalize statistics (identity when there are none)."""
        if self.obs_mean is None:
            return obs.astype(np.float32)
        out = (obs - self.obs_mean) / np.sqrt(self.obs_var + OBS_EPS)
        return np.clip(out, -OBS_CLIP, OBS_CLIP).astype(np.float32)

    def __post_init__(self) -> None:
        # Small batches (16 envs) make SB3's per-call Distribution objects the bottleneck of
        # collection; the actor is a plain MLP, so run it with numpy matrices instead.
        layers, acts = [], []
        for module in list(self.policy.mlp_extractor.policy_net) + [self.policy.action_net]:
            if isinstance(module, torch.nn.Linear):
                layers.append((module.weight.detach().double().numpy().T.copy(),
                               module.bias.detach().double().numpy().copy()))
                acts.append(None)
            elif isinstance(module, torch.nn.Tanh):
                acts[-1] = np.tanh
            elif isinstance(module, torch.nn.ReLU):
                acts[-1] = lambda x: np.maximum(x, 0.0)
            else:
                raise TypeError(f"unsupported expert layer {type(module).__name__}")
        self._layers = list(zip(layers, acts))
        self._std = (None if self.discrete else
                     np.exp(self.policy.log_std.detach().double().numpy()))

    def dist_params(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For Box actions (mean, std) per row; for Discrete (probabilities, empty array)."""
        x = self.normalize_obs(np.atleast_2d(obs)).astype(np.float64)
        for (w, b), act in self._layers:
            x = x @ w + b
            if act is not None:
                x = act(x)
        if self.discrete:
            x = np.exp(x - x.max(axis=1, keepdims=True))
            return x / x.sum(axis=1, keepdims=True), np.empty(0)
        return x, np.broadcast_to(self._std, x.shape)

    def sample(self, obs: np.ndarray, rngs: list[np.random.Generator]) -> np.ndarray:
        """One sampled action per row of ``obs``, row i drawing only from ``rngs[i]``.

        Drawing each row's randomness from its own episode generator makes a rollout
        independent of how many environments run side by side.  Box actions are clipped to
        the action space, exactly as SB3 does before stepping the environment.
        """
        a, b = self.dist_params(obs)
        if self.discrete:
            u = np.array([rng.random() for rng in rngs])
            return (a.cumsum(axis=1) < u[:, None]).sum(axis=1).clip(0, a.shape[1] - 1)
        z = np.stack([rng.standard_normal(a.shape[1]) for rng in rngs])
        space = self.policy.action_space
        return np.clip(a + b * z, space.low, space.high).astype(np.float32)


def _build_policy(task: Task, policy_kwargs: dict[str, Any]):
    from stable_baselines3.common.policies import ActorCriticPolicy

    obs_space, act_space = task.spaces()
    return ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, **_policy_kwargs(policy_kwargs))


def load_expert(task: Task) -> ExpertPolicy:
    """Load the shipped expert of ``task`` (one-line error naming the fix if missing)."""
    task.card()  # a missing card is a missing expert: one-line error naming the fix
    if not (task.expert_dir / "policy.pt").exists():
        raise FileNotFoundError(f"expert weights missing in {task.expert_dir}; "
                                f"train with `bench experts train {task.name}`")
    return load_expert_weights_only(task)


def expert_hash(task: Task) -> str:
    """Hash of the expert's weights and normalisation statistics (identifies datasets)."""
    digest = hashlib.sha256()
    for name in ("policy.pt", "obs_rms.npz"):
        path = task.expert_dir / name
        if path.exists():
            digest.update(file_sha256(path).encode())
    return digest.hexdigest()


def _export(model, venv, out_dir: Path) -> None:
    """Write the policy weights (and obs statistics) atomically into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out_dir / f".policy.pt.tmp{os.getpid()}"
    torch.save(model.policy.state_dict(), tmp)
    os.replace(tmp, out_dir / "policy.pt")
    from stable_baselines3.common.vec_env import VecNormalize

    if isinstance(venv, VecNormalize):
        tmp = out_dir / f".obs_rms.tmp{os.getpid()}.npz"
        np.savez(tmp, mean=venv.obs_rms.mean, var=venv.obs_rms.var, count=venv.obs_rms.count)
        os.replace(tmp, out_dir / "obs_rms.npz")


SELECTION_STREAM = 2  # episodes used to pick the best checkpoint, never used for reporting


def _checkpoint_return(task: Task, model, venv, episodes: int) -> float:
    """Stochastic return of the current policy on selection episodes (not evaluation ones)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from bench.evaluation import evaluate

    norm = isinstance(venv, VecNormalize)
    snapshot = ExpertPolicy(task, model.policy, venv.obs_rms.mean.copy() if norm else None,
                            venv.obs_rms.var.copy() if norm else None, "")
    return evaluate(task, snapshot.sample, episodes, base_seed=0,
                    stream=SELECTION_STREAM).mean


def train_expert(task: Task, *, seed: int = 0, timesteps: int | None = None,
                 out_dir: Path | None = None, resume: bool = False,
                 checkpoint_every: int = 100_000, select_episodes: int = 10) -> Path:
    """Train a PPO expert for ``task`` with the settings of :mod:`bench.expert_configs`.

    Checkpoints (full SB3 model and VecNormalize) go to ``<out>/_checkpoints`` every
    ``checkpoint_every`` steps; ``resume`` continues from the latest one.  At each
    checkpoint the policy's stochastic return is measured on ``select_episodes`` selection
    episodes (a seed stream the evaluation never uses) and ``policy.pt`` is exported only
    when it beats the best so far, so the shipped expert is the best checkpoint (PPO's
    return is not monotone: Hopper's can fall by a third late in training).
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    cfg = PPO_CONFIGS[task.name]
    total = int(timesteps or cfg["n_timesteps"])
    out_dir = Path(out_dir or task.expert_dir)
    ckpt = out_dir / "_checkpoints"
    ckpt.mkdir(parents=True, exist_ok=True)
    log_path = out_dir / "_checkpoints" / "train_log.jsonl"

    venv = make_vec_env(task.env_id, n_envs=cfg["n_envs"], seed=seed)
    if resume and (ckpt / "model.zip").exists():
        if cfg["normalize"]:
            venv = VecNormalize.load(str(ckpt / "vecnormalize.pkl"), venv)
        model = PPO.load(ckpt / "model.zip", env=venv, device="cpu")
    else:
        if cfg["normalize"]:
            venv = VecNormalize(venv, gamma=cfg["ppo"].get("gamma", 0.99))
        ppo_kwargs = {k: _schedule(v) for k, v in cfg["ppo"].items()}
        model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                    policy_kwargs=_policy_kwargs(cfg["policy_kwargs"]), **ppo_kwargs)
    start = time.time()

    best_path = ckpt / "best.json"
    best = json.loads(best_path.read_text()) if resume and best_path.exists() else {
        "return": -float("inf"), "steps": 0}

    def checkpoint(steps: int) -> None:
        model.save(ckpt / "model.zip")
        if isinstance(venv, VecNormalize):
            venv.save(str(ckpt / "vecnormalize.pkl"))
        score = _checkpoint_return(task, model, venv, select_episodes)
        if score > best["return"]:
            best.update({"return": score, "steps": steps})
            _export(model, venv, out_dir)
            atomic_write_text(best_path, json.dumps(best))
        ep = [e["r"] for e in model.ep_info_buffer]
        with open(log_path, "a") as fh:
            fh.write(json.dumps({"steps": steps, "wall_s": round(time.time() - start, 1),
                                 "ep_return_mean": float(np.mean(ep)) if ep else None,
                                 "selection_return": score, "best_steps": best["steps"]})
                     + "\n")

    class Checkpoint(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_save = (model.num_timesteps // checkpoint_every + 1) * checkpoint_every

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next_save:
                self.next_save += checkpoint_every
                checkpoint(self.num_timesteps)
            return True

    # SB3 adds total_timesteps to the steps already taken when it does not reset them
    remaining = total - model.num_timesteps if resume else total
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=Checkpoint(),
                    reset_num_timesteps=not resume)
    checkpoint(int(model.num_timesteps))
    meta = {"task": task.name, "seed": seed, "timesteps": int(model.num_timesteps),
            "selected_checkpoint_steps": best["steps"],
            "selection": f"best stochastic return over {select_episodes} selection episodes "
                         f"(seed stream {SELECTION_STREAM}) among checkpoints every "
                         f"{checkpoint_every} steps",
            "train_wall_s": round(time.time() - start, 1),
            "settings": {k: v for k, v in cfg.items()}, "versions": package_versions()}
    atomic_write_text(out_dir / "train_meta.json", json.dumps(meta, indent=2, default=str))
    return out_dir


def write_card(task: Task, n_episodes: int = 100, base_seed: int = 0) -> dict:
    """Measure expert and random reference returns (same protocol as evaluation); write card."""
    from bench.evaluation import evaluate, random_act

    expert = load_expert_weights_only(task)
    _, act_space = task.spaces()
    stoch = evaluate(task, expert.sample, n_episodes, base_seed=base_seed)

    def deterministic(obs, rngs):
        mean, _ = expert.dist_params(obs)
        if expert.discrete:
            return mean.argmax(axis=1)
        return np.clip(mean, act_space.low, act_space.high).astype(np.float32)

    det = evaluate(task, deterministic, n_episodes, base_seed=base_seed)
    rand = evaluate(task, random_act(act_space), n_episodes, base_seed=base_seed)
    meta_path = task.expert_dir / "train_meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    card = {
        "task": task.name,
        "algorithm": "stable-baselines3 PPO",
        "seed": meta.get("seed"),
        "timesteps": meta.get("timesteps"),
        "selected_checkpoint_steps": meta.get("selected_checkpoint_steps"),
        "selection": meta.get("selection"),
        "train_wall_s": meta.get("train_wall_s"),
        "settings": meta.get("settings", PPO_CONFIGS[task.name]),
        "versions": meta.get("versions", package_versions()),
        "files": {n: file_sha256(task.expert_dir / n) for n in ("policy.pt", "obs_rms.npz")
                  if (task.expert_dir / n).exists()},
        "evaluation": {"episodes": n_episodes, "base_seed": base_seed,
                       "protocol": "bench.evaluation.evaluate (seeded, stream 1)"},
        "returns": {
            "stochastic": {"mean": stoch.mean, "std": stoch.std},
            "deterministic": {"mean": det.mean, "std": det.std},
        },
        "references": {
            "expert": {"mean": stoch.mean, "std": stoch.std, "policy": "stochastic expert"},
            "random": {"mean": rand.mean, "std": rand.std, "policy": "uniform random"},
        },
        "mean_episode_length": float(np.mean(stoch.lengths)),
    }
    if meta.get("history"):
        card["history"] = meta["history"]
    atomic_write_text(task.expert_dir / "card.json", json.dumps(card, indent=2, default=str))
    return card


def load_expert_weights_only(task: Task) -> ExpertPolicy:
    """Load an expert before its card exists (settings from its training metadata)."""
    meta_path = task.expert_dir / "train_meta.json"
    kwargs = (json.loads(meta_path.read_text())["settings"]["policy_kwargs"]
              if meta_path.exists() else PPO_CONFIGS[task.name]["policy_kwargs"])
    policy = _build_policy(task, kwargs)
    policy.load_state_dict(torch.load(task.expert_dir / "policy.pt", map_location="cpu",
                                      weights_only=True))
    policy.eval()
    mean = var = None
    rms = task.expert_dir / "obs_rms.npz"
    if rms.exists():
        stats = np.load(rms)
        mean, var = stats["mean"], stats["var"]
    return ExpertPolicy(task, policy, mean, var, expert_hash(task))
