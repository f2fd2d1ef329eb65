"""Parametric DMP (placeholder until the skills work lands)."""
from __future__ import annotations


class ParametricDMP:  # pragma: no cover - replaced by the implementation
    def __init__(self, **kwargs: object) -> None:
        raise NotImplementedError
