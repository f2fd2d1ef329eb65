"""What every registered scenario offers (the valve world here, the pick world beside it)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from cogskills.execution.robot import Observation

__all__ = ["Scenario"]


class Scenario:
    """Base of the scenario objects returned by :func:`scenarios.load`.

    Subclasses set ``name``, ``robot`` (an :class:`~scenarios.iauv.IAUV`),
    ``time_limit`` and implement :meth:`succeeded` and :meth:`status`.
    """

    name: str = ""
    time_limit: float = float("inf")
    robot: Any

    def reset(self, seed: int | None = None) -> Observation:
        """Restore the initial state of the world and the robot."""
        raise NotImplementedError

    def advance(self, duration: float) -> Observation:
        """Let the world run ``duration`` seconds under the robot's current commands."""
        return self.robot.advance(duration)

    def sense(self) -> Observation:
        """One observation of the robot."""
        return self.robot.sense()

    def succeeded(self) -> bool:
        """Whether the task is accomplished (within the rules of the world)."""
        raise NotImplementedError

    def status(self) -> dict[str, Any]:
        """JSON-able progress of the task."""
        raise NotImplementedError

    def snapshot(self, path: str | os.PathLike[str], **camera: Any) -> Path:
        """Write a PNG of the scene (TinyRenderer, headless)."""
        from ._bullet import snapshot

        return snapshot(self.robot.pb, path, **camera)

    def close(self) -> None:
        """Release the simulation."""
        self.robot.close()

    def __enter__(self) -> "Scenario":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
