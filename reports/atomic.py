"""Atomic report output through the project's one writer (:mod:`bench.core.atomic`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bench.core.atomic import atomic_write, atomic_write_text


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    return atomic_write_text(path, text)


def save_figure(fig: Any, path: Path, **kwargs: Any) -> Path:
    """``fig.savefig`` to ``path`` atomically; the format comes from ``path``'s suffix."""
    fmt = Path(path).suffix.lstrip(".")
    meta = {"Software": None} if fmt == "png" else {"CreationDate": None}
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, metadata=meta, **kwargs))
