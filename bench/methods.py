"""The method registry and the thin base class every method implements.

A method is one module in ``baselines/`` (or a third-party package exposing a
``noisyil.methods`` entry point) that defines a :class:`Method` subclass and registers it::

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
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from bench.errors import InputError
from bench.registry import Registry


class Info:
    """Names of the information a method can declare."""

    PAIRS = "pairs"  # observations, actions, episode boundaries
    REWARDS = "rewards"  # true environment rewards (offline-RL references)
    CONFIDENCE = "confidence"  # 1 for pairs from eps = 0 demonstrations, else 0 (labelled part)
    RANKING = "ranking"  # per-episode rank: smaller eps ranks higher
    ENV = "env"  # environment interaction, within an env-step budget
    NOISE_FLAGS = "noise_flags"  # oracle: which actions the non-optimal policy produced
    NOISE_LEVEL = "noise_level"  # oracle: the eps of every pair

    ALL = frozenset({PAIRS, REWARDS, CONFIDENCE, RANKING, ENV, NOISE_FLAGS, NOISE_LEVEL})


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


@dataclass
class FitResult:
    """A trained policy and the compute it took."""

    policy: Any  # has act(obs, deterministic=..., rng=...)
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
    bad = set(cls.needs) - Info.ALL
    if bad:
        raise ValueError(f"{cls.__name__} declares unknown information {sorted(bad)}; "
                         f"known: {sorted(Info.ALL)}")
    if cls.kind not in ("imitation", "reference", "oracle"):
        raise ValueError(f"{cls.__name__}.kind must be imitation, reference or oracle")
    METHODS.register(cls.name, cls)
    return cls


_loaded = False


def load_methods() -> Registry[type[Method]]:
    """Import every ``baselines`` module and third-party entry point once; return the registry.

    A new method is therefore one module in ``baselines/`` with one ``@register_method``
    (modules whose name starts with ``_`` hold shared parts and register nothing).
    """
    global _loaded
    if _loaded:
        return METHODS
    _loaded = True
    import importlib
    import pkgutil
    from importlib.metadata import entry_points

    import baselines

    for info in sorted(pkgutil.iter_modules(baselines.__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            importlib.import_module(f"baselines.{info.name}")
    for ep in entry_points(group="noisyil.methods"):
        obj = ep.load()
        if isinstance(obj, type) and issubclass(obj, Method) and obj.name not in METHODS:
            register_method(obj)
        elif callable(obj) and not isinstance(obj, type):
            obj()  # a register() function
    return METHODS


def get_method(name: str) -> type[Method]:
    """The registered method class called ``name``."""
    return load_methods().spec(name)
