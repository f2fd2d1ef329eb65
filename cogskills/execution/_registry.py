"""Which skill runs which action: the executor's view of the task registry (``cogskills.tasks``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..validation import ValidationError
from ._config import ExecutorConfig
from ._skill import Skill

__all__ = ["SkillFactory", "register_skill", "registered_actions", "skill_for"]

#: builds a skill for one run from the executor's settings
SkillFactory = Callable[[ExecutorConfig], Skill]


class _Factory:
    """A ``factory(config)`` of :func:`register_skill` as a task's skill (its settings unused)."""

    def __init__(self, factory: SkillFactory) -> None:
        self.factory = factory

    def __call__(self, config: ExecutorConfig, task_config: Any) -> Skill:
        return self.factory(config)


class _NoSettings:
    """The settings of a task registered through :func:`register_skill`: none."""


def register_skill(action: str, factory: SkillFactory, *, replace: bool = False) -> None:
    """Run ``factory(config)``'s skill for ``action`` (a label of ``cogskills.labels.ACTIONS``).

    A thin form of ``cogskills.tasks.register``: the skill becomes a task of its own
    (named ``"skill:<action>"``, with no settings, state or training recipe).

    Parameters
    ----------
    action : str
    factory : callable
        ``factory(config: ExecutorConfig) -> Skill``; a class implementing
        :class:`~cogskills.execution.Skill` will do.
    replace : bool, default False
        Replace a skill already registered for ``action``.
    """
    from .. import tasks

    if not callable(factory):
        raise ValidationError(f"factory must be callable (config -> Skill), got {type(factory).__name__}")
    try:
        old: Any = tasks.get(action)
    except ValidationError:
        old = None
    if old is not None and isinstance(old.skill, _Factory) and old.skill.factory is factory:
        return
    if old is not None and not replace:
        raise ValidationError(f"a skill is already registered for action {action!r}; pass replace=True")
    tasks.register(
        tasks.Task(name=f"skill:{action}", actions=(action,), skill=_Factory(factory), config=_NoSettings),
        replace=True,
    )


def registered_actions() -> tuple[str, ...]:
    """The actions a skill is registered for."""
    from .. import tasks

    return tasks.actions()


def skill_for(action: str, config: ExecutorConfig) -> Skill:
    """A new skill for ``action`` (its task's, ``cogskills.tasks.get``); raises ValidationError
    naming the registered actions."""
    from .. import tasks

    try:
        task = tasks.get(action)
    except ValidationError:
        raise ValidationError(
            f"no skill is registered for action {action!r} (registered: {', '.join(registered_actions())}); "
            f"register one with cogskills.tasks.register (or cogskills.execution.register_skill)"
        ) from None
    skill = task.build(config)
    if not isinstance(skill, Skill):
        raise ValidationError(
            f"the skill factory for {action!r} returned a {type(skill).__name__}, which does "
            f"not implement cogskills.execution.Skill (memory_kind, enter, command, task_state)"
        )
    return skill
