"""Epsilon-corrupted demonstration datasets, stored as Minari datasets.

A dataset is fully named by a :class:`DatasetSpec` (task, noise kind and parameters, eps, N,
seed) plus the hash of the expert that produced it; its id is derived from those, so the same
spec always maps to the same id and a second build is a cache hit.  Noise parameters enter the
id as a hash (``-p<6 hex>`` after the noise name) of every parameter the model is built with;
noises without parameters (uniform, gaussian, zero) name no hash.  Each dataset folder holds
Minari's own files (loadable with plain ``minari.load_dataset``) and ``noisyil.json``: the
spec, the expert hash, a content checksum and build statistics.  Folders are written under a
temporary name and renamed into place, so a half-written dataset is never visible.

Per step the dataset records observation, action, reward, termination, truncation and, in
``infos``, ``nonoptimal`` (the non-optimal policy produced the action) and ``eps`` (the
noise level of the episode).  Both ``infos`` arrays are aligned with ``actions``, with one
padding entry at the end (Minari stores one info row per observation).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import time
import uuid
import warnings
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from bench.core.atomic import atomic_write_text, exchange_paths
from bench.core.errors import DatasetError, InputError, StorageError
from bench.core.provenance import package_versions
from bench.data.experts import ExpertPolicy, load_expert
from bench.data.noise import NOISE, NoiseModel, NoiseSpec, make_noise
from bench.data.rollout import Episode, rollout
from bench.data.tasks import REPO_ROOT, get_task

NAMESPACE = "noisyil"
SIDECAR = "noisyil.json"
TABLE1_EPS = tuple(round(0.05 * i, 2) for i in range(21))  # 0.0, 0.05, ..., 1.0 (see docs)
TMP_PREFIX = ".tmp-"  # builds in progress: .tmp-<pid>-<random>/, renamed into place when done


def store_path() -> Path:
    """Root of the dataset store (``$NOISYIL_DATASETS``, default ``datasets/store``)."""
    return Path(os.environ.get("NOISYIL_DATASETS", REPO_ROOT / "datasets" / "store"))


@contextmanager
def _minari_root(path: Path):
    """Point Minari at ``path`` for the duration of a call (it reads the variable lazily)."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


@dataclass(frozen=True)
class DatasetSpec:
    """What to collect.  ``eps_levels`` (pooled data) replaces ``eps`` when given.

    For pooled data ``n_pairs`` is the number of pairs *per level* (Table 1: 10,000).
    ``noise`` may carry parameters (``"region-uniform:dim=4"``, see
    :class:`~bench.data.noise.NoiseSpec`); the spec keeps the bare name in ``noise`` and
    every parameter the model is built with on this task, defaults filled in, in
    ``noise_params`` (so ``region-uniform`` and the same region given explicitly are one
    dataset).
    """

    task: str
    noise: str = "uniform"
    eps: float = 0.0
    n_pairs: int = 50_000
    seed: int = 0
    eps_levels: tuple[float, ...] | None = None
    noise_params: tuple[tuple[str, int | float], ...] = ()

    def __post_init__(self) -> None:
        task = get_task(self.task)  # unknown task: one-line error listing the known ones
        given = NoiseSpec.of(self.noise)
        if self.noise_params:
            given = NoiseSpec(given.name, given.params + tuple(self.noise_params))
        noise_cls = given.model_class
        if task.discrete and not noise_cls.supports_discrete:
            raise InputError(f"noise {given.name!r} needs continuous actions and {self.task} "
                             "has discrete ones; use --noise uniform")
        object.__setattr__(self, "noise", given.name)
        object.__setattr__(self, "noise_params", given.resolve(task))
        levels = self.eps_levels if self.eps_levels is not None else (self.eps,)
        for e in levels:
            if not isinstance(e, (int, float)) or np.isnan(e) or not 0.0 <= e <= 1.0:
                raise InputError(f"eps must lie in [0, 1], got {e}; pass e.g. --eps 0.3")
        if not isinstance(self.n_pairs, (int, np.integer)) or self.n_pairs <= 0:
            raise InputError(f"the number of pairs must be a positive integer, got "
                             f"{self.n_pairs}; pass e.g. --pairs 50000")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError(f"seed must be a non-negative integer, got {self.seed}")

    @property
    def noise_spec(self) -> NoiseSpec:
        """The noise with every parameter it is built with (defaults written out)."""
        return NoiseSpec(self.noise, self.noise_params)

    @property
    def noise_label(self) -> str:
        """The noise as ``name:key=value,...`` (the name alone for noises without parameters)."""
        return str(self.noise_spec)

    @property
    def levels(self) -> tuple[float, ...]:
        """The noise levels collected: one, or every level of pooled data."""
        return self.eps_levels if self.eps_levels is not None else (float(self.eps),)

    @property
    def total_pairs(self) -> int:
        """Pairs in the dataset (``n_pairs`` per level)."""
        return self.n_pairs * len(self.levels)

    @property
    def mean_eps(self) -> float:
        """The average noise level over the pairs (levels are equally sized)."""
        return float(np.mean(self.levels))

    @property
    def eps_label(self) -> str:
        """``"0.30"``, or ``"pooled(21)"`` for pooled data."""
        if self.eps_levels is not None:
            return f"pooled({len(self.levels)})"
        return f"{self.eps:.2f}"

    def dataset_id(self, expert_sha: str) -> str:
        """Deterministic Minari id: the spec and the expert's hash, no dots."""
        task = get_task(self.task)
        if self.eps_levels is not None:
            digest = hashlib.sha256(json.dumps(self.levels).encode()).hexdigest()[:6]
            eps_part = f"pooled{len(self.levels)}x{digest}"
        else:
            eps_part = f"eps{int(round(self.eps * 1000)):04d}"
        params = ""
        if self.noise_params:
            raw = json.dumps(sorted(self.noise_params))
            params = "-p" + hashlib.sha256(raw.encode()).hexdigest()[:6]
        return (f"{NAMESPACE}/{task.slug.replace('-v', 'v')}-{self.noise}{params}-{eps_part}"
                f"-n{self.n_pairs}-s{self.seed}-x{expert_sha[:8]}-v0")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["eps_levels"] = list(self.eps_levels) if self.eps_levels is not None else None
        d["noise_params"] = [list(p) for p in self.noise_params]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> DatasetSpec:
        """Inverse of :meth:`to_dict`.  A sidecar written before the task defaults of noise
        parameters names none: its data used the model's own field defaults, as here."""
        d = dict(d)
        if d.get("eps_levels") is not None:
            d["eps_levels"] = tuple(d["eps_levels"])
        params = tuple(tuple(p) for p in d.get("noise_params", ()))
        if not params:
            fields = NOISE.spec(d.get("noise", "uniform")).param_fields()
            params = tuple((k, default) for k, (_, default) in fields.items())
        d["noise_params"] = params
        return cls(**d)


def table1_spec(task: str, seed: int = 0) -> DatasetSpec:
    """The paper's Table 1 data: 10,000 uniform-noise pairs at each eps, pooled.

    The paper lists eps in {0.05, ..., 1.0} but labels confidence by eps = 0, which only
    makes sense if an eps = 0 level exists: we include eps = 0 (21 levels).
    """
    return DatasetSpec(task=task, noise="uniform", n_pairs=10_000, seed=seed,
                       eps_levels=TABLE1_EPS)


@dataclass
class NoisyDataset:
    """A loaded dataset as flat arrays (one row per state-action pair)."""

    dataset_id: str
    spec: DatasetSpec
    observations: np.ndarray
    next_observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    nonoptimal: np.ndarray
    eps: np.ndarray
    episode_starts: np.ndarray  # index of each episode's first pair
    meta: dict = field(default_factory=dict)

    @property
    def n_pairs(self) -> int:
        return len(self.actions)

    @property
    def checksum(self) -> str:
        return self.meta["checksum"]

    @property
    def episode_bounds(self) -> list[tuple[int, int]]:
        """(start, end) pair indices of each episode."""
        ends = list(self.episode_starts[1:]) + [self.n_pairs]
        return list(zip(self.episode_starts.tolist(), [int(e) for e in ends]))

    def spaces(self) -> tuple[gym.Space, gym.Space]:
        return get_task(self.spec.task).spaces()


def noise_statistics(ds: NoisyDataset) -> dict:
    """What the stored pairs say about the noise: the fraction of noisy steps (the
    ``nonoptimal`` flags) and, for state-dependent noise, the fraction of states inside its
    region and of noisy steps inside and outside it."""
    out: dict = {"noise": ds.spec.noise_label, "pairs": ds.n_pairs,
                 "noisy_fraction": float(np.mean(ds.nonoptimal))}
    _, act_space = ds.spaces()
    model = make_noise(ds.spec.noise, 0.0, act_space, **dict(ds.spec.noise_params))
    inside = model.region_mask(ds.observations)
    if inside is not None:
        flags = np.asarray(ds.nonoptimal, bool)
        out["region"] = {
            **dict(ds.spec.noise_params),
            "inside_fraction": float(np.mean(inside)),
            "noisy_fraction_inside": float(np.mean(flags[inside])) if inside.any() else None,
            "noisy_fraction_outside": (float(np.mean(flags[~inside])) if (~inside).any()
                                       else None),
        }
    return out


def content_checksum(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over the named arrays' dtypes, shapes and bytes, in sorted name order."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def _flat_arrays(episodes: list[Episode], eps_per_episode: list[float],
                 discrete: bool) -> dict[str, np.ndarray]:
    act_dtype = np.int64 if discrete else np.float32
    return {
        "observations": np.concatenate([np.asarray(e.observations[:-1], np.float64)
                                        for e in episodes]),
        "next_observations": np.concatenate([np.asarray(e.observations[1:], np.float64)
                                             for e in episodes]),
        "actions": np.concatenate([np.asarray(e.actions, act_dtype) for e in episodes]),
        "rewards": np.concatenate([np.asarray(e.rewards, np.float64) for e in episodes]),
        "terminations": np.concatenate([np.asarray(e.terminations, bool) for e in episodes]),
        "truncations": np.concatenate([np.asarray(e.truncations, bool) for e in episodes]),
        "nonoptimal": np.concatenate([np.asarray(e.flags, bool) for e in episodes]),
        "eps": np.concatenate([np.full(e.length, eps, np.float64)
                               for e, eps in zip(episodes, eps_per_episode)]),
        "episode_starts": np.cumsum([0] + [e.length for e in episodes[:-1]]).astype(np.int64),
    }


def noisy_step_fn(expert: ExpertPolicy, noise: NoiseModel):
    """Step function for :func:`bench.data.rollout.rollout`: sampled expert action, then noise."""

    def step(obs: np.ndarray, rngs: list[np.random.Generator]):
        expert_actions = expert.sample(obs, rngs)
        actions, flags = [], []
        for row, rng in enumerate(rngs):
            a, flag = noise.step(obs[row], expert_actions[row], rng)
            actions.append(a)
            flags.append(flag)
        return np.stack(actions), np.asarray(flags)

    return step


def collect(spec: DatasetSpec, expert: ExpertPolicy | None = None,
            n_envs: int = 16) -> tuple[list[Episode], list[float], float]:
    """Run the noisy demonstrator; returns (episodes, eps of each episode, seconds)."""
    task = get_task(spec.task)
    expert = expert or load_expert(task)
    _, act_space = task.spaces()
    episodes, eps_of = [], []
    start = time.perf_counter()
    for level_index, eps in enumerate(spec.levels):
        noise = make_noise(spec.noise, eps, act_space, **dict(spec.noise_params))
        # pooled levels use separate seed streams so levels never share episodes
        base = spec.seed if spec.eps_levels is None else spec.seed * 1000 + level_index
        eps_eps = rollout(task, noisy_step_fn(expert, noise), base_seed=base, stream=0,
                          pair_budget=spec.n_pairs, n_envs=n_envs)
        episodes += eps_eps
        eps_of += [float(eps)] * len(eps_eps)
    return episodes, eps_of, time.perf_counter() - start


def dataset_dir(dataset_id: str) -> Path:
    return store_path() / dataset_id


def build(spec: DatasetSpec, *, n_envs: int = 16, force: bool = False,
          verbose: bool = False) -> NoisyDataset:
    """Build (or, on a cache hit, load) the dataset of ``spec``."""
    import minari

    task = get_task(spec.task)
    expert = load_expert(task)
    ds_id = spec.dataset_id(expert.sha256)
    final = dataset_dir(ds_id)
    if (final / SIDECAR).exists() and not force:
        return load(ds_id)  # a folder without its sidecar is a torn one: built again
    obs_space, act_space = task.spaces()
    episodes, eps_of, seconds = collect(spec, expert, n_envs)
    arrays = _flat_arrays(episodes, eps_of, isinstance(act_space, gym.spaces.Discrete))
    buffers = []
    from minari.data_collector.episode_buffer import EpisodeBuffer

    for i, (ep, eps) in enumerate(zip(episodes, eps_of)):
        flags = np.asarray(ep.flags + [False], bool)
        buffers.append(EpisodeBuffer(
            id=i, seed=ep.seed,
            observations=np.asarray(ep.observations, obs_space.dtype),
            actions=np.asarray(ep.actions, act_space.dtype),
            rewards=np.asarray(ep.rewards, np.float64),
            terminations=np.asarray(ep.terminations, bool),
            truncations=np.asarray(ep.truncations, bool),
            infos={"nonoptimal": flags, "eps": np.full(len(flags), eps, np.float64)},
        ))
    # checksum over what a reader will get back (stored dtypes), see load()
    stored = _arrays_from_buffers(buffers)
    # the demonstrator's return counts only episodes that ended on their own or at the time
    # limit, not the one the pair budget cut
    limit = gym.spec(task.env_id).max_episode_steps
    complete = [e.ret for e in episodes
                if e.terminations[-1] or (e.truncations[-1] and e.length == limit)]
    meta = {
        "dataset_id": ds_id, "spec": spec.to_dict(), "expert_sha256": expert.sha256,
        "checksum": content_checksum(stored), "n_pairs": int(len(arrays["actions"])),
        "n_episodes": len(episodes), "nonoptimal_fraction": float(arrays["nonoptimal"].mean()),
        "demonstrator_return": {"mean": float(np.mean(complete)) if complete else None,
                                "std": float(np.std(complete)) if complete else None,
                                "episodes": len(complete)},
        "collect_seconds": round(seconds, 3),
        "pairs_per_second": round(len(arrays["actions"]) / seconds, 1),
        "versions": package_versions(),
    }
    _sweep_abandoned_builds()
    tag = f"{os.getpid()}@{socket.gethostname()}-{uuid.uuid4().hex[:8]}"
    tmp_root = store_path() / f"{TMP_PREFIX}{tag}"  # pid and host: see the sweep below
    try:
        with _minari_root(tmp_root), warnings.catch_warnings():
            # minari nags about optional contact/permalink fields on every build
            warnings.simplefilter("ignore", UserWarning)
            minari.create_dataset_from_buffers(
                dataset_id=ds_id, buffer=buffers, env=task.env_id,
                algorithm_name=f"PPO expert + {spec.noise_label} noise",
                author="noisy-il-bench", description=json.dumps(spec.to_dict()),
                data_format="hdf5")
        atomic_write_text(tmp_root / ds_id / SIDECAR, json.dumps(meta, indent=2))
        final.parent.mkdir(parents=True, exist_ok=True)
        ns_meta = tmp_root / NAMESPACE / "namespace_metadata.json"
        if ns_meta.exists() and not (store_path() / NAMESPACE / ns_meta.name).exists():
            atomic_write_text(store_path() / NAMESPACE / ns_meta.name, ns_meta.read_text())
        if final.exists() and (force or not (final / SIDECAR).exists()):
            # replace in one step where the filesystem can; the old copy lands in tmp_root
            if not exchange_paths(tmp_root / ds_id, final):
                shutil.rmtree(final)
        if not final.exists():
            try:
                os.rename(tmp_root / ds_id, final)
            except OSError:
                if not (final / SIDECAR).exists():  # not a concurrent build finished first
                    raise
    except OSError as exc:
        raise StorageError(f"could not write dataset {ds_id} into {store_path()} "
                           f"({(exc.strerror or str(exc)).lower()}); free some space or pass "
                           "another store in NOISYIL_DATASETS, then rerun (nothing was kept)"
                           ) from None
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    if verbose:
        print(f"built {ds_id}: {meta['n_pairs']} pairs, {meta['pairs_per_second']:.0f} pairs/s")
    return load(ds_id)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _sweep_abandoned_builds() -> int:
    """Remove the temporary folders of this host's builds whose process is gone (``kill -9``);
    other hosts' builds on a shared store are left alone."""
    root = store_path()
    host = socket.gethostname()
    n = 0
    for tmp in root.glob(f"{TMP_PREFIX}*") if root.is_dir() else []:
        name = tmp.name[len(TMP_PREFIX):]
        if "@" in name:
            pid, _, rest = name.partition("@")
            here = rest.rsplit("-", 1)[0] == host
        else:  # the older ".tmp-<pid>-<random>" form named no host: taken as this one's
            pid, here = name.split("-")[0], True
        if here and pid.isdigit() and not _pid_alive(int(pid)):
            shutil.rmtree(tmp, ignore_errors=True)
            n += 1
    return n


def _arrays_from_buffers(episodes) -> dict[str, np.ndarray]:
    """Flat arrays from Minari episodes (EpisodeBuffer or EpisodeData: same field names)."""
    obs = [np.asarray(e.observations) for e in episodes]
    infos = [e.infos for e in episodes]
    lengths = [len(np.asarray(e.rewards)) for e in episodes]
    return {
        "observations": np.concatenate([o[:-1] for o in obs]),
        "next_observations": np.concatenate([o[1:] for o in obs]),
        "actions": np.concatenate([np.asarray(e.actions) for e in episodes]),
        "rewards": np.concatenate([np.asarray(e.rewards) for e in episodes]),
        "terminations": np.concatenate([np.asarray(e.terminations) for e in episodes]),
        "truncations": np.concatenate([np.asarray(e.truncations) for e in episodes]),
        "nonoptimal": np.concatenate([np.asarray(i["nonoptimal"])[:-1] for i in infos]),
        "eps": np.concatenate([np.asarray(i["eps"])[:-1] for i in infos]),
        "episode_starts": np.cumsum([0] + lengths[:-1]).astype(np.int64),
    }


def read_meta(dataset_id: str) -> dict:
    """The sidecar of a stored dataset."""
    path = dataset_dir(dataset_id) / SIDECAR
    if not path.exists():
        raise DatasetError(f"no dataset {dataset_id!r} in {store_path()}; build it with "
                           "`bench data build` (see `bench data list`)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DatasetError(f"metadata of {dataset_id} is corrupted ({exc.msg}); rebuild it "
                           "with `bench data build ... --force`") from None


def load(dataset_id: str, verify: bool = True) -> NoisyDataset:
    """Load a stored dataset; ``verify`` recomputes and checks the content checksum."""
    import minari

    meta = read_meta(dataset_id)
    fix = "delete it and rebuild with `bench data build ... --force`"
    try:
        with _minari_root(store_path()):
            mds = minari.load_dataset(dataset_id)
            episodes = list(mds.iterate_episodes())
    except Exception as exc:  # h5py raises OSError/KeyError variants on damaged files
        raise DatasetError(f"dataset {dataset_id} cannot be read ({type(exc).__name__}: "
                           f"{str(exc)[:80]}); it is truncated or damaged: {fix}") from None
    if not episodes:
        raise DatasetError(f"dataset {dataset_id} holds no episodes: {fix}")
    arrays = _arrays_from_buffers(episodes)
    if verify and content_checksum(arrays) != meta["checksum"]:
        raise DatasetError(f"dataset {dataset_id} does not match its checksum: {fix}")
    if len(arrays["actions"]) != meta["n_pairs"]:
        raise DatasetError(f"dataset {dataset_id} has {len(arrays['actions'])} pairs, its "
                           f"metadata says {meta['n_pairs']}: {fix}")
    return NoisyDataset(dataset_id=dataset_id, spec=DatasetSpec.from_dict(meta["spec"]),
                        meta=meta, **arrays)


def list_datasets() -> list[dict]:
    """Sidecars of every complete dataset in the store."""
    root = store_path()
    if not root.exists():
        return []
    out = []
    for sidecar in sorted(root.glob(f"{NAMESPACE}/*/{SIDECAR}")):
        try:
            out.append(json.loads(sidecar.read_text()))
        except json.JSONDecodeError:
            out.append({"dataset_id": str(sidecar.parent.relative_to(root)),
                        "error": "corrupted metadata"})
    return out
