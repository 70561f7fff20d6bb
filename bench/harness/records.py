"""Result records: one JSON file per finished (or failed) cell, written atomically.

A record is everything needed to trust and rebuild a number: the resolved method config,
seeds, dataset id and checksum, what information the method was given, package versions,
git commit, compute used, and the per-episode returns and normalised scores.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from bench.core.atomic import atomic_write_text
from bench.core.errors import RecordError

SCHEMA = "noisyil.result/2"
#: records written before cells carried their definition; read, but always stale
LEGACY_SCHEMAS = ("noisyil.result/1",)

__all__ = ["SCHEMA", "RecordError", "ResultRecord", "read_record", "read_records",
           "record_digest", "write_record"]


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
            (Table 1) data, where ``n_pairs`` is per eps level, and a list of levels for a
            multi-demonstrator dataset (one demonstrator per level sharing ``n_pairs``).
        status: "ok" or "failed" (then ``error`` holds type, message and traceback).
        config: the method's resolved config (``Config.to_dict()``).
        dataset: {"id", "checksum", "demonstrator_return", "demonstrator_normalized"}.
        given: the information the harness handed to the method (e.g. ["pairs"]).
        returns, normalized: per evaluation episode.
        compute: {"wall_s", "fit_wall_s", "eval_wall_s", "env_steps", "grad_steps",
            "eval_env_steps", "batched_fits"}, and "restored_stages" for a fit resumed from
            saved stages (:mod:`bench.harness.stages`; their time is in ``fit_wall_s``).
        fit_info: what the method reported about its fit (per-iteration loss and weight
            statistics for BCND, classifier risk, thresholds, ...).
        definition: what defines the experiment behind the number (resolved config, the
            budget the method was given, dataset id, evaluation protocol, normalisation
            references; see :mod:`bench.harness.definition`); a record is reused only while its
            cell's current definition is the same.
        definition_sha: SHA-256 of ``definition`` in canonical JSON.
        plugins: modules imported to register the method (a suite file's ``plugins``).
        stochastic: the same evaluation episodes with actions sampled from the learned
            policy: {"returns", "normalized"} (empty for methods without a stochastic policy).
        episodes: per-episode diagnostics on the deterministic run ("lengths" and, for the
            locomotion tasks, "x_distance": metres travelled along x), and the task's
            stand-still reference ("stand_still_return", "stand_still_normalized": the alive
            bonus alone over a full episode).
        curve: the learning curve (:mod:`bench.harness.curves`): normalised scores of a few of
            the evaluation's episodes under both acting protocols at regular points of the
            method's budget ({} for records made before curves, or methods without stages).
        machine: where the fit ran (:func:`bench.core.provenance.machine`: CPU model, torch's
            CPU capability, thread count; {} for records made before it was kept).
    """

    cell_id: str
    suite: str
    profile: str
    method: str
    label: str
    kind: str
    task: str
    noise: str
    eps: float | list[float] | None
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
    definition: dict[str, Any] = field(default_factory=dict)
    definition_sha: str = ""
    plugins: list[str] = field(default_factory=list)
    stochastic: dict[str, Any] = field(default_factory=dict)
    episodes: dict[str, Any] = field(default_factory=dict)
    curve: dict[str, Any] = field(default_factory=dict)
    machine: dict[str, Any] = field(default_factory=dict)
    schema: str = SCHEMA

    def __post_init__(self) -> None:
        if self.status not in ("ok", "failed"):
            raise ValueError(f"record status must be 'ok' or 'failed', got {self.status!r}")
        if self.status == "ok" and len(self.returns) != len(self.normalized):
            raise ValueError("record has different numbers of returns and normalized scores")

    @property
    def score(self) -> float:
        """Mean normalised score over the evaluation episodes (deterministic acting)."""
        if not self.normalized:
            return float("nan")
        return float(sum(self.normalized) / len(self.normalized))

    @property
    def stochastic_score(self) -> float:
        """Mean normalised score with sampled actions on the same episodes (NaN if absent)."""
        values = self.stochastic.get("normalized") or []
        return float(sum(values) / len(values)) if values else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def legacy(self) -> bool:
        """Written before records carried their cell's definition (so never reusable)."""
        return self.schema in LEGACY_SCHEMAS

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ResultRecord:
        if d.get("schema") != SCHEMA and d.get("schema") not in LEGACY_SCHEMAS:
            raise ValueError(f"unknown record schema {d.get('schema')!r} (expected {SCHEMA})")
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in d.items() if k in known})


def _canonical(d: dict[str, Any]) -> str:
    return json.dumps(d, sort_keys=True, allow_nan=True, separators=(",", ":"))


def record_digest(d: dict[str, Any]) -> str:
    """SHA-256 of a record's JSON content without its ``digest`` field."""
    body = {k: v for k, v in d.items() if k != "digest"}
    return hashlib.sha256(_canonical(json.loads(_canonical(body))).encode()).hexdigest()


def write_record(record: ResultRecord, folder: Path) -> Path:
    """Write ``record`` to ``folder/<cell_id>.json`` atomically, with a content digest.

    The digest lets a reader tell a record that was edited after it was written.
    """
    d = json.loads(json.dumps(record.to_dict(), allow_nan=True))
    d["digest"] = record_digest(d)
    return atomic_write_text(Path(folder) / f"{record.cell_id}.json",
                             json.dumps(d, indent=1, allow_nan=True))


def read_record(path: Path) -> ResultRecord:
    """Read one record; one-line :class:`RecordError` when it is damaged or was edited."""
    fix = "delete it and rerun the suite to recompute that cell"
    try:
        d = json.loads(Path(path).read_text())
        if not isinstance(d, dict):
            raise ValueError("not a JSON object")
        if d.get("schema") == SCHEMA and d.get("digest") != record_digest(d):
            raise RecordError(f"result record {path} was changed after it was written (its "
                              f"digest does not match); {fix}")
        return ResultRecord.from_dict(d)
    except RecordError:
        raise
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError, TypeError) as exc:
        raise RecordError(f"result record {path} is corrupted ({str(exc)[:60]}); {fix}"
                          ) from None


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

