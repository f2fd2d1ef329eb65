"""Label vocabularies: actions, objects, grasps and phases.

The papers' sets are the defaults: actions, objects, grasps and phases from
Santos, Sales, Sanz and Dias, "Cognitive Skills Models: Towards Increasing
Autonomy in Underwater Intervention Missions" (IROS 2013 workshop on
cognitive robotics systems, 2013, §III); the valve task and the current
regimes from Carrera et al. (CCIA 2013; OCEANS 2015 - Genova), see
docs/references.md.  A vocabulary is extensible at run time with
:meth:`Vocabulary.add`, so a new task does not need a code change.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from enum import StrEnum

from .validation import ValidationError

__all__ = [
    "LABEL_PATTERN",
    "Vocabulary",
    "ACTIONS",
    "OBJECTS",
    "GRASPS",
    "PHASES",
    "Phase",
    "REGIMES",
    "vocabulary",
]


#: what a label added at run time may look like
LABEL_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")


class Vocabulary:
    """An ordered, extensible set of label values for one field.

    Parameters
    ----------
    field : str
        The field the labels belong to (``"action"``, ``"object"``...), used
        in error messages.
    values : tuple of str
        The initial values, in their canonical order (repeats are dropped).

    Examples
    --------
    >>> from cogskills.labels import Vocabulary
    >>> tools = Vocabulary("tool", ("gripper", "hook"))
    >>> tools.add("suction-cup")
    >>> tools.values, tools.index("hook")
    (('gripper', 'hook', 'suction-cup'), 1)
    >>> tools.check("drill")
    Traceback (most recent call last):
        ...
    cogskills.validation.ValidationError: unknown tool 'drill'; expected one of gripper, hook, suction-cup (register a new one with cogskills.labels.vocabulary('tool').add(...))
    """

    def __init__(self, field: str, values: tuple[str, ...]) -> None:
        self.field = field
        self._values: list[str] = list(dict.fromkeys(values))

    @property
    def values(self) -> tuple[str, ...]:
        """The known values in canonical order."""
        return tuple(self._values)

    def __contains__(self, value: object) -> bool:
        return value in self._values

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def index(self, value: str) -> int:
        """Position of ``value`` in canonical order; raises on unknown values."""
        self.check(value)
        return self._values.index(value)

    def add(self, value: str) -> None:
        """Register a new value (no-op when it is already known).

        A label names files, SQL keys and report headings, so it must match
        :data:`LABEL_PATTERN`: a letter, then letters, digits, ``-`` or ``_``
        (at most 64 characters; no spaces, slashes, dots or markup).
        """
        if not isinstance(value, str) or not LABEL_PATTERN.fullmatch(value):
            raise ValidationError(
                f"a new {self.field} label must be a non-empty name, a letter followed by letters, "
                f"digits, '-' or '_' (at most 64 characters), got {value!r}"
            )
        if value not in self._values:
            self._values.append(value)

    def check(self, value: object) -> str:
        """Return ``value`` if it is known, else raise a helpful error."""
        if value not in self._values:
            raise ValidationError(
                f"unknown {self.field} {value!r}; expected one of "
                f"{', '.join(self._values)} (register a new one with "
                f"cogskills.labels.vocabulary({self.field!r}).add(...))"
            )
        return value

    def __repr__(self) -> str:
        return f"Vocabulary({self.field!r}, {self.values!r})"


ACTIONS = Vocabulary("action", ("pick-up", "push", "valve-turn"))
OBJECTS = Vocabulary("object", ("box", "stone", "vessel", "valve"))
GRASPS = Vocabulary("grasp", ("top", "lateral", "front"))


class Phase(StrEnum):
    """The phases of the chain T(a, o, g) = approach -> reach -> manipulation (Santos et al., eq. 11).

    The members are strings (``Phase.REACH == "reach"``), in chain order; the one
    declaration every module's phase names come from.

    Examples
    --------
    >>> [str(p) for p in Phase]
    ['approach', 'reach', 'manipulation']
    >>> Phase("reach") is Phase.REACH
    True
    """

    APPROACH = "approach"
    REACH = "reach"
    MANIPULATION = "manipulation"


PHASES = Vocabulary("phase", tuple(p.value for p in Phase))
REGIMES = Vocabulary("regime", ("none", "moderate", "high"))

_BY_FIELD = {v.field: v for v in (ACTIONS, OBJECTS, GRASPS, PHASES, REGIMES)}


def vocabulary(field: str) -> Vocabulary:
    """The vocabulary of ``field`` (action, object, grasp, phase or regime)."""
    try:
        return _BY_FIELD[field]
    except KeyError:
        raise ValidationError(f"unknown label field {field!r}; expected one of {', '.join(_BY_FIELD)}") from None
