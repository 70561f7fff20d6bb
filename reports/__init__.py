"""Reports: tables (paper layouts), IQM intervals and figures from stored result records.

``write_report(results_dir)`` writes ``results_dir/report/report.md`` (and/or ``report.tex``,
``report.csv``) plus ``figures/*.png|pdf``; ``bench report`` is its command line.
"""

from reports.report import ReportError, build_report, write_report

__all__ = ["ReportError", "build_report", "write_report"]
