"""A serialisable description of the action space (gymnasium Box or Discrete)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces


@dataclass(frozen=True)
class ActionSpec:
    """What the policy head needs to know about the action space.

    Attributes:
        kind: ``"box"`` (Gaussian members) or ``"discrete"`` (softmax members).
        dim: action dimension (Box) or number of actions n (Discrete); the head's output width.
        low: Box lower bounds (length ``dim``); empty for Discrete.
        high: Box upper bounds (length ``dim``); empty for Discrete.
        start: Discrete's first action value (gymnasium's ``start``); 0 for Box.
    """

    kind: str
    dim: int
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()
    start: int = 0

    @classmethod
    def from_space(cls, space: spaces.Space) -> ActionSpec:
        """Describe a gymnasium ``Box`` (1-D) or ``Discrete`` space; anything else is an error."""
        if isinstance(space, spaces.Discrete):
            return cls(kind="discrete", dim=int(space.n), start=int(space.start))
        if isinstance(space, spaces.Box):
            if len(space.shape) != 1:
                raise ValueError(f"Box action spaces must be 1-D, got shape {space.shape}")
            low = np.asarray(space.low, dtype=np.float64)
            high = np.asarray(space.high, dtype=np.float64)
            return cls(
                kind="box",
                dim=int(space.shape[0]),
                low=tuple(float(x) for x in low),
                high=tuple(float(x) for x in high),
            )
        raise ValueError(
            f"action_space must be gymnasium.spaces.Box or Discrete, got {type(space).__name__}"
        )

    @property
    def is_box(self) -> bool:
        """True for continuous (Gaussian) actions."""
        return self.kind == "box"

    def to_space(self) -> spaces.Space:
        """Rebuild the gymnasium space (Box as float32)."""
        if self.is_box:
            return spaces.Box(
                low=np.asarray(self.low, dtype=np.float32),
                high=np.asarray(self.high, dtype=np.float32),
                dtype=np.float32,
            )
        return spaces.Discrete(self.dim, start=self.start)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form; inverse of :meth:`from_dict`."""
        return {
            "kind": self.kind,
            "dim": self.dim,
            "low": list(self.low),
            "high": list(self.high),
            "start": self.start,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ActionSpec:
        """Inverse of :meth:`to_dict`."""
        return cls(
            kind=str(data["kind"]),
            dim=int(data["dim"]),
            low=tuple(float(x) for x in data["low"]),
            high=tuple(float(x) for x in data["high"]),
            start=int(data["start"]),
        )
