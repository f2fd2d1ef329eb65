"""Tasks: each one a package of its state, settings, skill, training recipe and fit record.

A task (:class:`Task`) is what the executor runs for an action: its runtime
(the skill, chosen by :func:`get`), its own settings (a frozen dataclass, in
``ExecutorConfig.tasks`` under the task's name), its state vector as a named
structure, its training recipe (the trainers run it) and the typed fit record
its models are stored with.  Built in: :mod:`~cogskills.tasks.valve`
(``"valve-turn"``) and :mod:`~cogskills.tasks.pick` (``"pick-up"``, ``"push"``).
A new task is one package and one :func:`register` line.
"""

from . import pick, valve
from ._fit import FitJob, FittedModel, fit_leaf_skill, leaf_jobs, succeeded
from ._registry import Task, actions, get, register, tasks

__all__ = [
    "FitJob",
    "FittedModel",
    "Task",
    "actions",
    "fit_leaf_skill",
    "get",
    "leaf_jobs",
    "pick",
    "register",
    "succeeded",
    "tasks",
    "valve",
]

register(valve.TASK)
register(pick.TASK)
