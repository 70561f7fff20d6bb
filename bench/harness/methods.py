"""The method registry and the thin base class every method implements.

A method is one module that defines a :class:`Method` subclass and registers it (the built-in
ones live in ``baselines/`` and are listed by name in :data:`BUILTIN_METHODS`; other packages
use a ``noisyil.methods`` entry point, suite files their ``plugins``)::

    @register_method
    class MyMethod(Method):
        name = "my-method"
        description = "one line for `bench list methods`"
        needs = frozenset({Info.PAIRS})
        Config = MyConfig            # a frozen dataclass with to_dict()/from_dict()

        def fit(self, data, rng): ...

The harness hands ``fit`` a :class:`MethodInput` holding exactly what ``needs`` declares;
touching anything else raises :class:`InformationNotGranted`.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType
from typing import Any, ClassVar, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from bench.core.errors import InputError
from bench.core.registry import Registry
from bench.harness.suites import Cell, Profile


class Info(StrEnum):
    """Names of the information a method can declare (plain strings compare equal)."""

    PAIRS = "pairs"  # observations, actions, episode boundaries
    REWARDS = "rewards"  # true environment rewards (offline-RL references)
    CONFIDENCE = "confidence"  # 1 for pairs from eps = 0 demonstrations, else 0 (labelled part)
    RANKING = "ranking"  # per-episode rank: smaller eps ranks higher
    ENV = "env"  # environment interaction, within an env-step budget
    NOISE_FLAGS = "noise_flags"  # oracle: which actions the non-optimal policy produced
    NOISE_LEVEL = "noise_level"  # oracle: the eps of every pair
    CLEAN_PAIRS = "clean_pairs"  # a separate small set of clean expert pairs (DWBC, ISW-BC, ...)
    DEMONSTRATOR = "demonstrator"  # which demonstrator produced each pair (ILEED)


ALL_INFO: frozenset[str] = frozenset(Info)


class InformationNotGranted(AttributeError):
    """A method read information it did not declare."""


@dataclass(frozen=True)
class Pairs:
    """The demonstrations' (observation, action) pairs in episode order (:attr:`Info.PAIRS`).

    Attributes:
        observations: (N, obs_dim) observations.
        actions: (N, act_dim) or (N,) actions, as the demonstrator took them.
        episode_starts: indices of the pairs that start an episode.
        next_observations: the observation after each pair's step.
        terminations, truncations: whether each step ended its episode, and how.
    """

    observations: np.ndarray
    actions: np.ndarray
    episode_starts: np.ndarray
    next_observations: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray

    def __post_init__(self) -> None:
        sizes = {name: len(getattr(self, name)) for name in (
            "observations", "actions", "next_observations", "terminations", "truncations")}
        if len(set(sizes.values())) != 1:
            raise ValueError(f"pairs arrays differ in length: {sizes}")


@dataclass(frozen=True)
class ConfidenceLabels:
    """Confidence annotations (:attr:`Info.CONFIDENCE`): ``confidence`` is 1 for a pair from
    an eps = 0 demonstration and 0 otherwise where revealed, NaN elsewhere; ``labelled``
    marks the revealed pairs."""

    confidence: np.ndarray
    labelled: np.ndarray

    def __post_init__(self) -> None:
        if len(self.confidence) != len(self.labelled):
            raise ValueError(f"{len(self.confidence)} confidences but {len(self.labelled)} "
                             "labelled flags")


#: what each piece of information is handed over as (under its :class:`Info` key)
GRANTED_TYPES: dict[str, type] = {
    Info.PAIRS: Pairs, Info.REWARDS: np.ndarray, Info.CONFIDENCE: ConfidenceLabels,
    Info.RANKING: np.ndarray, Info.NOISE_FLAGS: np.ndarray, Info.NOISE_LEVEL: np.ndarray,
    Info.CLEAN_PAIRS: Pairs, Info.DEMONSTRATOR: np.ndarray,
}


class Withheld:
    """A :class:`MethodInput` attribute reading one piece of the granted information: the
    value under ``info`` (its attribute ``part`` where given, else the value itself), or
    :class:`InformationNotGranted` when the method did not declare ``info``."""

    def __init__(self, info: Info, part: str | None = None) -> None:
        self.info = info
        self.part = part
        self.name = part or str(info)

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, data: MethodInput | None, owner: type | None = None) -> Any:
        if data is None:
            return self
        value = data.granted_value(self.info, self.name)
        return getattr(value, self.part) if self.part else value


@dataclass(frozen=True)
class MethodInput:
    """What one fit receives: the spaces, the seed, and the information it declared.

    ``granted`` maps each declared :class:`Info` to its value (:data:`GRANTED_TYPES`; under
    :attr:`Info.ENV` a function making a training environment); the attributes
    (``observations``, ``rewards``, ..., :meth:`make_env`) read it and raise
    :class:`InformationNotGranted` for information outside it.
    """

    observation_space: gym.Space
    action_space: gym.Space
    seed: int
    granted: Mapping[str, Any] = field(default_factory=dict)
    env_step_budget: int = 0
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "granted", MappingProxyType(dict(self.granted)))  # read-only
        unknown = set(self.granted) - ALL_INFO
        if unknown:
            raise ValueError(f"unknown information {sorted(unknown)}; known: {sorted(ALL_INFO)}")
        for info, value in self.granted.items():
            want = GRANTED_TYPES.get(info)
            ok = callable(value) if want is None else isinstance(value, want)
            if not ok:
                raise TypeError(f"{info} must be granted as "
                                f"{'a callable' if want is None else want.__name__}, "
                                f"got {type(value).__name__}")

    @property
    def given(self) -> frozenset[str]:
        """The information the method declared, and so was given."""
        return frozenset(self.granted)

    def granted_value(self, info: Info, attr: str) -> Any:
        """The value granted under ``info``; ``attr`` names what was asked for, in the error."""
        if info not in self.granted:
            raise InformationNotGranted(
                f"the method did not declare {info!r}, so {attr} is withheld; "
                f"add Info.{info.upper()} to its `needs` if it is meant to use it")
        return self.granted[info]

    # pairs
    observations = Withheld(Info.PAIRS, "observations")
    actions = Withheld(Info.PAIRS, "actions")
    episode_starts = Withheld(Info.PAIRS, "episode_starts")
    next_observations = Withheld(Info.PAIRS, "next_observations")
    terminations = Withheld(Info.PAIRS, "terminations")
    truncations = Withheld(Info.PAIRS, "truncations")
    # extra information
    rewards = Withheld(Info.REWARDS)
    confidence = Withheld(Info.CONFIDENCE, "confidence")
    labelled = Withheld(Info.CONFIDENCE, "labelled")
    ranking = Withheld(Info.RANKING)
    noise_flags = Withheld(Info.NOISE_FLAGS)
    noise_level = Withheld(Info.NOISE_LEVEL)
    #: the clean expert set D_e (:class:`Pairs`; its size is the method's ``clean_pairs``)
    clean = Withheld(Info.CLEAN_PAIRS)
    #: per pair, the index of the demonstrator that produced it (0 .. n_demonstrators - 1)
    demonstrator = Withheld(Info.DEMONSTRATOR)

    def make_env(self) -> gym.Env:
        """A fresh training environment (methods that declared ``env``)."""
        return self.granted_value(Info.ENV, "make_env")()


@runtime_checkable
class Policy(Protocol):
    """What a fitted method hands the harness: batched actions, mean or sampled."""

    def act(self, obs: Any, deterministic: bool = True,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """Actions for a batch of observations (n, obs_dim); ``rng`` drives sampling."""
        ...


@dataclass
class FitResult:
    """A trained policy and the compute it took."""

    policy: Policy
    grad_steps: int = 0
    env_steps: int = 0
    info: dict[str, Any] = field(default_factory=dict)


class MethodConfig:
    """Mixin for method config dataclasses: dict round trip and validated overrides."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise InputError(f"unknown {cls.__name__} field(s) {sorted(unknown)}; "
                             f"known: {sorted(names)}")
        return cls(**d)

    def replace(self, **changes):
        return self.from_dict({**self.to_dict(), **changes})


class Method(ABC):
    """Base class: a config, declared information needs and ``fit``."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    needs: ClassVar[frozenset[str]] = frozenset({Info.PAIRS})
    kind: ClassVar[str] = "imitation"  # or "reference" (extra info) / "oracle" (noise flags)
    Config: ClassVar[type] = MethodConfig
    supports_batched_fits: ClassVar[bool] = False
    #: config fields added after records were published, each with the value that does what
    #: the code did before the field existed: a stored record without the field still stands
    #: for its cell while the cell's config holds that value (any other value makes it stale)
    added_config_fields: ClassVar[dict[str, Any]] = {}

    def __init__(self, config: Any | None = None) -> None:
        self.config = config if config is not None else self.Config()

    @classmethod
    def configure(cls, profile: Profile, overrides: dict[str, Any]) -> Any:
        """The config for a suite cell under ``profile``: defaults, then the cell's overrides.

        Methods whose budget scales with the profile (epochs, env steps) override this.
        """
        base = cls.Config()
        return dataclasses.replace(base, **overrides) if overrides else base

    @classmethod
    def estimate_seconds(cls, profile: Profile, cell: Cell) -> float:
        """Rough one-core training time of ``cell`` (for ``bench run --dry-run``).

        Default: interaction methods at ~800 env steps/s (SB3 PPO on Hopper, one core);
        offline methods override this.
        """
        return profile.env_steps / 800.0 if Info.ENV in cls.needs else 0.0

    @classmethod
    def staged_estimate_seconds(cls, profile: Profile, cell: Cell) -> float:
        """The share of :meth:`estimate_seconds` that the fit's stages
        (:mod:`bench.harness.stages`) cover: the most a fit resumed from saved stages skips
        (the dry run takes saved stages off a cell's estimate up to this).  Default: all of
        it; a method whose stages cover only part of its training says which part."""
        return cls.estimate_seconds(profile, cell)

    @classmethod
    def curve_points(cls, profile: Profile, cell: Cell) -> int:
        """Learning-curve points a fit of ``cell`` scores (:mod:`bench.harness.curves`), for
        cost estimates; 0 for a method that reports none."""
        return 0

    @classmethod
    def estimate_basis(cls) -> str:
        """Where :meth:`estimate_seconds`'s rates come from, in a few words (the dry run
        prints it); empty when there is nothing to say."""
        return "~800 env steps/s (SB3 PPO, one env)" if Info.ENV in cls.needs else ""

    @abstractmethod
    def fit(self, data: MethodInput) -> FitResult:
        """Train on ``data`` and return the policy."""

    def fit_many(self, datas: list[MethodInput]) -> list[FitResult]:
        """Several independent fits; methods with a batched trainer override this."""
        return [self.fit(d) for d in datas]


METHODS: Registry[type[Method]] = Registry("method")


def register_method(cls: type[Method]) -> type[Method]:
    """Class decorator: validate the declaration and register ``cls`` under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} needs a `name`")
    bad = set(cls.needs) - ALL_INFO
    if bad:
        raise ValueError(f"{cls.__name__} declares unknown information {sorted(bad)}; "
                         f"known: {sorted(ALL_INFO)}")
    if cls.kind not in ("imitation", "reference", "oracle"):
        raise ValueError(f"{cls.__name__}.kind must be imitation, reference or oracle")
    METHODS.register(cls.name, cls)
    return cls


#: The built-in methods, by name, as lazy ``"module:attr"`` entries (gymnasium-style): nothing
#: is imported until a method is asked for, so ``import bench`` loads no method code.  A
#: method added to ``baselines/`` gets its line here (``tests/test_layout.py`` checks that
#: every registered class is listed); other packages use the ``noisyil.methods`` entry points.
BUILTIN_METHODS: dict[str, str] = {
    "bc-single": "baselines.bc:BCSingle",
    "bc-ensemble": "baselines.bc:BCEnsemble",
    "bcnd": "baselines.bc:BCNDMethod",
    "bc-clean": "baselines.oracle:BCClean",
    "gail": "baselines.gail:GAILMethod",
    "dril": "baselines.dril:DRIL",
    "2iwil": "baselines.confidence:TwoIWIL",
    "ic-gail": "baselines.confidence:ICGAIL",
    "t-rex": "baselines.trex:TREX",
    "td3bc": "baselines.offline_rl:TD3PlusBC",
    "iql": "baselines.offline_rl:IQL",
    "cql": "baselines.offline_rl:CQL",
    "d3rlpy-bc": "baselines.offline_rl:D3rlpyBC",
    "discrete-bc": "baselines.offline_rl:DiscreteBC",
    "discrete-cql": "baselines.offline_rl:DiscreteCQL",
    "dwbc": "baselines.dwbc:DWBC",
    "iswbc": "baselines.iswbc:ISWBC",
    "demodice": "baselines.demodice:DemoDICE",
    "ileed": "baselines.ileed:ILEED",
    "rl-env-reward": "baselines.rl_reward:EnvRewardRL",
}
for _name, _target in BUILTIN_METHODS.items():
    METHODS.register(_name, _target)

_plugins_loaded = False


def load_methods() -> Registry[type[Method]]:
    """The method registry, with third-party ``noisyil.methods`` entry points loaded once.

    An entry point names a :class:`Method` subclass or a ``register()`` function.
    """
    global _plugins_loaded
    if _plugins_loaded:
        return METHODS
    _plugins_loaded = True
    from importlib.metadata import entry_points

    for ep in entry_points(group="noisyil.methods"):
        obj = ep.load()
        if isinstance(obj, type) and issubclass(obj, Method) and obj.name not in METHODS:
            register_method(obj)
        elif callable(obj) and not isinstance(obj, type):
            obj()  # a register() function
    return METHODS


#: plugin modules imported in this process (jobs carry them to worker processes)
IMPORTED_PLUGINS: list[str] = []


def import_plugins(modules: list[str] | tuple[str, ...]) -> None:
    """Import user modules that register methods (a file suite's ``plugins``)."""
    import importlib

    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise InputError(f"cannot import plugin module {name!r} ({exc}); put it on "
                             "PYTHONPATH or install it") from None
        if name not in IMPORTED_PLUGINS:
            IMPORTED_PLUGINS.append(name)


def get_method(name: str) -> type[Method]:
    """The registered method class called ``name``."""
    return load_methods().spec(name)
