"""The paper's published numbers (Sasaki & Yamashina, ICLR 2021), keyed by our labels and tasks.

Table 1 compares BCND ("Ours") against IL methods that interact with the environment;
Table 2 is the K / K_old ablation at N = 50,000 pairs with uniform noise. The paper ran
MuJoCo ``-v2`` tasks; ours are the ``-v4`` versions (:func:`our_task` maps the names).
Values are (mean, std) of the normalised score (1 = expert, 0 = uniform-random policy).
"""

from __future__ import annotations

import re

from bench.core.task_names import base_task

#: Table 1 method columns, in the paper's order ("Ours" is our label "BCND").
TABLE1_METHODS: tuple[str, ...] = ("IC-GAIL", "2IWIL", "T-REX", "GAIL", "DRIL", "BCND")

#: Table 1 rows (tasks), in the paper's order.
TABLE1_TASKS: tuple[str, ...] = ("Ant-v4", "HalfCheetah-v4", "Hopper-v4")

#: Table 2 rows (method variants), in the paper's order.
TABLE2_ROWS: tuple[str, ...] = (
    "BC-Single",
    "BC-Ensemble(K=5)",
    "BCND(K=1,K_old=1)",
    "BCND(K=5,K_old=1)",
    "BCND(K=1,K_old=5)",
    "BCND(K=5,K_old=5)",
)

#: Table 2 task columns, in the paper's order (the table adds an "Average" column).
TABLE2_TASKS: tuple[str, ...] = ("Ant-v4", "HalfCheetah-v4", "Hopper-v4", "Walker2d-v4")

# Transcribed from the paper: {row: ((mean, std) per column, in column order)}.
_TABLE1_ROWS: dict[str, tuple[tuple[float, float], ...]] = {
    "Ant-v2": ((0.631, 0.162), (1.042, 0.021), (0.586, 0.124), (0.003, 0.004),
               (1.071, 0.023), (1.055, 0.053)),
    "HalfCheetah-v2": ((0.941, 0.103), (1.024, 0.059), (0.001, 0.113), (0.106, 0.003),
                       (0.065, 0.006), (1.093, 0.092)),
    "Hopper-v2": ((1.233, 0.152), (1.223, 0.135), (0.441, 0.219), (0.000, 0.001),
                  (0.910, 0.099), (1.003, 0.045)),
}

# Columns: Ant, HalfCheetah, Hopper, Walker2d, Average.
_TABLE2_ROWS: dict[str, tuple[tuple[float, float], ...]] = {
    "BC-Single": ((0.149, 0.001), (0.305, 0.006), (0.258, 0.017), (0.071, 0.004),
                  (0.196, 0.105)),
    "BC-Ensemble(K=5)": ((0.664, 0.043), (0.459, 0.014), (0.352, 0.028), (0.279, 0.039),
                         (0.438, 0.167)),
    "BCND(K=1,K_old=1)": ((0.272, 0.184), (0.505, 0.279), (0.405, 0.206), (0.281, 0.306),
                          (0.366, 0.111)),
    "BCND(K=5,K_old=1)": ((0.903, 0.048), (1.057, 0.008), (0.602, 0.130), (0.345, 0.049),
                          (0.731, 0.320)),
    "BCND(K=1,K_old=5)": ((0.517, 0.015), (0.907, 0.007), (0.778, 0.093), (0.414, 0.085),
                          (0.654, 0.227)),
    "BCND(K=5,K_old=5)": ((0.995, 0.053), (1.058, 0.053), (0.573, 0.079), (0.364, 0.044),
                          (0.747, 0.334)),
}

#: Display order for labels outside the paper tables (Figure 2 / quickstart runs).
FIGURE_LABELS: tuple[str, ...] = ("BC-Single", "BC-Ensemble", "BCND")

_VERSION = re.compile(r"-v\d+$")


def our_task(paper_task: str) -> str:
    """Map a paper task name to ours: ``"Ant-v2"`` -> ``"Ant-v4"`` (other names unchanged)."""
    base = _VERSION.sub("", paper_task)
    if base in {"Ant", "HalfCheetah", "Hopper", "Walker2d"}:
        return f"{base}-v4"
    return paper_task


def _cells(rows: dict[str, tuple[tuple[float, float], ...]], columns: tuple[str, ...],
           rows_are_tasks: bool) -> dict[tuple[str, str], tuple[float, float]]:
    out: dict[tuple[str, str], tuple[float, float]] = {}
    for head, cells in rows.items():
        for col, value in zip(columns, cells, strict=True):
            out[(col, our_task(head)) if rows_are_tasks else (head, col)] = value
    return out


#: {(label, task): (mean, std)} of Table 1.
TABLE1: dict[tuple[str, str], tuple[float, float]] = _cells(_TABLE1_ROWS, TABLE1_METHODS, True)

#: {(label, task or "Average"): (mean, std)} of Table 2. The paper's "Average" is the mean of
#: the four task means ± their sample standard deviation (ddof = 1; checked against its rows).
TABLE2: dict[tuple[str, str], tuple[float, float]] = _cells(
    _TABLE2_ROWS, (*TABLE2_TASKS, "Average"), False)

PAPER_TABLES: dict[str, dict[tuple[str, str], tuple[float, float]]] = {
    "table1": TABLE1, "table2": TABLE2,
    # the expert-strength suite reruns Table 2 rows on another expert: the same paper entries
    "experts": TABLE2}


def paper_value(suite: str, label: str, task: str) -> tuple[float, float] | None:
    """The paper's (mean, std) for ``label`` on ``task`` in ``suite``'s table, or None."""
    # a named expert's cells (``"Hopper-v4@sb3-default"``) are compared with the same paper entry
    return PAPER_TABLES.get(suite, {}).get((label, our_task(base_task(task))))


def label_order(labels: list[str] | set[str], suite: str = "") -> list[str]:
    """``labels`` in the paper's order for ``suite`` (unknown labels last, alphabetically)."""
    known: tuple[str, ...] = {"table1": TABLE1_METHODS, "table2": TABLE2_ROWS}.get(
        suite, FIGURE_LABELS + TABLE2_ROWS + TABLE1_METHODS)
    rank = {name: i for i, name in enumerate(dict.fromkeys(known))}
    return sorted(set(labels), key=lambda s: (rank.get(s, len(rank)), s))


def task_order(tasks: list[str] | set[str], suite: str = "") -> list[str]:
    """``tasks`` in the paper's column order for ``suite`` (others after, alphabetically)."""
    known = TABLE1_TASKS if suite == "table1" else TABLE2_TASKS
    rank = {name: i for i, name in enumerate(known)}
    # a task's named experts follow it (``"Hopper-v4@sb3-default"`` after ``"Hopper-v4"``)
    return sorted(set(tasks), key=lambda s: (rank.get(base_task(s), len(rank)), base_task(s), s))
