"""PPO experts: training candidates, promoting one to the shipped expert, batched inference.

A shipped expert is a folder ``datasets/experts/<Task>/``: ``policy.pt`` (the SB3
``ActorCriticPolicy`` state dict), ``obs_rms.npz`` (VecNormalize observation statistics, absent
when the task trains without normalisation) and ``card.json`` (settings, steps, seed, package
versions, returns, the reference returns every score is normalised by, and the SHA-256 of the
two weight files).  Loading an expert checks those hashes, so weights and card cannot disagree
unnoticed.

``bench experts train`` never touches a shipped expert: it writes a *candidate* under
``datasets/experts/.candidates/<Task>/<run>/`` (git-ignored).  ``bench experts promote TASK RUN``
measures the candidate's card (100 seeded episodes) and swaps the whole folder in at once;
the previous expert is kept as the candidate ``previous-<time>``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from bench.core.atomic import atomic_write_text, exchange_paths
from bench.core.errors import ExpertError, InputError, StorageError
from bench.core.provenance import package_versions
from bench.data.expert_configs import PPO_CONFIGS, SETTINGS, ppo_settings
from bench.data.sb3_parts import ACTIVATIONS, vec_normalize_obs
from bench.data.tasks import SHIPPED, Task

WEIGHT_FILES = ("policy.pt", "obs_rms.npz")
#: what a promoted expert folder holds (whatever of these the candidate has)
SHIPPED_FILES = (*WEIGHT_FILES, "card.json", "train_meta.json", "train_log.jsonl")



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
        return vec_normalize_obs(obs, self.obs_mean, self.obs_var)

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


def candidates_dir(task: Task) -> Path:
    """Folder of ``task``'s training candidates (git-ignored)."""
    return task.with_expert(SHIPPED).expert_dir.parent / ".candidates" / task.base


def candidate_dir(task: Task, run: str) -> Path:
    """Folder of one candidate; ``run`` is a plain name (letters, digits, ``-_.``)."""
    if not run or not all(c.isalnum() or c in "-_." for c in run) or run.startswith("."):
        raise InputError(f"run name {run!r} must be letters, digits, '-', '_' or '.' "
                         "(e.g. --run seed1)")
    return candidates_dir(task) / run


def list_candidates(task: Task) -> list[str]:
    """Names of ``task``'s candidates that hold exported weights."""
    root = candidates_dir(task)
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if (p / "policy.pt").exists())


def expert_hash(task_or_folder: Task | Path) -> str:
    """Hash of an expert's weights and normalisation statistics (identifies its datasets)."""
    folder = task_or_folder.expert_dir if isinstance(task_or_folder, Task) else task_or_folder
    digest = hashlib.sha256()
    for name in WEIGHT_FILES:
        path = Path(folder) / name
        if path.exists():
            digest.update(file_sha256(path).encode())
    return digest.hexdigest()


def verify_expert(task: Task) -> dict:
    """The shipped expert's card, after checking its weight files against the card's hashes.

    One-line :class:`ExpertError` when the expert is missing or its files were changed.
    """
    card = task.card()
    named = "" if task.expert == SHIPPED else f" --as {task.expert}"
    fix = (f"restore the shipped files (`git checkout -- {task.expert_dir}`) or promote a "
           f"trained candidate (`bench experts promote {task.base} RUN{named}`)")
    files = card.get("files") or {}
    if "policy.pt" not in files:
        raise ExpertError(f"the card of {task.name} lists no weight hashes; rewrite it with "
                          f"`bench experts eval {task.name} --write-card`")
    for name in WEIGHT_FILES:
        path = task.expert_dir / name
        if name in files and not path.exists():
            raise ExpertError(f"expert {task.name} is missing {name}; {fix}")
        if name in files and file_sha256(path) != files[name]:
            raise ExpertError(f"expert {task.name}'s {name} does not match the hash in its "
                              f"card; {fix}")
        if name not in files and path.exists():
            raise ExpertError(f"expert {task.name} has an {name} its card does not list; {fix}")
    return card


def verified_expert_hash(task: Task) -> str:
    """:func:`expert_hash` of the shipped expert after :func:`verify_expert`."""
    verify_expert(task)
    return expert_hash(task)


def load_expert(task: Task) -> ExpertPolicy:
    """Load the shipped expert of ``task`` (one-line error if missing or tampered with)."""
    verify_expert(task)
    return load_expert_weights_only(task)


def _export(model, venv, out_dir: Path) -> None:
    """Write the policy weights (and obs statistics) atomically into ``out_dir``."""
    from bench.core.atomic import atomic_write

    atomic_write(out_dir / "policy.pt", lambda tmp: torch.save(model.policy.state_dict(), tmp))
    from stable_baselines3.common.vec_env import VecNormalize

    if isinstance(venv, VecNormalize):
        def save_rms(tmp: Path) -> None:
            with open(tmp, "wb") as fh:  # np.savez appends .npz to bare path names
                np.savez(fh, mean=venv.obs_rms.mean, var=venv.obs_rms.var,
                         count=venv.obs_rms.count)

        atomic_write(out_dir / "obs_rms.npz", save_rms)


SELECTION_STREAM = 2  # episodes used to pick the best checkpoint, never used for reporting


def _checkpoint_return(task: Task, model, venv, episodes: int) -> float:
    """Stochastic return of the current policy on selection episodes (not evaluation ones)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from bench.data.evaluation import evaluate

    norm = isinstance(venv, VecNormalize)
    snapshot = ExpertPolicy(task, model.policy, venv.obs_rms.mean.copy() if norm else None,
                            venv.obs_rms.var.copy() if norm else None, "")
    return evaluate(task, snapshot.sample, episodes, base_seed=0,
                    stream=SELECTION_STREAM).mean


def check_train_args(task: Task, *, seed: int, timesteps: int | None, run: str,
                     resume: bool, settings: str | None = None) -> Path:
    """Validate ``bench experts train``'s arguments before anything is written.

    Returns the candidate folder.  With ``resume`` a checkpoint must exist in the candidate,
    or in the shipped expert's ``_checkpoints`` (which then seeds the candidate).
    """
    if task.expert != SHIPPED:
        raise InputError(f"train candidates of the task itself ({task.base}), not of "
                         f"{task.name}; name one with `bench experts promote {task.base} RUN "
                         f"--as {task.expert}`")
    if settings is not None and settings not in SETTINGS:
        raise InputError(f"unknown --settings {settings!r} (known: {', '.join(SETTINGS)}); "
                         "add an entry to SETTINGS in bench/data/expert_configs.py")
    if settings is None and task.name not in PPO_CONFIGS:
        raise InputError(f"no PPO settings for {task.name} in bench/data/expert_configs.py; add "
                         "an entry there first")
    if timesteps is not None and (not isinstance(timesteps, int) or timesteps <= 0):
        raise InputError(f"--timesteps must be a positive number of env steps, got {timesteps}; "
                         "pass e.g. --timesteps 1000000")
    if not isinstance(seed, int) or seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {seed}")
    out = candidate_dir(task, run)
    if resume and not ((out / "_checkpoints" / "model.zip").exists()
                       or (task.expert_dir / "_checkpoints" / "model.zip").exists()):
        raise InputError(f"--resume needs a checkpoint, and neither candidate {run!r} nor the "
                         f"shipped {task.name} has one; drop --resume to start a new run")
    if not resume and (out / "_checkpoints" / "model.zip").exists():
        raise InputError(f"candidate {run!r} of {task.name} already has a checkpoint; continue "
                         "it with --resume or pick another --run name")
    return out


def train_expert(task: Task, *, seed: int = 0, timesteps: int | None = None,
                 run: str | None = None, resume: bool = False,
                 checkpoint_every: int = 100_000, select_episodes: int = 10,
                 settings: str | None = None) -> Path:
    """Train a PPO candidate for ``task`` with the settings of :mod:`bench.data.expert_configs`
    (the task's own entry, or the task-independent entry ``settings`` of ``SETTINGS``).

    Everything goes to the candidate folder ``candidate_dir(task, run)`` (``run`` defaults to
    ``seed<seed>``); the shipped expert is never touched (promote with :func:`promote`).
    Checkpoints (full SB3 model and VecNormalize) go to ``<candidate>/_checkpoints`` every
    ``checkpoint_every`` steps; ``resume`` continues from the latest one (seeding the
    candidate from the shipped expert's checkpoints when it has none).  At each checkpoint the
    stochastic return is measured on ``select_episodes`` selection episodes (a seed stream the
    evaluation never uses) and the weights are exported only when they beat the best so far
    (PPO's return is not monotone: Hopper's can fall by a third late in training).
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    run = run or f"seed{seed}"
    out_dir = check_train_args(task, seed=seed, timesteps=timesteps, run=run, resume=resume,
                               settings=settings)
    torch.set_num_threads(1)
    cfg = ppo_settings(task.name, settings)
    total = int(timesteps or cfg["n_timesteps"])
    ckpt = out_dir / "_checkpoints"
    if resume and not (ckpt / "model.zip").exists():
        shutil.copytree(task.expert_dir / "_checkpoints", ckpt, dirs_exist_ok=True)
    ckpt.mkdir(parents=True, exist_ok=True)
    log_path = ckpt / "train_log.jsonl"

    venv = make_vec_env(task.env_id, n_envs=cfg["n_envs"], seed=seed)
    if resume:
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
    meta = {"task": task.name, "seed": seed, "run": run, "timesteps": int(model.num_timesteps),
            "selected_checkpoint_steps": best["steps"],
            "selection": f"best stochastic return over {select_episodes} selection episodes "
                         f"(seed stream {SELECTION_STREAM}) among checkpoints every "
                         f"{checkpoint_every} steps",
            "train_wall_s": round(time.time() - start, 1),
            "settings_name": settings or task.name,
            "settings": {k: v for k, v in cfg.items()}, "versions": package_versions()}
    atomic_write_text(out_dir / "train_meta.json", json.dumps(meta, indent=2, default=str))
    shutil.copyfile(log_path, out_dir / "train_log.jsonl")
    return out_dir


def measure_card(task: Task, folder: Path, n_episodes: int = 100, base_seed: int = 0) -> dict:
    """The card of the expert in ``folder``: stochastic, deterministic and random returns on
    the harness's evaluation episodes, training metadata and the weight files' hashes."""
    from bench.data.evaluation import evaluate, random_act

    if n_episodes <= 0:
        raise InputError(f"--episodes must be positive, got {n_episodes}; pass e.g. "
                         "--episodes 100")
    folder = Path(folder)
    expert = load_expert_weights_only(task, folder)
    _, act_space = task.spaces()
    stoch = evaluate(task, expert.sample, n_episodes, base_seed=base_seed)

    def deterministic(obs, rngs):
        mean, _ = expert.dist_params(obs)
        if expert.discrete:
            return mean.argmax(axis=1)
        return np.clip(mean, act_space.low, act_space.high).astype(np.float32)

    det = evaluate(task, deterministic, n_episodes, base_seed=base_seed)
    rand = evaluate(task, random_act(act_space), n_episodes, base_seed=base_seed)
    meta_path = folder / "train_meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    card = {
        "task": task.name,
        "expert": task.expert,
        "algorithm": "stable-baselines3 PPO",
        "seed": meta.get("seed"),
        "timesteps": meta.get("timesteps"),
        "selected_checkpoint_steps": meta.get("selected_checkpoint_steps"),
        "selection": meta.get("selection"),
        "train_wall_s": meta.get("train_wall_s"),
        "settings_name": meta.get("settings_name", task.base),
        "settings": meta.get("settings", PPO_CONFIGS[task.base]),
        "versions": meta.get("versions", package_versions()),
        "files": {n: file_sha256(folder / n) for n in WEIGHT_FILES if (folder / n).exists()},
        "evaluation": {"episodes": n_episodes, "base_seed": base_seed,
                       "protocol": "bench.data.evaluation.evaluate (seeded, stream 1)"},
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
    return card


def write_card(task: Task, n_episodes: int = 100, base_seed: int = 0) -> dict:
    """Re-measure the shipped expert's card (its references change every normalised score)."""
    if not (task.expert_dir / "policy.pt").exists():
        raise ExpertError(f"no expert weights in {task.expert_dir}; train a candidate with "
                          f"`bench experts train {task.name}` and promote it")
    card = measure_card(task, task.expert_dir, n_episodes, base_seed)
    atomic_write_text(task.expert_dir / "card.json", json.dumps(card, indent=2, default=str))
    return card


def _trained_candidate(task: Task, run: str) -> Path:
    """The folder of ``task``'s trained candidate ``run`` (one-line error if it has none)."""
    src = candidate_dir(task, run)
    if not (src / "policy.pt").exists():
        have = ", ".join(list_candidates(task)) or "none"
        raise InputError(f"{task.name} has no trained candidate {run!r} (candidates: {have}); "
                         f"train one with `bench experts train {task.name} --run {run}`")
    return src


def _stage_expert(src: Path, stage: Path, card: dict, checkpoints: bool) -> None:
    """Fill the new folder ``stage``: ``src``'s weights and training metadata (and its
    training checkpoints if ``checkpoints``, so `--resume` continues it), then ``card``."""
    stage.mkdir(parents=True)
    for f in SHIPPED_FILES:
        if f != "card.json" and (src / f).exists():
            shutil.copy2(src / f, stage / f)
    if checkpoints and (src / "_checkpoints").is_dir():
        shutil.copytree(src / "_checkpoints", stage / "_checkpoints")
    atomic_write_text(stage / "card.json", json.dumps(card, indent=2, default=str))


def name_expert(task: Task, run: str, name: str, n_episodes: int = 100) -> dict:
    """Make candidate ``run`` the named expert ``name`` of ``task`` (task name
    ``"<task>@<name>"``, folder ``datasets/experts/named/<task>/<name>/``); returns its card.

    A named expert is never replaced: its datasets and records are identified by its hash, and
    a new one gets a new name.  The folder is assembled beside its place and renamed into it.
    """
    from bench.data.tasks import named_experts, valid_expert_name

    if not valid_expert_name(name):
        raise InputError(f"--as {name!r}: a named expert's name is letters, digits, '-' or '_' "
                         "and not 'shipped' (e.g. --as sb3-default)")
    src = _trained_candidate(task, run)
    named = task.with_expert(name)
    live = named.expert_dir
    if live.exists():
        raise InputError(f"{task.name} already has a named expert {name!r} (named experts: "
                         f"{', '.join(named_experts(task.base))}); pick another --as name")
    card = measure_card(named, src, n_episodes)
    stage = live.parent / f".{name}.name-{uuid.uuid4().hex[:8]}"
    try:
        _stage_expert(src, stage, card, checkpoints=False)
        os.rename(stage, live)
    except OSError as exc:
        raise StorageError(f"could not write the named expert {live} ({exc.strerror}); nothing "
                           "was kept") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return card


def promote(task: Task, run: str, n_episodes: int = 100) -> dict:
    """Make candidate ``run`` the shipped expert of ``task``; returns its new card.

    The new folder (weights, training metadata, and the card measured here over
    ``n_episodes`` evaluation episodes) is assembled beside the shipped one and swapped in with
    one atomic exchange, so a reader sees the old expert or the new one, never a mix.  The
    replaced expert becomes the candidate ``previous-<UTC time>``.
    """
    src = _trained_candidate(task, run)
    card = measure_card(task, src, n_episodes)
    root = task.expert_dir.parent
    stage = root / f".{task.name}.promote-{uuid.uuid4().hex[:8]}"
    live = task.expert_dir
    backup = candidates_dir(task) / (time.strftime("previous-%Y%m%dT%H%M%SZ", time.gmtime())
                                     + f"-{uuid.uuid4().hex[:6]}")
    swapped = False
    try:
        _stage_expert(src, stage, card, checkpoints=True)
        backup.parent.mkdir(parents=True, exist_ok=True)
        if not live.exists():
            os.rename(stage, live)
            swapped = True
        elif exchange_paths(stage, live):
            swapped = True
            os.rename(stage, backup)  # stage now holds the replaced expert
        else:  # no atomic exchange here: two renames, the folder briefly absent
            os.rename(live, backup)
            try:
                os.rename(stage, live)
            except OSError:
                os.rename(backup, live)  # put the old expert back
                raise
            swapped = True
    except OSError as exc:
        where = (f"the previous expert is kept in {stage if stage.exists() else backup}"
                 if swapped else "the shipped expert is unchanged")
        raise StorageError(f"could not promote {run!r} to {live} ({exc.strerror}); {where}"
                           ) from None
    finally:
        if not swapped:
            shutil.rmtree(stage, ignore_errors=True)
    return card


def load_expert_weights_only(task: Task, folder: Path | None = None) -> ExpertPolicy:
    """Load the expert weights in ``folder`` (default: the shipped one) without its card."""
    folder = Path(folder or task.expert_dir)
    if not (folder / "policy.pt").exists():
        raise ExpertError(f"expert weights missing in {folder}; train a candidate with "
                          f"`bench experts train {task.name}`")
    meta_path = folder / "train_meta.json"
    kwargs = (json.loads(meta_path.read_text())["settings"]["policy_kwargs"]
              if meta_path.exists() else PPO_CONFIGS[task.base]["policy_kwargs"])
    policy = _build_policy(task, kwargs)
    policy.load_state_dict(torch.load(folder / "policy.pt", map_location="cpu",
                                      weights_only=True))
    policy.eval()
    mean = var = None
    rms = folder / "obs_rms.npz"
    if rms.exists():
        stats = np.load(rms)
        mean, var = stats["mean"], stats["var"]
    return ExpertPolicy(task, policy, mean, var, expert_hash(folder))
