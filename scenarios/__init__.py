"""PyBullet worlds for the I-AUV: a registry of tasks with explicit seeds.

``scenarios.load(name, seed=..., engine="pybullet", **options)`` builds a registered
scenario; ``scenarios.names()`` lists them and ``scenarios.engines(name)`` the physics
engines a scenario runs on (``"pybullet"``, and ``"mujoco"`` for the valve, pick and push worlds and the open scenes).  Scenario modules register themselves with
:func:`register` when imported; :func:`load` imports the known modules first.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from typing import Any, TypeVar

from cogskills.validation import ValidationError

__all__ = ["ENGINES", "engines", "load", "names", "register"]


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

#: the physics engines a scenario may be built on (the first is the default)
ENGINES: tuple[str, ...] = ("pybullet", "mujoco")
_REGISTRY: dict[tuple[str, str], Callable[..., Any]] = {}
#: modules that register scenarios (imported lazily by ``load`` and ``names``)
_SCENARIO_MODULES: tuple[str, ...] = (
    "scenarios.valve",
    "scenarios.pick",
    "scenarios.pick_scene",
    "scenarios.mujoco_valve",
    "scenarios.mujoco_pick",
    "scenarios.mujoco_scene",
)

F = TypeVar("F", bound=Callable[..., Any])


def register(name: str, *, engine: str = "pybullet") -> Callable[[F], F]:
    """Decorator: register a factory ``f(seed: int, **options)`` under ``name`` for ``engine``."""
    if engine not in ENGINES:
        raise ValidationError(f"engine: unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")

    def deco(factory: F) -> F:
        key = (name, engine)
        if key in _REGISTRY and _REGISTRY[key] is not factory:
            raise ValueError(f"scenario {name!r} is already registered for engine {engine!r}")
        _REGISTRY[key] = factory
        return factory

    return deco


def _import_all() -> None:
    for mod in _SCENARIO_MODULES:
        importlib.import_module(mod)


def names() -> tuple[str, ...]:
    """Names of every registered scenario (on any engine), sorted."""
    _import_all()
    return tuple(sorted({name for name, _ in _REGISTRY}))


def engines(name: str) -> tuple[str, ...]:
    """The engines scenario ``name`` is registered for, in :data:`ENGINES` order."""
    _import_all()
    return tuple(e for e in ENGINES if (name, e) in _REGISTRY)


def load(name: str, *, seed: int, engine: str = "pybullet", **options: Any) -> Any:
    """Build scenario ``name`` with an explicit ``seed`` (no global random state) on ``engine``.

    ``engine="mujoco"`` needs the optional ``mujoco`` package (``pip install 'cogskills[mujoco]'``).
    """
    _import_all()
    if engine not in ENGINES:
        raise ValidationError(f"engine: unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    available = engines(name)
    if not available:
        raise ValidationError(f"unknown scenario {name!r}; expected one of {', '.join(names()) or '(none)'}")
    if engine not in available:
        raise ValidationError(
            f"engine: scenario {name!r} has no {engine!r} world; expected one of {', '.join(available)}"
        )
    return _REGISTRY[(name, engine)](seed=seed, **options)
