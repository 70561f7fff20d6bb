"""Result records: one JSON file per finished (or failed) cell, written atomically.

A record is everything needed to trust and rebuild a number: the resolved method config,
seeds, dataset id and checksum, what information the method was given, package versions,
git commit, compute used, and the per-episode returns and normalised scores.
"""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from bench.tasks import REPO_ROOT

SCHEMA = "noisyil.result/1"


class RecordError(ValueError):
    """A record file that cannot be read; the message names the file and the fix."""


@dataclass(frozen=True)
class ResultRecord:
    """One cell's outcome.

    Attributes:
        cell_id: stable hash of the cell's definition (the file name).
        suite, profile: where the cell came from.
        method: registered method name; label: display name of the variant (Table 2 rows).
        kind: "imitation" (a method under test), "reference" (uses extra information such as
            true rewards) or "oracle" (reads the noise flags).
        task, noise, eps, n_pairs, seed: the cell's coordinates; ``eps`` is None for pooled
            (Table 1) data, where ``n_pairs`` is per eps level.
        status: "ok" or "failed" (then ``error`` holds type, message and traceback).
        config: the method's resolved config (``Config.to_dict()``).
        dataset: {"id", "checksum", "demonstrator_return", "demonstrator_normalized"}.
        given: the information the harness handed to the method (e.g. ["pairs"]).
        returns, normalized: per evaluation episode.
        compute: {"wall_s", "fit_wall_s", "eval_wall_s", "env_steps", "grad_steps",
            "eval_env_steps", "batched_fits"}.
        fit_info: what the method reported about its fit (per-iteration loss and weight
            statistics for BCND, classifier risk, thresholds, ...).
    """

    cell_id: str
    suite: str
    profile: str
    method: str
    label: str
    kind: str
    task: str
    noise: str
    eps: float | None
    n_pairs: int
    seed: int
    status: str
    config: dict[str, Any] = field(default_factory=dict)
    dataset: dict[str, Any] = field(default_factory=dict)
    given: list[str] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    normalized: list[float] = field(default_factory=list)
    compute: dict[str, Any] = field(default_factory=dict)
    fit_info: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    git_commit: str = ""
    created: str = ""
    error: dict[str, str] | None = None
    schema: str = SCHEMA

    def __post_init__(self) -> None:
        if self.status not in ("ok", "failed"):
            raise ValueError(f"record status must be 'ok' or 'failed', got {self.status!r}")
        if self.status == "ok" and len(self.returns) != len(self.normalized):
            raise ValueError("record has different numbers of returns and normalized scores")

    @property
    def score(self) -> float:
        """Mean normalised score over the evaluation episodes."""
        if not self.normalized:
            return float("nan")
        return float(sum(self.normalized) / len(self.normalized))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ResultRecord:
        if d.get("schema") != SCHEMA:
            raise ValueError(f"unknown record schema {d.get('schema')!r} (expected {SCHEMA})")
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in d.items() if k in known})


def write_record(record: ResultRecord, folder: Path) -> Path:
    """Write ``record`` to ``folder/<cell_id>.json`` through a temp file and a rename."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{record.cell_id}.json"
    tmp = folder / f".{record.cell_id}.json.tmp{os.getpid()}"
    with open(tmp, "w") as fh:
        json.dump(record.to_dict(), fh, indent=1, allow_nan=True)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def read_record(path: Path) -> ResultRecord:
    """Read one record (one-line :class:`RecordError` when it is damaged)."""
    try:
        return ResultRecord.from_dict(json.loads(Path(path).read_text()))
    except (json.JSONDecodeError, ValueError, TypeError) as exc:
        raise RecordError(f"result record {path} is corrupted ({str(exc)[:60]}); delete it "
                          "and rerun the suite to recompute that cell") from None


def read_records(folder: Path, strict: bool = True) -> list[ResultRecord]:
    """All records in ``folder`` (its ``records/`` subfolder if present), sorted by cell id."""
    folder = Path(folder)
    if (folder / "records").is_dir():
        folder = folder / "records"
    if not folder.is_dir():
        raise RecordError(f"no results folder {folder}; run a suite first "
                          "(`bench run --suite quickstart`)")
    out = []
    for path in sorted(folder.glob("*.json")):
        try:
            out.append(read_record(path))
        except RecordError:
            if strict:
                raise
    return out


def git_commit() -> str:
    """The current commit of the project checkout (with ``-dirty`` if modified), or ''."""
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True,
                             text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=REPO_ROOT, capture_output=True, text=True,
                               timeout=5).stdout.strip()
        return f"{sha}-dirty" if sha and dirty else sha
    except (OSError, subprocess.SubprocessError):
        return ""
