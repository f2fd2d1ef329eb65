"""What the :class:`~cogskills.memory.SkillMemory` facade answers: its result types and its lookup error."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..data import Context
from ..validation import ValidationError

__all__ = ["QueryResult", "RegimeGroup", "RegimeResult", "RegisterResult", "SkillEntry", "SkillNotFound"]


class SkillNotFound(ValidationError, LookupError):
    """No skill at the requested leaf nor at any leaf sharing 3 of its 4 states.

    Attributes
    ----------
    context : Context
        The key asked for.
    nearest : tuple of Context
        The stored keys sharing most states with it, best first.
    """

    def __init__(self, message: str, context: Context, nearest: tuple[Context, ...]) -> None:
        super().__init__(message)
        self.context = context
        self.nearest = nearest


@dataclass(frozen=True)
class RegisterResult:
    """What :meth:`SkillMemory.register <cogskills.memory.SkillMemory.register>` did.

    Attributes
    ----------
    ids : tuple of int
        The stored id of each given demonstration, in order.
    new : tuple of int
        Ids stored by this call.
    duplicates : tuple of int
        Positions (in the given batch) of demonstrations already stored
        (or repeated within the batch), so stored once.
    """

    ids: tuple[int, ...]
    new: tuple[int, ...]
    duplicates: tuple[int, ...]

    def __str__(self) -> str:
        return f"{len(self.new)} new, {len(self.duplicates)} already stored"


@dataclass(frozen=True)
class QueryResult:
    """A skill found by :meth:`SkillMemory.query <cogskills.memory.SkillMemory.query>` (the executor's
    :class:`~cogskills.execution.MemoryProbe` answers with it too).

    Attributes
    ----------
    model : object
        The rebuilt model.
    key : Context
        The leaf it was stored at.
    requested : Context
        The leaf asked for.
    kind : str
        Its model kind.
    skill_id : int
        Its SQL id.
    fallback : bool
        True when ``key`` is not the leaf asked for.
    differs : tuple of str
        The fields (``"action"``, ``"object"``, ``"grasp"``, ``"phase"``) in
        which ``key`` differs from the request; empty for an exact hit.
    metrics : dict or None
        Fit metrics stored with the skill.
    fitted_from : tuple of int
        Ids of the demonstrations it was fitted from.
    """

    model: Any
    key: Context
    requested: Context
    kind: str
    skill_id: int
    fallback: bool
    differs: tuple[str, ...]
    metrics: dict[str, Any] | None = None
    fitted_from: tuple[int, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The result without the model, as JSON-able data."""
        return {
            "skill_id": self.skill_id,
            "kind": self.kind,
            "key": list(self.key),
            "requested": list(self.requested),
            "fallback": self.fallback,
            "differs": list(self.differs),
            "metrics": self.metrics,
            "fitted_from": list(self.fitted_from),
        }


@dataclass(frozen=True)
class RegimeGroup:
    """One regime group of a parametric skill: its regime vector ``(P,)`` and demos."""

    regime: NDArray[np.float64]
    demo_ids: tuple[int, ...] = ()


@dataclass(frozen=True)
class RegimeResult:
    """A parametric skill and its groups weighted for one regime vector.

    Attributes
    ----------
    result : QueryResult
        The leaf lookup (with fallback information).
    groups : tuple of RegimeGroup
        The groups, in the model's order.
    influences : ndarray, shape (J,)
        ``model.influences(q)``: one weight per group, summing to 1.
    """

    result: QueryResult
    groups: tuple[RegimeGroup, ...]
    influences: NDArray[np.float64]

    @property
    def model(self) -> Any:
        """The parametric model."""
        return self.result.model


@dataclass(frozen=True)
class SkillEntry:
    """One index entry: a leaf key, a kind and the id of its newest skill."""

    key: Context
    kind: str
    skill_id: int
