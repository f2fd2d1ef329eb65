"""PyBullet worlds for the I-AUV: a registry of tasks with explicit seeds.

``scenarios.load(name, seed=..., **options)`` builds a registered scenario;
``scenarios.names()`` lists them.  Scenario modules register themselves with
:func:`register` when imported; :func:`load` imports the known modules first.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from typing import Any, TypeVar

from cogskills.validation import ValidationError

__all__ = ["load", "names", "register"]


def _import_pybullet_quietly() -> None:
    """Import PyBullet once with its C-level banner ("pybullet build time: ...") kept off stderr.

    The banner is printed by the extension module itself, below Python's
    streams, so only a file-descriptor redirect hides it; every later
    ``import pybullet`` then finds the module loaded.  Commands keep their
    promise of one line on stderr.
    """
    saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


_import_pybullet_quietly()

_REGISTRY: dict[str, Callable[..., Any]] = {}
#: modules that register scenarios (imported lazily by ``load`` and ``names``)
_SCENARIO_MODULES: tuple[str, ...] = ("scenarios.valve", "scenarios.pick", "scenarios.pick_scene")

F = TypeVar("F", bound=Callable[..., Any])


def register(name: str) -> Callable[[F], F]:
    """Decorator: register a factory ``f(seed: int, **options)`` under ``name``."""

    def deco(factory: F) -> F:
        if name in _REGISTRY and _REGISTRY[name] is not factory:
            raise ValueError(f"scenario {name!r} is already registered")
        _REGISTRY[name] = factory
        return factory

    return deco


def _import_all() -> None:
    for mod in _SCENARIO_MODULES:
        importlib.import_module(mod)


def names() -> tuple[str, ...]:
    """Names of every registered scenario, sorted."""
    _import_all()
    return tuple(sorted(_REGISTRY))


def load(name: str, *, seed: int, **options: Any) -> Any:
    """Build scenario ``name`` with an explicit ``seed`` (no global random state)."""
    _import_all()
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise ValidationError(
            f"unknown scenario {name!r}; expected one of {', '.join(sorted(_REGISTRY)) or '(none)'}"
        ) from None
    return factory(seed=seed, **options)
