"""Offline-RL references on d3rlpy 2.6.1: TD3+BC, IQL, CQL, BC (Box); BC, CQL (Discrete).

These are *references*, not the paper's imitation methods.  The offline-RL ones (``td3bc``,
``iql``, ``cql``, ``discrete-cql``) declare ``Info.REWARDS`` and so train on the true
environment rewards the imitation methods never see; d3rlpy's BC (``d3rlpy-bc``,
``discrete-bc``) never reads rewards and declares pairs only, so its records say so.  Each

- builds a d3rlpy ``MDPDataset`` from the :class:`~bench.harness.methods.MethodInput` arrays
  with the action space given explicitly (:func:`bench.data.convert.arrays_to_mdp_dataset`;
  d3rlpy would otherwise call a Box dataset whose actions happen to be integers, e.g.
  ``zero`` noise at eps = 1, DISCRETE);
- seeds d3rlpy (Python, NumPy and torch global generators: d3rlpy's minibatch sampler draws
  from NumPy's global generator) from ``data.seed`` right before building anything;
- trains for ``grad_steps`` gradient steps (the profile's ``offline_steps``) with d3rlpy's
  logging switched off (:class:`d3rlpy.logging.NoopAdapterFactory`: nothing is written to the
  working tree) and without d3rlpy's evaluators (they reset environments unseeded; the
  harness evaluates the returned policy itself with seeded episodes);
- returns a :class:`D3rlpyPolicy` wrapping ``algo.predict``.

Settings: each reference's config class is derived from d3rlpy 2.6.1's own config dataclass
(:class:`SettingsSpec`): the named fields of, e.g., ``d3rlpy.algos.TD3PlusBCConfig`` with
d3rlpy's types and defaults, except the values the reproduction script sets (d3rlpy
repository, ``reproductions/offline/*.py`` of the 2.x scripts, which are not shipped in the
wheel), plus this project's fields (budget, widths, device, scaler switches).  Where each value
comes from: each spec's ``doc``, the settings class's docstring.  The classes are built on
first use (importing d3rlpy is slow and noisy), and ``from baselines.offline_rl import
TD3PlusBCSettings`` still works.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from bench.core.errors import BenchError
from bench.harness.methods import (
    FitResult,
    Info,
    Method,
    MethodConfig,
    MethodInput,
    register_method,
)
from bench.harness.suites import Cell, Profile

MAX_STEPS_PER_EPOCH = 10_000  # d3rlpy's default; it prints one log line per epoch


@dataclass(frozen=True)
class _D3rlpyConfig(MethodConfig):
    """Fields every d3rlpy reference shares.

    Attributes:
        grad_steps: gradient steps to run (the profile's ``offline_steps``; 500,000 in
            d3rlpy's MuJoCo reproductions).
        hidden_units: hidden layers of every network (d3rlpy's default encoder: 256, 256).
        device: d3rlpy/torch device string, e.g. ``"cpu:0"`` or ``"cuda:0"``.
    """

    grad_steps: int = 500_000
    hidden_units: tuple[int, ...] = (256, 256)
    device: str = "cpu:0"

    def __post_init__(self) -> None:
        # JSON round trips (records, overrides) hand back lists; keep the config hashable
        object.__setattr__(self, "hidden_units", tuple(int(u) for u in self.hidden_units))
        if not isinstance(self.grad_steps, int) or self.grad_steps < 1:
            raise ValueError(f"grad_steps must be a positive integer, got {self.grad_steps!r}")
        if not self.hidden_units or min(self.hidden_units) < 1:
            raise ValueError(f"hidden_units must be positive widths, got {self.hidden_units!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (tuples become lists), as records store it."""
        out = dataclasses.asdict(self)
        out["hidden_units"] = list(self.hidden_units)
        return out


# --------------------------------------------------------------------------------------------
# settings: d3rlpy's own config fields and defaults, with the reproduction scripts' values


@dataclass(frozen=True)
class SettingsSpec:
    """How one reference's settings class derives from its d3rlpy config class.

    The settings hold ``_D3rlpyConfig``'s fields (budget, widths, device), then ``fields``
    of the d3rlpy 2.6.1 config class with d3rlpy's own types and defaults, except where
    the reproduction script sets a value (``script``), then this project's ``own`` fields.
    The config fields not named (scalers and the optimiser, encoder and Q-function
    factories, and flags such as CQL's ``soft_q_backup``) are not part of a record: the
    encoders and scalers are built from the settings' own fields, the rest keep d3rlpy's
    defaults.  What enters a record is exactly the named fields, in this order.

    Attributes:
        name: the settings class's name, e.g. ``"TD3PlusBCSettings"``.
        algo_config: the d3rlpy config class, a name in ``d3rlpy.algos``.
        fields: the config class's fields the settings hold, in record order.
        script: ``{field: value}`` the reproduction script passes (each a name in
            ``fields``); empty where d3rlpy ships no script for the algorithm.
        own: ``(name, type, default)`` of fields that are not d3rlpy's (scaler switches,
            the reward multiplier, ...); a name of ``_D3rlpyConfig`` replaces its default in
            place (CQL's three hidden layers).
        doc: the settings class's docstring (where every value comes from).
    """

    name: str
    algo_config: str
    fields: tuple[str, ...]
    script: dict[str, Any]
    own: tuple[tuple[str, type, Any], ...]
    doc: str

    def __post_init__(self) -> None:
        stray = sorted(set(self.script) - set(self.fields))
        if stray:
            raise ValueError(f"{self.name}: script values {stray} are not among its fields")
        own = [name for name, _, _ in self.own]
        if len(set(self.fields) | set(own)) != len(self.fields) + len(own):
            raise ValueError(f"{self.name}: a field is named twice in fields and own")

    def build(self) -> type:
        """The frozen settings dataclass (imports d3rlpy)."""
        import d3rlpy
        import d3rlpy.algos

        algo = getattr(d3rlpy.algos, self.algo_config, None)
        theirs = {f.name: f for f in dataclasses.fields(algo)} if algo is not None else {}
        unknown = [n for n in self.fields if n not in theirs
                   or theirs[n].default is dataclasses.MISSING]
        if unknown:
            raise BenchError(f"d3rlpy {d3rlpy.__version__}'s {self.algo_config} lacks the "
                             f"field(s) {unknown} with plain defaults that {self.name} "
                             "follows; install d3rlpy 2.6.1 (pip install d3rlpy==2.6.1)")
        hints = typing.get_type_hints(algo)
        rows: list[tuple[str, Any, Any]] = []
        for name in self.fields:
            default = self.script.get(name, theirs[name].default)
            rows.append((name, hints[name], dataclasses.field(default=default)))
        rows += [(name, hint, dataclasses.field(default=default))
                 for name, hint, default in self.own]
        return dataclasses.make_dataclass(
            self.name, rows, bases=(_D3rlpyConfig,), frozen=True,
            namespace={"__module__": __name__, "__doc__": self.doc})


#: the observation-scaler switch, off (only TD3+BC's script standardises observations)
_NO_SCALER = ("standardize_observations", bool, False)

TD3PLUSBC_SPEC = SettingsSpec(
    "TD3PlusBCSettings", "TD3PlusBCConfig",
    fields=("actor_learning_rate", "critic_learning_rate", "batch_size", "gamma", "tau",
            "n_critics", "target_smoothing_sigma", "target_smoothing_clip", "alpha",
            "update_actor_interval"),
    # d3rlpy reproductions/offline/td3_plus_bc.py (2.x), which also passes
    # StandardObservationScaler (standardize_observations below) and n_steps=500000
    script={"actor_learning_rate": 3e-4, "critic_learning_rate": 3e-4, "batch_size": 256,
            "target_smoothing_sigma": 0.2, "target_smoothing_clip": 0.5, "alpha": 2.5,
            "update_actor_interval": 2},
    own=(("standardize_observations", bool, True),),
    doc="""TD3+BC (Fujimoto & Gu 2021).

    Every value d3rlpy's ``reproductions/offline/td3_plus_bc.py`` (2.x) sets: actor and
    critic learning rates 3e-4, batch 256, target smoothing sigma 0.2 / clip 0.5, alpha 2.5,
    actor update every 2 critic updates, ``StandardObservationScaler``, 500,000 steps.
    gamma, tau and the two critics are TD3PlusBCConfig defaults of d3rlpy 2.6.1 (the script
    leaves them), as is the 256-256 encoder.
    """)

IQL_SPEC = SettingsSpec(
    "IQLSettings", "IQLConfig",
    fields=("actor_learning_rate", "critic_learning_rate", "batch_size", "gamma", "tau",
            "n_critics", "expectile", "weight_temp", "max_weight"),
    # d3rlpy reproductions/offline/iql.py (2.x); its reward scaler and cosine schedule are
    # the own fields reward_multiplier and cosine_actor_lr
    script={"actor_learning_rate": 3e-4, "critic_learning_rate": 3e-4, "batch_size": 256,
            "expectile": 0.7, "weight_temp": 3.0, "max_weight": 100.0},
    own=(("reward_multiplier", float, 1000.0), ("cosine_actor_lr", bool, True), _NO_SCALER),
    doc="""Implicit Q-Learning (Kostrikov et al. 2022).

    From d3rlpy's ``reproductions/offline/iql.py`` (2.x): actor and critic learning rates
    3e-4, batch 256, expectile 0.7, weight temperature 3.0, max weight 100, rewards scaled by
    ``ReturnBasedRewardScaler(multiplier=1000)`` (r * 1000 / (max return - min return) over
    the dataset's episodes, as in the IQL paper's locomotion setting) and a cosine-annealed
    actor learning rate over the whole run (the script's T_max = n_steps = 500,000; here
    T_max = ``grad_steps``).  gamma, tau and the two critics are IQLConfig defaults.

    That script does *not* standardise observations (neither does the IQL paper's code), so
    ``standardize_observations`` defaults to False here; set it True to standardise with
    ``StandardObservationScaler`` like TD3+BC.
    """)

CQL_SPEC = SettingsSpec(
    "CQLSettings", "CQLConfig",
    fields=("actor_learning_rate", "critic_learning_rate", "temp_learning_rate",
            "alpha_learning_rate", "batch_size", "gamma", "tau", "n_critics",
            "initial_temperature", "initial_alpha", "alpha_threshold", "conservative_weight",
            "n_action_samples"),
    # d3rlpy reproductions/offline/cql.py (2.x, the fixed-weight version): conservative
    # weight 10.0 for D4RL's medium datasets and 5.0 for every other one (ours: 5.0)
    script={"actor_learning_rate": 1e-4, "critic_learning_rate": 3e-4,
            "temp_learning_rate": 1e-4, "alpha_learning_rate": 0.0, "batch_size": 256,
            "conservative_weight": 5.0, "n_action_samples": 10},
    own=(("hidden_units", tuple[int, ...], (256, 256, 256)), _NO_SCALER),
    doc="""Conservative Q-Learning (Kumar et al. 2020), continuous actions (SAC-based).

    From d3rlpy's ``reproductions/offline/cql.py`` (2.x): actor lr 1e-4, critic lr 3e-4,
    temperature lr 1e-4, three hidden layers of 256 for actor and critic, batch 256, 10
    sampled actions, a fixed conservative coefficient (``alpha_learning_rate`` 0, so the
    Lagrangian alpha stays at its initial 1.0) and ``conservative_weight`` 10.0 for the D4RL
    ``medium`` datasets, 5.0 for every other one.  Our noisy-expert data is not a ``medium``
    dataset, so 5.0 (also CQLConfig's default).  No observation scaler (the script uses none).
    The other values are CQLConfig defaults of d3rlpy 2.6.1.  d3rlpy's history holds two 2.x
    versions of this script; the other uses 256-256 layers and a Lagrangian alpha (lr 3e-4,
    threshold 10, initial e); the fixed-weight one is used here because later forks of
    d3rlpy's scripts carry it (the newest seen).  CQL costs ~130 ms per step on one CPU core
    here, so 500,000 steps take ~18 hours per cell.
    """)

BC_SPEC = SettingsSpec(
    "BCSettings", "BCConfig",
    fields=("learning_rate", "batch_size", "policy_type"),
    script={},  # d3rlpy ships no BC reproduction script
    own=(_NO_SCALER,),
    doc="""d3rlpy's BC (deterministic policy, mean-squared error).

    d3rlpy ships no BC reproduction script, so these are BCConfig defaults of d3rlpy 2.6.1:
    learning rate 1e-3, batch 100, deterministic policy, 256-256 encoder, no observation
    scaler.  (This project's own plain BC is ``bc-single``; ``bc-clean`` is the oracle.)
    """)

DISCRETE_BC_SPEC = SettingsSpec(
    "DiscreteBCSettings", "DiscreteBCConfig",
    fields=("learning_rate", "batch_size", "beta"),
    script={},  # no reproduction script
    own=(_NO_SCALER,),
    doc="""d3rlpy's DiscreteBC (cross-entropy with an L2 penalty ``beta`` on the logits).

    No reproduction script exists; DiscreteBCConfig defaults of d3rlpy 2.6.1: learning rate
    1e-3, batch 100, beta 0.5, 256-256 encoder, no observation scaler.
    """)

DISCRETE_CQL_SPEC = SettingsSpec(
    "DiscreteCQLSettings", "DiscreteCQLConfig",
    fields=("learning_rate", "batch_size", "gamma", "n_critics", "target_update_interval",
            "alpha"),
    script={},  # the only script is Atari's, which does not transfer (see the docstring)
    own=(_NO_SCALER,),
    doc="""DiscreteCQL (Double DQN + the CQL(H) penalty).

    d3rlpy's only DiscreteCQL reproduction is Atari (pixel scaler, 4-frame stack, 200-quantile
    QR head, reward clipping, lr 5e-5, alpha 4.0, target update every 2,000 steps), which
    does not transfer to 4-8 dimensional vector observations; these are DiscreteCQLConfig
    defaults of d3rlpy 2.6.1 instead: learning rate 6.25e-5, batch 32, gamma 0.99, one
    mean Q-function, target network copied every 8,000 steps, alpha 1.0, 256-256 encoder.
    With the ``quick`` profile's 20,000 steps the target network is copied only twice;
    override ``target_update_interval`` for short runs.
    """)

SPECS: dict[str, SettingsSpec] = {s.name: s for s in (
    TD3PLUSBC_SPEC, IQL_SPEC, CQL_SPEC, BC_SPEC, DISCRETE_BC_SPEC, DISCRETE_CQL_SPEC)}
_BUILT: dict[str, type] = {}


def settings_class(name: str) -> type:
    """The settings class ``name`` (a key of :data:`SPECS`), built once."""
    if name not in _BUILT:
        _BUILT[name] = SPECS[name].build()
    return _BUILT[name]


def __getattr__(name: str) -> Any:
    # ``from baselines.offline_rl import TD3PlusBCSettings`` (and unpickling) build on demand
    if name in SPECS:
        return settings_class(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class LazySettings:
    """A reference's ``Config``: its settings class, built from d3rlpy's config class on first
    use.  Importing d3rlpy takes seconds and prints gym's deprecation notice, so listing the
    methods (which imports this module) must not do it."""

    def __init__(self, spec: SettingsSpec) -> None:
        self.spec = spec

    def __get__(self, obj: Any, owner: type | None = None) -> type:
        return settings_class(self.spec.name)


class D3rlpyPolicy:
    """A trained d3rlpy algorithm behind the harness's ``act`` interface.

    Box: float32 (n, A) actions clipped to the action bounds.  Discrete: int64 (n,) actions
    (d3rlpy's indices shifted back by ``action_space.start``).
    """

    def __init__(self, algo: Any, action_space: gym.Space) -> None:
        self.algo = algo
        self.action_space = action_space
        self.discrete = isinstance(action_space, gym.spaces.Discrete)

    def act(self, obs: np.ndarray, deterministic: bool = True,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """Actions for a batch (n, obs_dim) or one observation (obs_dim,).

        Deterministic: ``algo.predict`` (the greedy action).  Stochastic: ``sample_action``
        with torch's generator seeded from ``rng`` inside a forked RNG state, so sampling is
        reproducible and leaves the global torch generator alone.
        """
        import torch

        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        x = x[None, :] if single else x
        if deterministic:
            out = self.algo.predict(x)
        else:
            rng = np.random.default_rng() if rng is None else rng
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(int(rng.integers(2**63 - 1)))
                out = self.algo.sample_action(x)
        if self.discrete:
            acts = np.asarray(out).reshape(-1).astype(np.int64) + int(self.action_space.start)
        else:
            acts = np.asarray(out, dtype=np.float32).reshape(len(x), -1)
            acts = np.clip(acts, self.action_space.low, self.action_space.high).astype(
                np.float32)
        return acts[0] if single else acts


def steps_per_epoch(n_steps: int, cap: int = MAX_STEPS_PER_EPOCH) -> int:
    """The largest divisor of ``n_steps`` not above ``cap``.

    d3rlpy runs ``n_steps // n_steps_per_epoch`` whole epochs, so a per-epoch count that does
    not divide ``n_steps`` silently drops the remainder (and 200 steps at 1,000 per epoch
    would run none at all).  Without evaluators or saved checkpoints an epoch only sets how
    often d3rlpy prints its one-line metric summary.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be positive, got {n_steps}")
    return max(d for d in range(1, min(n_steps, cap) + 1) if n_steps % d == 0)


class _D3rlpyReference(Method):
    """Shared fit: dataset, seed, d3rlpy config, training loop, policy."""

    kind: ClassVar[str] = "reference"
    needs: ClassVar[frozenset[str]] = frozenset({Info.PAIRS, Info.REWARDS})
    discrete_actions: ClassVar[bool] = False
    other_kind_method: ClassVar[str] = ""  # the method to name for the other action space

    # one-core seconds per gradient step, for dry-run estimates only (NOTES: TD3+BC ~10 ms,
    # CQL ~130 ms on this CPU; the others are rough guesses of the same order as TD3+BC)
    seconds_per_step: ClassVar[float] = 0.010

    @classmethod
    def configure(cls, profile: Profile, overrides: dict[str, Any]) -> Any:
        """Defaults with ``grad_steps`` from the profile, then the cell's overrides."""
        cfg = dataclasses.replace(cls.Config(), grad_steps=int(profile.offline_steps))
        return dataclasses.replace(cfg, **overrides) if overrides else cfg

    @classmethod
    def estimate_seconds(cls, profile: Profile, cell: Cell) -> float:
        return cls.configure(profile, dict(cell.overrides)).grad_steps * cls.seconds_per_step

    @classmethod
    def estimate_basis(cls) -> str:
        return f"{cls.seconds_per_step * 1e3:.1f} ms per d3rlpy gradient step"

    def check_action_space(self, space: gym.Space) -> None:
        """Refuse the wrong action-space type with a one-line error naming the right method."""
        ok = (isinstance(space, gym.spaces.Discrete) if self.discrete_actions
              else isinstance(space, gym.spaces.Box))
        if not ok:
            want = "Discrete" if self.discrete_actions else "Box"
            raise ValueError(f"{self.name} needs a {want} action space, got "
                             f"{type(space).__name__}; use {self.other_kind_method} instead")
        if not self.discrete_actions and not (np.all(np.isfinite(space.low))
                                              and np.all(np.isfinite(space.high))):
            # d3rlpy's tanh-squashed policies need finite bounds to scale into
            raise ValueError(f"{self.name} needs a bounded Box action space, got {space}")

    def _encoder(self) -> Any:
        from d3rlpy.models.encoders import VectorEncoderFactory

        return VectorEncoderFactory(hidden_units=list(self.config.hidden_units))

    def _observation_scaler(self) -> Any:
        from d3rlpy.preprocessing import StandardObservationScaler

        return StandardObservationScaler() if self.config.standardize_observations else None

    def _action_scaler(self, space: gym.Space) -> Any:
        """None for [-1, 1] bounds (every MuJoCo task); else min-max to the space's bounds.

        d3rlpy's continuous policies squash with tanh into [-1, 1], so other bounds need the
        action scaler (fixed to the space's bounds, not the data's range).
        """
        if self.discrete_actions or (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
            return None
        from d3rlpy.preprocessing import MinMaxActionScaler

        return MinMaxActionScaler(minimum=np.asarray(space.low, np.float32),
                                  maximum=np.asarray(space.high, np.float32))

    #: the d3rlpy config class (a name in ``d3rlpy.algos``) and its encoder-factory arguments
    algo_config: ClassVar[str] = ""
    encoders: ClassVar[tuple[str, ...]] = ("encoder_factory",)

    def d3rlpy_config(self, dataset: Any, space: gym.Space) -> Any:
        """The d3rlpy ``LearnableConfig`` for this fit (``dataset`` for data-fitted parts).

        Every field our settings share with d3rlpy's config class (learning rates, batch
        size, gamma, ...) is passed by name; the settings' other fields (budget, widths,
        scaler switches) become the encoders and scalers.
        """
        import d3rlpy.algos

        cls = getattr(d3rlpy.algos, self.algo_config)
        names = {f.name for f in dataclasses.fields(cls)}
        kwargs = {f.name: getattr(self.config, f.name)
                  for f in dataclasses.fields(self.config) if f.name in names}
        enc = self._encoder()
        kwargs.update({name: enc for name in self.encoders},
                      observation_scaler=self._observation_scaler(), **self.extra_config(dataset))
        if not self.discrete_actions:
            kwargs["action_scaler"] = self._action_scaler(space)
        return cls(**kwargs)

    def extra_config(self, dataset: Any) -> dict[str, Any]:
        """Config arguments fitted on the dataset (IQL's reward scaler); none by default."""
        return {}

    def before_training(self, algo: Any, dataset: Any) -> Any:
        """Hook run after seeding, before training; returns a per-step callback or None."""
        return None

    def fit(self, data: MethodInput) -> FitResult:
        """Train on the pairs and their true rewards; the policy acts greedily."""
        import d3rlpy
        from d3rlpy.logging import NoopAdapterFactory

        from bench.data.convert import arrays_to_mdp_dataset

        space = data.action_space
        self.check_action_space(space)
        # BC never reads rewards, so the BC references do not ask for them: d3rlpy still
        # wants a reward column, which is zeros there
        rewards = (data.rewards if Info.REWARDS in self.needs
                   else np.zeros(len(data.actions), np.float32))
        dataset = arrays_to_mdp_dataset(data.observations, data.actions, rewards,
                                        data.terminations, data.truncations, space)
        d3rlpy.seed(int(data.seed))
        algo = self.d3rlpy_config(dataset, space).create(device=self.config.device)
        step_hook = self.before_training(algo, dataset)
        counted = [0]

        def on_step(algo_: Any, epoch: int, total_step: int) -> None:
            counted[0] = total_step
            if step_hook is not None:
                step_hook()

        n = self.config.grad_steps
        algo.fit(dataset, n_steps=n, n_steps_per_epoch=steps_per_epoch(n),
                 experiment_name=self.name, with_timestamp=False,
                 logger_adapter=NoopAdapterFactory(), show_progress=False,
                 save_interval=n + 1, evaluators=None, callback=on_step)
        return FitResult(D3rlpyPolicy(algo, space), grad_steps=counted[0],
                         info={"d3rlpy_algo": type(algo).__name__,
                               "transitions": int(dataset.transition_count),
                               "episodes": len(dataset.episodes)})


@register_method
class TD3PlusBC(_D3rlpyReference):
    name = "td3bc"
    description = "reference (true rewards): d3rlpy TD3+BC, alpha 2.5, standardised obs"
    Config = LazySettings(TD3PLUSBC_SPEC)
    other_kind_method = "discrete-cql"
    algo_config = "TD3PlusBCConfig"
    encoders = ("actor_encoder_factory", "critic_encoder_factory")


@register_method
class IQL(_D3rlpyReference):
    name = "iql"
    description = "reference (true rewards): d3rlpy IQL, expectile 0.7, temperature 3.0"
    Config = LazySettings(IQL_SPEC)
    other_kind_method = "discrete-cql"
    algo_config = "IQLConfig"
    encoders = ("actor_encoder_factory", "critic_encoder_factory", "value_encoder_factory")

    def reward_scaler(self, dataset: Any) -> Any:
        """``ReturnBasedRewardScaler(multiplier)`` fitted on ``dataset``.

        When every episode has the same return (one episode, e.g. a tiny N on Hopper) the
        return range is zero and d3rlpy's scaler would divide by it; the rewards are then
        left unscaled instead.
        """
        from d3rlpy.preprocessing import ReturnBasedRewardScaler

        scaler = ReturnBasedRewardScaler(multiplier=self.config.reward_multiplier)
        scaler.fit_with_transition_picker(dataset.episodes, dataset.transition_picker)
        if not scaler.return_max - scaler.return_min > 1e-6:
            return ReturnBasedRewardScaler(return_max=1.0, return_min=0.0, multiplier=1.0)
        return scaler

    def extra_config(self, dataset: Any) -> dict[str, Any]:
        return {"reward_scaler": self.reward_scaler(dataset)}

    def before_training(self, algo: Any, dataset: Any) -> Any:
        """Cosine-anneal the actor's learning rate over the run, as the reproduction does.

        d3rlpy 2.6.1 has no scheduler option, so (like the 2.x script) the models are built
        first and torch's ``CosineAnnealingLR`` is stepped after every gradient step.
        """
        if not self.config.cosine_actor_lr:
            return None
        from torch.optim.lr_scheduler import CosineAnnealingLR

        algo.build_with_dataset(dataset)
        # d3rlpy exposes the actor's torch optimiser only through the impl's modules
        scheduler = CosineAnnealingLR(algo.impl._modules.actor_optim,
                                      T_max=self.config.grad_steps)
        return scheduler.step


@register_method
class CQL(_D3rlpyReference):
    name = "cql"
    seconds_per_step: ClassVar[float] = 0.130
    description = "reference (true rewards): d3rlpy CQL (continuous), conservative weight 5"
    Config = LazySettings(CQL_SPEC)
    other_kind_method = "discrete-cql"
    algo_config = "CQLConfig"
    encoders = ("actor_encoder_factory", "critic_encoder_factory")


@register_method
class D3rlpyBC(_D3rlpyReference):
    name = "d3rlpy-bc"
    needs: ClassVar[frozenset[str]] = frozenset({Info.PAIRS})  # BC ignores rewards
    description = "reference: d3rlpy BC (deterministic, MSE) with its default settings"
    Config = LazySettings(BC_SPEC)
    other_kind_method = "discrete-bc"
    algo_config = "BCConfig"


@register_method
class DiscreteBC(_D3rlpyReference):
    name = "discrete-bc"
    needs: ClassVar[frozenset[str]] = frozenset({Info.PAIRS})  # BC ignores rewards
    description = "reference: d3rlpy DiscreteBC with its default settings (discrete tasks)"
    Config = LazySettings(DISCRETE_BC_SPEC)
    discrete_actions = True
    other_kind_method = "d3rlpy-bc"
    algo_config = "DiscreteBCConfig"


@register_method
class DiscreteCQL(_D3rlpyReference):
    name = "discrete-cql"
    description = "reference (true rewards): d3rlpy DiscreteCQL, alpha 1 (discrete tasks)"
    Config = LazySettings(DISCRETE_CQL_SPEC)
    discrete_actions = True
    other_kind_method = "cql (or td3bc / iql)"
    algo_config = "DiscreteCQLConfig"
