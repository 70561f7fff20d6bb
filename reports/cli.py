"""``bench report``: write the report of a results folder and print its path.

Errors are raised as ``ValueError`` subclasses (:class:`~reports.report.ReportError`,
:class:`bench.harness.records.RecordError`) with one-line messages; ``bench.cli`` prints them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from reports.report import ReportError, write_report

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


def main(args: argparse.Namespace) -> Path:
    """Run ``bench report`` for parsed ``args`` (.results, .format, .out, .no_figures).

    Optional: ``.stale`` ({cell id: reason}, computed by the caller from today's cell
    definitions), ``.include_stale``, ``.acting`` and ``.acting_of`` (see
    :func:`reports.report.build_report`).

    An optional ``.reps`` sets the bootstrap replications of the IQM intervals (default 2000).

    Prints and returns the path of the written report.
    """
    results = resolve_results(getattr(args, "results", None))
    out = getattr(args, "out", None)
    path = write_report(results, formats=(getattr(args, "format", None) or "md",),
                        figures=not getattr(args, "no_figures", False),
                        out_dir=Path(out) if out else None,
                        reps=int(getattr(args, "reps", None) or 2000),
                        stale=getattr(args, "stale", None),
                        include_stale=bool(getattr(args, "include_stale", False)),
                        acting=getattr(args, "acting", None) or "profile",
                        acting_of=getattr(args, "acting_of", None))
    print(path)
    return path
