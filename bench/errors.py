"""Exception types the command line turns into one-line errors (exit status 2)."""

from __future__ import annotations

from bench.registry import DuplicateNameError, UnknownNameError


class BenchError(RuntimeError):
    """A user-facing failure whose message already names the fix."""


def _expected() -> tuple[type[BaseException], ...]:
    from bench.datasets import DatasetError

    return (BenchError, DatasetError, UnknownNameError, DuplicateNameError, ValueError,
            FileNotFoundError, PermissionError)




EXPECTED_ERRORS: tuple[type[BaseException], ...] = _expected()
