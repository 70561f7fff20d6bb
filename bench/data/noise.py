"""Noise models: how the noisy demonstrator departs from the expert (paper section 6.1).

At every step the demonstrator draws z ~ U(0, 1) and acts with the (sampled) expert action
when z >= eps(s), otherwise with the episode's non-optimal policy pi.  A noise model is one
registered :class:`NoiseModel` subclass: it gives eps(s) and pi's action.  Its parameters
beyond eps (dataclass fields) are set through a :class:`NoiseSpec`, written
``name:key=value,...`` on the command line and in suite files (``region-uniform:dim=4``).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import gymnasium as gym
import numpy as np

from bench.core.errors import InputError
from bench.core.registry import Registry

if TYPE_CHECKING:
    from bench.data.tasks import Task

NOISE: Registry[type[NoiseModel]] = Registry("noise model")

#: a noise parameter's value (the fields of the noise models are ints and floats)
ParamValue = int | float
Params = tuple[tuple[str, ParamValue], ...]


def register_noise(cls: type[NoiseModel]) -> type[NoiseModel]:
    """Class decorator adding a noise model to the registry under ``cls.name``."""
    NOISE.register(cls.name, cls)
    return cls


@dataclass(frozen=True)
class NoiseModel:
    """Base class.  ``eps`` is the probability of acting with the non-optimal policy.

    Fields a subclass adds after ``action_space`` are its parameters (see :class:`NoiseSpec`);
    ``task_params`` names those whose default depends on the task (:meth:`task_defaults`).
    """

    eps: float
    action_space: gym.Space

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    supports_discrete: ClassVar[bool] = False
    supports_box: ClassVar[bool] = True
    task_params: ClassVar[tuple[str, ...]] = ()
    example: ClassVar[str] = ""  # a spec with parameters, for error messages

    def __post_init__(self) -> None:
        if not (0.0 <= float(self.eps) <= 1.0) or np.isnan(self.eps):
            raise InputError(f"eps must lie in [0, 1], got {self.eps}; pass e.g. --eps 0.3")
        discrete = isinstance(self.action_space, gym.spaces.Discrete)
        if discrete and not self.supports_discrete:
            raise InputError(f"noise model {self.name!r} needs a Box action space; "
                             "use --noise uniform for discrete tasks")
        if not discrete and not self.supports_box:
            raise InputError(f"noise model {self.name!r} needs a Discrete action space")

    @classmethod
    def param_fields(cls) -> dict[str, tuple[type, ParamValue]]:
        """{parameter: (int or float, the class's own default)} of this noise model."""
        hints = typing.get_type_hints(cls)
        return {f.name: (hints[f.name], f.default) for f in dataclasses.fields(cls)
                if f.name not in ("eps", "action_space")}

    @classmethod
    def check_param(cls, key: str, value: ParamValue) -> str | None:
        """What is wrong with ``key=value`` regardless of the task, and the fix (None when it
        is fine)."""
        return None

    @classmethod
    def task_defaults(cls, task: Task, given: Mapping[str, ParamValue]) -> dict[str, ParamValue]:
        """Defaults of the :attr:`task_params` not in ``given`` on ``task`` (none by default)."""
        return {}

    @classmethod
    def check_for_task(cls, params: Mapping[str, ParamValue], task: Task) -> str | None:
        """What is wrong with the full parameters on ``task``, and the fix (None when they
        fit it)."""
        return None

    def eps_at(self, obs: np.ndarray) -> float:
        """Probability of a non-optimal action in state ``obs`` (constant by default)."""
        return float(self.eps)

    def region_mask(self, observations: np.ndarray) -> np.ndarray | None:
        """For state-dependent noise, which rows of ``observations`` lie in its region
        (None for noise that is the same everywhere)."""
        return None

    def nonoptimal_action(self, obs: np.ndarray, expert_action: np.ndarray,
                          rng: np.random.Generator) -> np.ndarray:
        """The non-optimal policy's action."""
        raise NotImplementedError

    def step(self, obs: np.ndarray, expert_action: np.ndarray,
             rng: np.random.Generator) -> tuple[np.ndarray, bool]:
        """(action taken, whether the non-optimal policy produced it) for one step."""
        eps = self.eps_at(obs)
        z = rng.random()
        if z >= eps:
            return expert_action, False
        return self.nonoptimal_action(obs, expert_action, rng), True


@register_noise
@dataclass(frozen=True)
class UniformNoise(NoiseModel):
    """U(-u, u) for Box actions; a uniformly random action for Discrete ones."""

    name: ClassVar[str] = "uniform"
    description: ClassVar[str] = "pi = U(-u, u) (Box) or a uniformly random action (Discrete)"
    supports_discrete: ClassVar[bool] = True

    def nonoptimal_action(self, obs, expert_action, rng):
        space = self.action_space
        if isinstance(space, gym.spaces.Discrete):
            return np.asarray(space.start + rng.integers(space.n), dtype=np.int64)
        return rng.uniform(space.low, space.high).astype(space.dtype)


@register_noise
@dataclass(frozen=True)
class GaussianNoise(NoiseModel):
    """N(a*, I) around the expert's sampled action, clipped to the action bounds."""

    name: ClassVar[str] = "gaussian"
    description: ClassVar[str] = "pi = N(a*, I) around the sampled expert action, clipped"

    def nonoptimal_action(self, obs, expert_action, rng):
        space = self.action_space
        a = expert_action + rng.standard_normal(space.shape)
        return np.clip(a, space.low, space.high).astype(space.dtype)


@register_noise
@dataclass(frozen=True)
class ZeroNoise(NoiseModel):
    """The deterministic non-optimal policy a = 0."""

    name: ClassVar[str] = "zero"
    description: ClassVar[str] = "pi = the deterministic action a = 0"

    def nonoptimal_action(self, obs, expert_action, rng):
        return np.zeros(self.action_space.shape, dtype=self.action_space.dtype)


@dataclass(frozen=True)
class RegionDefault:
    """A task's default noise region ``obs[dim] > threshold``.

    Attributes:
        dim: the observation coordinate (gymnasium's layout of the task's observations).
        threshold: the median of that coordinate over the shipped expert's states, rounded to
            two decimals, so the expert's demonstrations spend about half their states inside.
        meaning: what the coordinate is, in gymnasium's words.
    """

    dim: int
    threshold: float
    meaning: str


#: the region ``region-uniform`` uses on each task unless ``dim`` is given: a joint angle
#: the expert's gait swings through, split at its median over 5,000 states of the shipped
#: expert (eps = 0, seed 12), so every episode spends about half its states inside.  Fraction
#: of states inside on held-out expert data (seeds 7 and 3, 3,000 states each), then in a
#: region-uniform eps = 0.5 dataset (seed 3, 3,000 pairs: inside / noisy steps), the noisy
#: demonstrator's own state distribution:
#:
#: ============== ======== ========= ============= ==================
#: task           obs dim  threshold expert inside eps 0.5 in / noisy
#: ============== ======== ========= ============= ==================
#: Hopper-v4      4        0.34      0.506 / 0.517 0.644 / 0.322
#: HalfCheetah-v4 4        -0.04     0.489 / 0.472 0.489 / 0.258
#: Walker2d-v4    5        -0.14     0.505 / 0.499 0.744 / 0.362
#: Ant-v4         9        -0.17     0.494 / 0.498 0.448 / 0.223
#: ============== ======== ========= ============= ==================
#:
#: HalfCheetah's back thigh (obs 2) splits the expert's states as evenly but the noise drives
#: the demonstrator out of it (9% of its states inside at eps 0.5), so the back foot serves.
#: Tasks not listed (the discrete ones) need an explicit ``dim``.
REGION_DEFAULTS: dict[str, RegionDefault] = {
    "Hopper-v4": RegionDefault(4, 0.34, "angle of the foot joint (rad)"),
    "HalfCheetah-v4": RegionDefault(4, -0.04, "angle of the back foot (rad)"),
    "Walker2d-v4": RegionDefault(5, -0.14, "angle of the left thigh joint (rad)"),
    "Ant-v4": RegionDefault(9, -0.17, "angle between the torso and the back-left leg's hip "
                                      "link (rad)"),
}


@register_noise
@dataclass(frozen=True)
class RegionUniformNoise(UniformNoise):
    """State-dependent eps(s): uniform noise with probability eps only in one state region.

    The region is ``obs[dim] > threshold``; outside it the demonstrator errs with
    ``eps_outside``.  This is the paper's future-work setting, where mistakes cluster in
    part of the state space.  Datasets take ``dim`` and ``threshold`` from the task's
    :data:`REGION_DEFAULTS` unless given (a ``dim`` given alone splits at 0); the field
    defaults below only serve direct construction.
    """

    dim: int = 0
    threshold: float = 0.0
    eps_outside: float = 0.0

    name: ClassVar[str] = "region-uniform"
    description: ClassVar[str] = ("state-dependent eps(s): uniform noise where obs[dim] > "
                                  "threshold, eps_outside elsewhere (defaults per task)")
    task_params: ClassVar[tuple[str, ...]] = ("dim", "threshold")
    example: ClassVar[str] = "region-uniform:dim=4,threshold=0.34"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.eps_outside <= 1.0:
            raise InputError(f"eps_outside must lie in [0, 1], got {self.eps_outside}")

    @classmethod
    def check_param(cls, key, value):
        if key == "dim" and value < 0:
            return f"dim must be a non-negative observation index, got {value}; e.g. dim=0"
        if key == "eps_outside" and not 0.0 <= value <= 1.0:
            return f"eps_outside must lie in [0, 1], got {value}; e.g. eps_outside=0.1"
        return None

    @classmethod
    def task_defaults(cls, task, given):
        if "dim" in given:
            return {"threshold": 0.0}
        region = REGION_DEFAULTS.get(task.base)
        if region is None:
            n = task.spaces()[0].shape[0]
            raise InputError(f"noise {cls.name!r} has no default region on {task.name}; give "
                             f"one, e.g. {cls.name}:dim=0,threshold=0.0 (its observations "
                             f"have dims 0-{n - 1})")
        return {"dim": region.dim, "threshold": region.threshold}

    @classmethod
    def check_for_task(cls, params, task):
        n = task.spaces()[0].shape[0]
        if params["dim"] >= n:
            return (f"dim={params['dim']} is outside {task.name}'s observations; pick a dim "
                    f"in 0-{n - 1}")
        return None

    def eps_at(self, obs: np.ndarray) -> float:
        return float(self.eps) if obs[self.dim] > self.threshold else float(self.eps_outside)

    def region_mask(self, observations: np.ndarray) -> np.ndarray:
        return np.asarray(observations)[:, self.dim] > self.threshold


def _format(value: ParamValue) -> str:
    return str(value) if isinstance(value, int) else repr(float(value))


@dataclass(frozen=True)
class NoiseSpec:
    """A registered noise model and the parameters given for it, in a canonical form.

    ``params`` is sorted by key, holds each value as its field's type (ints widen to floats)
    and leaves out values equal to the model's own default, except the :attr:`task_params`
    (their default depends on the task, so giving one always says something).  ``str(spec)``
    is the name alone when no parameter is given: today's noises keep their dataset and cell
    ids, and ``NoiseSpec.parse(str(spec)) == spec``.
    """

    name: str
    params: Params = ()

    def __post_init__(self) -> None:
        cls = NOISE.spec(self.name)  # unknown: one line listing the known models
        fields = cls.param_fields()
        clean: dict[str, ParamValue] = {}
        for item in self.params:
            if not (isinstance(item, (tuple, list)) and len(item) == 2):
                raise InputError(f"noise {self.name!r}: parameters must be (key, value) pairs, "
                                 f"got {item!r}")
            key, value = item
            if key not in fields:
                known = ", ".join(fields) if fields else "none"
                fix = f"e.g. {cls.example}" if cls.example else f"use plain {self.name!r}"
                raise InputError(f"noise {self.name!r} has no parameter {key!r} (its "
                                 f"parameters: {known}); {fix}")
            if key in clean:
                raise InputError(f"noise {self.name!r}: parameter {key!r} given twice")
            kind, default = fields[key]
            clean[key] = _coerce(self.name, key, value, kind)
            problem = cls.check_param(key, clean[key])
            if problem:
                raise InputError(f"noise {self.name!r}: {problem}")
            if key not in cls.task_params and clean[key] == default:
                del clean[key]
        object.__setattr__(self, "params", tuple(sorted(clean.items())))

    def __str__(self) -> str:
        if not self.params:
            return self.name
        return self.name + ":" + ",".join(f"{k}={_format(v)}" for k, v in self.params)

    @property
    def model_class(self) -> type[NoiseModel]:
        """The registered :class:`NoiseModel` subclass."""
        return NOISE.spec(self.name)

    @classmethod
    def parse(cls, text: str) -> NoiseSpec:
        """``name`` or ``name:key=value,key=value`` (values are numbers)."""
        if not isinstance(text, str) or not text.strip():
            raise InputError(f"a noise must be a name such as 'uniform', got {text!r}")
        name, sep, rest = text.strip().partition(":")
        name = name.strip()
        if not sep:
            return cls(name)
        example = getattr(NOISE.spec(name), "example", "") or f"{name}:key=value"
        if not rest.strip():
            raise InputError(f"noise {text!r}: nothing after ':'; give key=value pairs, e.g. "
                             f"{example}")
        params = []
        for term in rest.split(","):
            key, eq, raw = term.partition("=")
            if not eq or not key.strip() or not raw.strip():
                raise InputError(f"noise {text!r}: {term.strip()!r} is not key=value; write "
                                 f"e.g. {example}")
            params.append((key.strip(), _number(raw.strip())))
        return cls(name, tuple(params))

    @classmethod
    def of(cls, value: NoiseSpec | str | Mapping[str, Any]) -> NoiseSpec:
        """A spec from itself, its text (:meth:`parse`) or a table ``{name = ..., key = ...}``
        (a suite file's inline table)."""
        if isinstance(value, NoiseSpec):
            return value
        if isinstance(value, str):
            return cls.parse(value)
        if isinstance(value, Mapping):
            if "name" not in value or not isinstance(value["name"], str):
                raise InputError(f"a noise table needs a name, e.g. {{ name = "
                                 f"\"region-uniform\", dim = 4 }}, got {dict(value)!r}")
            return cls(value["name"], tuple((k, v) for k, v in value.items() if k != "name"))
        raise InputError(f"a noise must be a name, 'name:key=value' or a table, got {value!r}")

    def resolve(self, task: Task) -> Params:
        """Every parameter the model is built with on ``task``: the given ones, the task's
        defaults for :attr:`NoiseModel.task_params`, the model's own for the rest; one-line
        error when they do not fit the task (a ``dim`` beyond its observations)."""
        cls = self.model_class
        fields = cls.param_fields()
        if not fields:
            return ()
        given = dict(self.params)
        full = {k: default for k, (_, default) in fields.items()}
        full.update(cls.task_defaults(task, given))
        full.update(given)
        problem = cls.check_for_task(full, task)
        if problem:
            raise InputError(f"noise {str(self)!r}: {problem}")
        return tuple(sorted(full.items()))


def _number(text: str) -> ParamValue:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        raise InputError(f"noise parameter value {text!r} is not a number; write e.g. "
                         "dim=4 or threshold=0.34") from None


def _coerce(name: str, key: str, value: Any, kind: type) -> ParamValue:
    """``value`` as the field's type: ints stay ints, ints widen to floats, finite floats."""
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise InputError(f"noise {name!r}: {key} must be an integer, got {value!r}")
        return int(value)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"noise {name!r}: {key} must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise InputError(f"noise {name!r}: {key} must be a finite number, got {value!r}")
    return float(value)


def make_noise(name: str, eps: float, action_space: gym.Space, **params) -> NoiseModel:
    """Instantiate the registered noise model ``name``."""
    return NOISE.spec(name)(eps=eps, action_space=action_space, **params)
