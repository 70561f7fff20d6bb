"""A small GitHub-flavoured Markdown table renderer (pandas' ``to_markdown`` needs tabulate).

Index levels become the leading (left-aligned) columns; MultiIndex column labels are joined
with a space ("BCND paper"). Pipes in cells are escaped.
"""

from __future__ import annotations

import pandas as pd

from reports.tables import Table, is_numeric


def _cell(value: object) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


def _column_name(col: object) -> str:
    if isinstance(col, tuple):
        return " ".join(str(c) for c in col if str(c))
    return str(col)


def frame_to_markdown(frame: pd.DataFrame) -> str:
    """``frame`` (string cells) as a Markdown pipe table, index levels first."""
    index_names = [str(n) if n is not None else "" for n in frame.index.names]
    header = [*index_names, *(_column_name(c) for c in frame.columns)]
    align = [":---"] * len(index_names) + [
        "---:" if is_numeric(frame[c]) else ":---" for c in frame.columns]
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |",
             "| " + " | ".join(align) + " |"]
    for key, row in zip(frame.index, frame.itertuples(index=False), strict=True):
        keys = key if isinstance(key, tuple) else (key,)
        lines.append("| " + " | ".join(_cell(v) for v in (*keys, *row)) + " |")
    return "\n".join(lines)


def table_to_markdown(table: Table, level: int = 3) -> str:
    """A :class:`~reports.tables.Table` as a heading, the pipe table and its notes."""
    parts = [f"{'#' * level} {table.title}", ""]
    if table.frame.empty:
        parts.append("_(no rows)_")
    else:
        parts.append(frame_to_markdown(table.frame))
    if table.notes:
        parts += [""] + [f"- {_cell(n)}" for n in table.notes]
    return "\n".join(parts) + "\n"
