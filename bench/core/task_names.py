"""How a task name carries its expert: ``"Hopper-v4"`` is the task with its shipped expert,
``"Hopper-v4@sb3-default"`` the same task with the named expert ``sb3-default``.

The one place that spells the convention, so the data layer, the harness and the reports
(which import nothing above :mod:`bench.core`) read and write names alike.
"""

from __future__ import annotations

from bench.core.errors import InputError

#: the expert a plain task name means
SHIPPED = "shipped"
#: the separator between a task and its named expert
SEP = "@"


def split_task_name(name: str) -> tuple[str, str]:
    """``(base task, expert)`` of a task name; a plain name (or ``"<task>@shipped"``) has the
    expert ``"shipped"``: ``"Hopper-v4@sb3-default"`` -> ``("Hopper-v4", "sb3-default")``."""
    base, sep, expert = name.partition(SEP)
    # "<task>@" keeps its empty expert name, which the task registry refuses with one line
    return base, expert if sep else SHIPPED


def base_task(name: str) -> str:
    """The registered task a task name runs on, without its expert (``"Hopper-v4"``)."""
    return split_task_name(name)[0]


def task_name(base: str, expert: str = SHIPPED) -> str:
    """The canonical name of ``base`` with ``expert``: the plain name for the shipped expert."""
    return base if expert == SHIPPED else f"{base}{SEP}{expert}"


def cell_task(task: str, expert: str) -> str:
    """The task of a suite's cell on ``task`` with the experts axis's ``expert``: a task that
    names its own expert keeps it under the axis's ``"shipped"`` and refuses another."""
    base, own = split_task_name(task)
    if expert == SHIPPED:
        return task_name(base, own)
    if own != SHIPPED and own != expert:
        raise InputError(f"task {task!r} names its expert {own!r} and the experts axis names "
                         f"{expert!r}; list the plain task {base!r} with experts = "
                         f"[{own!r}, {expert!r}]")
    return task_name(base, expert)
