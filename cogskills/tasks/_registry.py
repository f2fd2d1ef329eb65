"""The task registry: which task runs which action, and what a task is made of."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..execution._registry import _unregister as _unregister_skill
from ..execution._registry import register_skill
from ..validation import ValidationError

if TYPE_CHECKING:
    from ..data import Demonstration
    from ..execution._config import ExecutorConfig
    from ..execution._skill import Skill
    from ._fit import FitJob

__all__ = ["Task", "actions", "get", "register", "tasks"]


@dataclass(frozen=True)
class Task:
    """One task: its runtime, its settings, its state, its training recipe and its fit record.

    Attributes
    ----------
    name : str
        The task's name, also the key of its settings in ``ExecutorConfig.tasks``.
    actions : tuple of str
        The actions (labels of ``cogskills.labels.ACTIONS``) the task runs.
    skill : callable
        ``skill(config: ExecutorConfig, task_config) -> Skill``: the runtime of one run,
        ``task_config`` an instance of :attr:`config`.
    config : type
        Frozen dataclass of the task's own settings (every field has a default).
    state : type or None
        The task's state vector as a named structure (None: the task has none).
    fit : callable or None
        ``fit(demos, ids, *, random_state, n_gaussians, skipped) -> list of (name, job)``:
        the task's training recipe as named jobs, each returning the models to store.
    metrics : type or None
        The typed fit record of the task's models (``from_json`` / ``to_json``).
    """

    name: str
    actions: tuple[str, ...]
    skill: Callable[[ExecutorConfig, Any], Skill]
    config: type
    state: type | None = None
    fit: Callable[..., list[FitJob]] | None = None
    metrics: type | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValidationError(f"Task.name must be a non-empty string, got {self.name!r}")
        if isinstance(self.actions, str) or not self.actions or not all(isinstance(a, str) for a in self.actions):
            raise ValidationError(f"Task.actions must be a non-empty tuple of action labels, got {self.actions!r}")
        if not callable(self.skill):
            raise ValidationError("Task.skill must be callable: skill(config, task_config) -> Skill")
        if not isinstance(self.config, type):
            raise ValidationError(f"Task.config must be the task's settings class, got {self.config!r}")

    def task_config(self, config: ExecutorConfig) -> Any:
        """The task's settings in ``config.tasks`` (keyed by :attr:`name`), or the defaults."""
        return config.task_settings(self.name, self.config)

    def build(self, config: ExecutorConfig) -> Skill:
        """A new skill for one run with ``config`` and the task's settings in it."""
        return self.skill(config, self.task_config(config))

    def fit_jobs(self, demos: Sequence[Demonstration], ids: Sequence[int], **options: Any) -> list[FitJob]:
        """The task's named training jobs (none without a recipe)."""
        return [] if self.fit is None else self.fit(demos, ids, **options)


_TASKS: dict[str, Task] = {}


def register(task: Task, *, replace: bool = False) -> None:
    """Run ``task`` for each of its actions.

    Parameters
    ----------
    task : Task
    replace : bool, default False
        Replace a task already registered for one of the actions.
    """
    if not isinstance(task, Task):
        raise ValidationError(f"register takes a cogskills.tasks.Task, got {type(task).__name__}")
    for action in task.actions:
        old = _TASKS.get(action)
        if old is not None and old is not task and not replace:
            raise ValidationError(
                f"a task ({old.name!r}) is already registered for action {action!r}; pass replace=True"
            )
    for action in task.actions:
        _TASKS[action] = task
        register_skill(action, task.build, replace=True)


def get(action: str) -> Task:
    """The task registered for ``action``; raises ValidationError naming the registered actions."""
    try:
        return _TASKS[action]
    except KeyError:
        raise ValidationError(
            f"no task is registered for action {action!r} (registered: {', '.join(actions())}); "
            f"register one with cogskills.tasks.register"
        ) from None


def actions() -> tuple[str, ...]:
    """The actions a task is registered for."""
    return tuple(sorted(_TASKS))


def tasks() -> tuple[Task, ...]:
    """The registered tasks, each once, in the order of their first action."""
    seen: dict[str, Task] = {}
    for action in actions():
        t = _TASKS[action]
        seen.setdefault(t.name, t)
    return tuple(seen.values())


def _unregister(action: str) -> Task | None:
    """Drop the task of ``action`` and its skill (None when there was none); for a registry restored by a caller."""
    _unregister_skill(action)
    return _TASKS.pop(action, None)
