"""How a task name carries its expert: ``"Hopper-v4"`` is the task with its shipped expert,
``"Hopper-v4@sb3-default"`` the same task with the named expert ``sb3-default``.

The one place that spells the convention, so the data layer, the harness and the reports
(which import nothing above :mod:`bench.core`) read and write names alike.
"""

from __future__ import annotations

#: the expert a plain task name means
SHIPPED = "shipped"
#: the separator between a task and its named expert
SEP = "@"


def split_task_name(name: str) -> tuple[str, str]:
    """``(base task, expert)`` of a task name; a plain name (or ``"<task>@shipped"``) has the
    expert ``"shipped"``: ``"Hopper-v4@sb3-default"`` -> ``("Hopper-v4", "sb3-default")``."""
    base, _, expert = name.partition(SEP)
    return base, expert or SHIPPED


def base_task(name: str) -> str:
    """The registered task a task name runs on, without its expert (``"Hopper-v4"``)."""
    return split_task_name(name)[0]


def task_name(base: str, expert: str = SHIPPED) -> str:
    """The canonical name of ``base`` with ``expert``: the plain name for the shipped expert."""
    return base if expert == SHIPPED else f"{base}{SEP}{expert}"
