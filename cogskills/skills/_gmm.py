"""GMM encoding and GMR synthesis (placeholder until the skills work lands)."""
from __future__ import annotations


class GMMSkill:  # pragma: no cover - replaced by the implementation
    def __init__(self, **kwargs: object) -> None:
        raise NotImplementedError


def gmr_predict(*args: object, **kwargs: object) -> None:  # pragma: no cover
    raise NotImplementedError
