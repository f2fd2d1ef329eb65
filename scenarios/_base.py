"""The contract every registered scenario keeps (the valve world and the pick world)."""

from __future__ import annotations

import abc
import os
from pathlib import Path
from typing import Any, TypeVar

from cogskills.execution.robot import Observation

__all__ = ["Scenario"]

_S = TypeVar("_S", bound="Scenario")


class Scenario(abc.ABC):
    """A task world built by :func:`scenarios.load`, with an explicit seed.

    In the manner of dm_control's composer tasks, a scenario owns its
    simulation, exposes the robot (an :class:`~scenarios.iauv.IAUV`, which
    implements :class:`cogskills.execution.Robot`) and judges the attempt.
    Subclasses set :attr:`name`, :attr:`robot` and :attr:`time_limit` and
    implement :meth:`reset`, :meth:`succeeded`, :meth:`status` and
    :meth:`close`.  A scenario is a context manager that closes itself.
    """

    name: str = ""
    #: seconds an attempt may last before the world calls it failed
    time_limit: float = float("inf")
    robot: Any

    @abc.abstractmethod
    def reset(self, seed: int | None = None) -> Observation:
        """Restore the initial state of the world and the robot; the first observation."""

    @abc.abstractmethod
    def succeeded(self) -> bool:
        """Whether the task is accomplished (within the rules of the world)."""

    @abc.abstractmethod
    def status(self) -> dict[str, Any]:
        """JSON-able progress of the task (``"success"`` among the keys)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the simulation (idempotent)."""

    def advance(self, duration: float) -> Observation:
        """Let the world run ``duration`` seconds under the robot's current commands."""
        return self.robot.advance(duration)  # type: ignore[no-any-return]

    def sense(self) -> Observation:
        """One observation of the robot."""
        return self.robot.sense()  # type: ignore[no-any-return]

    def snapshot(self, path: str | os.PathLike[str], **camera: Any) -> Path:
        """Write a PNG of the scene (TinyRenderer, headless)."""
        from ._bullet import snapshot

        return snapshot(self.robot.pb, path, **camera)

    def __enter__(self: _S) -> _S:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
