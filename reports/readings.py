"""How today's code reads stored records: the three views a report takes from the harness.

Reports compute from stored records only. Three questions about those records belong to the
harness, whose definitions change over time: which records are stale (made under another
definition of their cell, or superseded by a changed suite row), which score a profile's
records show by default, and what a record's config means under today's code (fields added
since it was written, at their old values). The ``bench`` commands ask the harness once and
pass the answers down as one :class:`Readings`; the default, :data:`AS_STORED`, reads every
record as stored: nothing stale, every score deterministic, the stored config.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.harness.records import ResultRecord

#: ``stale_of(folder)``: {cell id: reason} of the folder's stale records
StaleOf = Callable[[Path], Mapping[str, str]]
#: ``acting_of(profile, task)``: the acting protocol ("deterministic" or "stochastic") the
#: reports show by default for that profile's records of that task
ActingOf = Callable[[str, str], str]
#: ``config_of(record)``: the record's method config as the current code reads it
ConfigOf = Callable[[ResultRecord], Mapping[str, Any]]


@dataclass(frozen=True)
class Readings:
    """The harness's views of stored records (see the module docstring); a None view reads
    records as stored.

    Attributes:
        stale_of: the stale records of a folder (``bench.harness.definition.stale_in_folder``).
        acting_of: the default protocol of a profile and task
            (``bench.harness.suites.report_acting``).
        config_of: a record's config under today's code
            (``bench.harness.definition.config_as_now``).
    """

    stale_of: StaleOf | None = None
    acting_of: ActingOf | None = None
    config_of: ConfigOf | None = None

    def stale(self, folder: Path) -> dict[str, str]:
        """{cell id: reason} of ``folder``'s stale records ({} without ``stale_of``)."""
        return dict(self.stale_of(Path(folder))) if self.stale_of is not None else {}

    def protocol(self, record: ResultRecord, acting: str) -> str:
        """The protocol whose score a table shows for ``record`` when asked for ``acting``:
        ``acting`` itself, or for ``"profile"`` what ``acting_of`` names (deterministic
        without it)."""
        if acting != "profile":
            return acting
        return self.acting_of(record.profile, record.task) if self.acting_of else "deterministic"

    def config(self, record: ResultRecord) -> Mapping[str, Any]:
        """``record``'s config under today's code (the stored one without ``config_of``)."""
        return self.config_of(record) if self.config_of is not None else record.config


#: every record read as stored
AS_STORED = Readings()
