"""``bench report``: write the report of a results folder and print its path.

Errors are raised as ``ValueError`` subclasses (:class:`~reports.report.ReportError`,
:class:`bench.harness.records.RecordError`) with one-line messages; ``bench.cli`` prints them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from reports.aggregate import ACTING
from reports.readings import AS_STORED, Readings
from reports.report import ReportError, report_formats, write_report

DEFAULT_RESULTS = Path("results")


def _suite_folders(root: Path) -> list[Path]:
    return sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")
                  and ((p / "records").is_dir() or any(p.glob("*.json"))))


def resolve_results(results: str | Path | None, root: Path = DEFAULT_RESULTS) -> Path:
    """The results folder to report on.

    ``None`` means ``root`` (``results/``) when it holds exactly one suite folder (a folder
    with a ``records/`` subfolder or record files); otherwise a one-line :class:`ReportError`.
    """
    if results is not None:
        return Path(results)
    if not root.is_dir():
        raise ReportError(f"no {root}/ folder here; run a suite first "
                          "(`bench run --suite quickstart`) or pass a results folder")
    if (root / "records").is_dir():
        return root
    suites = _suite_folders(root)
    if len(suites) == 1:
        return suites[0]
    if not suites:
        raise ReportError(f"{root}/ holds no suite results; run a suite first "
                          "(`bench run --suite quickstart`) or pass a results folder")
    names = ", ".join(p.name for p in suites)
    raise ReportError(f"{root}/ holds several suites ({names}); pass one, e.g. "
                      f"`bench report {suites[0]}`")


@dataclass(frozen=True)
class ReportOptions:
    """What one ``bench report`` is asked to do (the command line builds it from its arguments).

    Attributes:
        results: the results folder; None picks the one suite folder under ``results/``
            (:func:`resolve_results`).
        format: ``"md"``, ``"latex"`` or ``"csv"``.
        out: where to write the report; None for ``<results>/report``.
        figures: draw the figures.
        reps: bootstrap replications of the IQM intervals.
        include_stale: keep stale records in the tables, marked.
        acting: the score tabulated (see :func:`reports.report.build_report`).
        readings: the harness's views of the records (stale ones, default protocol, configs
            under today's code; :class:`reports.readings.Readings`); the default reads them
            as stored.
    """

    results: Path | None = None
    format: str = "md"
    out: Path | None = None
    figures: bool = True
    reps: int = 2000
    include_stale: bool = False
    acting: str = "profile"
    readings: Readings = AS_STORED

    def __post_init__(self) -> None:
        for name in ("results", "out"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, Path(value))
        report_formats(self.format)
        if self.acting not in ACTING:
            raise ReportError(f"unknown acting protocol {self.acting!r}; use one of "
                              f"{', '.join(ACTING)}")
        if self.reps < 1:
            raise ReportError(f"reps must be a positive number of bootstrap replications, "
                              f"got {self.reps}")


def main(options: ReportOptions) -> Path:
    """Run ``bench report`` for ``options``; prints and returns the path of the written report."""
    path = write_report(resolve_results(options.results), formats=(options.format,),
                        figures=options.figures, out_dir=options.out, reps=options.reps,
                        include_stale=options.include_stale, acting=options.acting,
                        readings=options.readings)
    print(path)
    return path
