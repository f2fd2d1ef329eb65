"""Which skill runs which action: the executor's table of skill factories.

The table is filled from above: :func:`cogskills.tasks.register` enters each
task's skill for its actions (importing :mod:`cogskills.tasks` registers the
built-in valve and pick tasks), and :func:`register_skill` enters a bare
factory.  The executor never imports a task; it is handed its skill
(``Executor(..., skill=...)``) or finds the factory here by action.
"""

from __future__ import annotations

from collections.abc import Callable

from ..validation import ValidationError
from ._config import ExecutorConfig
from ._skill import Skill, check_skill

__all__ = ["SkillFactory", "register_skill", "registered_actions", "skill_for"]

#: builds a skill for one run from the executor's settings
SkillFactory = Callable[[ExecutorConfig], Skill]

_SKILLS: dict[str, SkillFactory] = {}


def register_skill(action: str, factory: SkillFactory, *, replace: bool = False) -> None:
    """Run ``factory(config)``'s skill for ``action`` (a label of ``cogskills.labels.ACTIONS``).

    Parameters
    ----------
    action : str
    factory : callable
        ``factory(config: ExecutorConfig) -> Skill``; a class implementing
        :class:`~cogskills.execution.Skill` will do.  A task registered with
        ``cogskills.tasks.register`` enters its ``Task.build`` here.
    replace : bool, default False
        Replace a skill already registered for ``action``.
    """
    if not callable(factory):
        raise ValidationError(f"factory must be callable (config -> Skill), got {type(factory).__name__}")
    old = _SKILLS.get(action)
    if old is not None and not replace and old != factory:
        raise ValidationError(f"a skill is already registered for action {action!r}; pass replace=True")
    _SKILLS[action] = factory


def registered_actions() -> tuple[str, ...]:
    """The actions a skill is registered for, sorted."""
    return tuple(sorted(_SKILLS))


def skill_for(action: str, config: ExecutorConfig) -> Skill:
    """A new skill for ``action``; raises ValidationError naming the registered actions."""
    try:
        factory = _SKILLS[action]
    except KeyError:
        raise ValidationError(
            f"no skill is registered for action {action!r} (registered: {', '.join(registered_actions()) or 'none'}); "
            f"import cogskills.tasks (the built-in tasks), register one with cogskills.tasks.register, "
            f"or hand the executor its skill (Executor(..., skill=cogskills.tasks.get(action).build(config)))"
        ) from None
    return check_skill(factory(config), f"the skill factory for {action!r} returned a skill that")


def _unregister(action: str) -> SkillFactory | None:
    """Drop the factory of ``action`` (None when there was none); for a table restored by a caller."""
    return _SKILLS.pop(action, None)
