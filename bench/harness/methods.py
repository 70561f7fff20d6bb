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
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, ClassVar, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from bench.core.errors import InputError
from bench.core.registry import Registry


class Info(StrEnum):
    """Names of the information a method can declare (plain strings compare equal)."""

    PAIRS = "pairs"  # observations, actions, episode boundaries
    REWARDS = "rewards"  # true environment rewards (offline-RL references)
    CONFIDENCE = "confidence"  # 1 for pairs from eps = 0 demonstrations, else 0 (labelled part)
    RANKING = "ranking"  # per-episode rank: smaller eps ranks higher
    ENV = "env"  # environment interaction, within an env-step budget
    NOISE_FLAGS = "noise_flags"  # oracle: which actions the non-optimal policy produced
    NOISE_LEVEL = "noise_level"  # oracle: the eps of every pair


ALL_INFO: frozenset[str] = frozenset(Info)


class InformationNotGranted(AttributeError):
    """A method read information it did not declare."""


@dataclass(frozen=True)
class MethodInput:
    """What one fit receives.  Fields outside ``given`` are withheld and raise on access."""

    given: frozenset[str]
    observation_space: gym.Space
    action_space: gym.Space
    seed: int
    _observations: np.ndarray | None = None
    _actions: np.ndarray | None = None
    _episode_starts: np.ndarray | None = None
    _next_observations: np.ndarray | None = None
    _terminations: np.ndarray | None = None
    _truncations: np.ndarray | None = None
    _rewards: np.ndarray | None = None
    _confidence: np.ndarray | None = None
    _labelled: np.ndarray | None = None
    _ranking: np.ndarray | None = None
    _noise_flags: np.ndarray | None = None
    _noise_level: np.ndarray | None = None
    _make_env: Callable[[], gym.Env] | None = None
    env_step_budget: int = 0
    extras: dict[str, Any] = field(default_factory=dict)

    def _get(self, info: str, attr: str):
        if info not in self.given:
            raise InformationNotGranted(
                f"the method did not declare {info!r}, so {attr} is withheld; "
                f"add Info.{info.upper()} to its `needs` if it is meant to use it")
        return getattr(self, f"_{attr}")

    # pairs
    observations = property(lambda self: self._get(Info.PAIRS, "observations"))
    actions = property(lambda self: self._get(Info.PAIRS, "actions"))
    episode_starts = property(lambda self: self._get(Info.PAIRS, "episode_starts"))
    next_observations = property(lambda self: self._get(Info.PAIRS, "next_observations"))
    terminations = property(lambda self: self._get(Info.PAIRS, "terminations"))
    truncations = property(lambda self: self._get(Info.PAIRS, "truncations"))
    # extra information
    rewards = property(lambda self: self._get(Info.REWARDS, "rewards"))
    confidence = property(lambda self: self._get(Info.CONFIDENCE, "confidence"))
    labelled = property(lambda self: self._get(Info.CONFIDENCE, "labelled"))
    ranking = property(lambda self: self._get(Info.RANKING, "ranking"))
    noise_flags = property(lambda self: self._get(Info.NOISE_FLAGS, "noise_flags"))
    noise_level = property(lambda self: self._get(Info.NOISE_LEVEL, "noise_level"))

    def make_env(self) -> gym.Env:
        """A fresh training environment (methods that declared ``env``)."""
        return self._get(Info.ENV, "make_env")()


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
    def configure(cls, profile: Any, overrides: dict[str, Any]) -> Any:
        """The config for a suite cell under ``profile``: defaults, then the cell's overrides.

        Methods whose budget scales with the profile (epochs, env steps) override this.
        """
        base = cls.Config()
        return dataclasses.replace(base, **overrides) if overrides else base

    @classmethod
    def estimate_seconds(cls, profile: Any, cell: Any) -> float:
        """Rough one-core training time of ``cell`` (for ``bench run --dry-run``).

        Default: interaction methods at ~800 env steps/s (SB3 PPO on Hopper, one core);
        offline methods override this.
        """
        return profile.env_steps / 800.0 if Info.ENV in cls.needs else 0.0

    @classmethod
    def curve_points(cls, profile: Any, cell: Any) -> int:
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
