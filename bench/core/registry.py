"""A small gymnasium-style registry: ``register`` / ``make`` / ``spec`` with lazy entry points.

One instance holds each kind of registered thing (tasks, noise models, methods, suites), so
every listing (``bench list``) and every "unknown name" error looks and behaves the same.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Callable, Iterator
from typing import Any, Generic, TypeVar

T = TypeVar("T")


class UnknownNameError(KeyError):
    """A name that is not registered; its message names the known ones."""

    def __str__(self) -> str:  # KeyError quotes its message otherwise
        return str(self.args[0])


class DuplicateNameError(ValueError):
    """Registering a name twice."""


def load_entry_point(target: str) -> Any:
    """Resolve a ``"module:attr"`` string to the object it names."""
    if ":" not in target:
        raise ValueError(f"entry point {target!r} must look like 'package.module:attribute'")
    module_name, attr = target.split(":", 1)
    obj: Any = importlib.import_module(module_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


class Registry(Generic[T]):
    """Named objects of one kind, optionally given as lazy ``"module:attr"`` strings."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, T | str] = {}
        self._plugins_loaded: Callable[[], None] | None = None

    def register(self, name: str, obj: T | str) -> None:
        """Add ``obj`` under ``name``; refuse a name that is already taken.

        The one exception: a lazy ``"module:attr"`` entry is replaced by the very object it
        names (importing the module registers it, as a decorator does).
        """
        if name in self._entries:
            lazy = self._entries[name]
            named = f"{getattr(obj, '__module__', '')}:{getattr(obj, '__qualname__', '')}"
            if not (isinstance(lazy, str) and not isinstance(obj, str) and lazy == named):
                raise DuplicateNameError(
                    f"{self.kind} {name!r} is already registered; pick another name")
        self._entries[name] = obj

    def unregister(self, name: str) -> None:
        """Remove ``name`` (tests and plugins that replace an entry use this)."""
        self._entries.pop(name, None)

    def spec(self, name: str) -> T:
        """The registered object for ``name`` (lazy entry points are resolved and cached)."""
        if name not in self._entries:
            close = difflib.get_close_matches(name, list(self._entries), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            known = ", ".join(sorted(self._entries))
            raise UnknownNameError(f"unknown {self.kind} {name!r}{hint} (known: {known})")
        obj = self._entries[name]
        if isinstance(obj, str):
            obj = load_entry_point(obj)
            self._entries[name] = obj
        return obj  # type: ignore[return-value]

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._entries))

    def names(self) -> list[str]:
        """Registered names, sorted."""
        return sorted(self._entries)
