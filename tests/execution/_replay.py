"""Recording and replaying what passes between the executor and its robot.

:class:`Recorder` sits between the executor and a robot (a campaign's robot view)
and writes down every answer the robot gives (observations, times, its
description) and every command it is sent, each with the tick it was sent on
(the number of observations delivered before it).  :class:`Replay` is a robot
that gives the recorded answers back in the recorded order, and nothing else:
a fresh executor run on it sees exactly the stream the first one saw.  Both
implement the :class:`~cogskills.execution.Robot` protocol and the capabilities
of the robot recorded (:class:`~cogskills.execution.Redetecting`,
:class:`~cogskills.execution.Described`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from cogskills.execution import Described, Observation, Redetecting

#: commands of the Robot protocol and its capabilities
COMMANDS = ("command_vehicle", "command_arm", "command_end_effector", "command_gripper", "redetect")


@dataclass
class Tape:
    """What one run passed: the robot's answers in order and the commands, with their ticks."""

    answers: list[tuple[str, Any]] = field(default_factory=list)
    commands: list[tuple[int, str, Any]] = field(default_factory=list)
    redetects: bool = False
    description: Any = None

    @property
    def observations(self) -> list[Observation]:
        return [v for k, v in self.answers if k in ("reset", "sense", "advance")]


class _Base:
    """The protocol's members; a subclass says where answers come from."""

    def __init__(self, tape: Tape) -> None:
        self.tape = tape
        self.ticks = 0

    def _answer(self, kind: str, value: Any) -> Any:
        raise NotImplementedError

    def _send(self, name: str, value: Any) -> None:
        v = None if value is None else (bool(value) if isinstance(value, bool) else np.array(value, float))
        self.tape.commands.append((self.ticks, name, v))

    def _obs(self, kind: str, obs: Observation | None) -> Observation:
        got = self._answer(kind, obs)
        self.ticks += 1
        return got  # type: ignore[no-any-return]

    # the Robot protocol
    def reset(self, seed: int | None = None) -> Observation:
        return self._obs("reset", None if self._inner is None else self._inner.reset(seed))

    def sense(self) -> Observation:
        return self._obs("sense", None if self._inner is None else self._inner.sense())

    def advance(self, duration: float) -> Observation:
        self._send("advance", duration)
        return self._obs("advance", None if self._inner is None else self._inner.advance(duration))

    @property
    def time(self) -> float:
        return float(self._answer("time", None if self._inner is None else self._inner.time))

    def command_vehicle(self, velocity: Any) -> None:
        self._send("command_vehicle", velocity)
        if self._inner is not None:
            self._inner.command_vehicle(velocity)

    def command_arm(self, velocity: Any) -> None:
        self._send("command_arm", velocity)
        if self._inner is not None:
            self._inner.command_arm(velocity)

    def command_end_effector(self, velocity: Any) -> None:
        self._send("command_end_effector", velocity)
        if self._inner is not None:
            self._inner.command_end_effector(velocity)

    def command_gripper(self, closed: bool) -> None:
        self._send("command_gripper", bool(closed))
        if self._inner is not None:
            self._inner.command_gripper(closed)

    def close(self) -> None:
        if self._inner is not None:
            self._inner.close()

    _inner: Any = None


class _RecorderBase(_Base):
    def __init__(self, inner: Any) -> None:
        super().__init__(Tape(redetects=isinstance(inner, Redetecting)))
        self._inner = inner
        if isinstance(inner, Described):
            self.tape.description = inner.robot_description

    def _answer(self, kind: str, value: Any) -> Any:
        self.tape.answers.append((kind, value))
        return value


class _ReplayBase(_Base):
    def __init__(self, tape: Tape) -> None:
        super().__init__(Tape(redetects=tape.redetects, description=tape.description))
        self._given = list(tape.answers)
        self._next = 0

    def _answer(self, kind: str, value: Any) -> Any:
        if self._next >= len(self._given):
            raise AssertionError(f"the replayed executor asked for more ({kind}) than the recorded one")
        want, got = self._given[self._next]
        if want != kind:
            raise AssertionError(
                f"answer {self._next}: the replayed executor asked for {kind}, the recorded one {want}"
            )
        self._next += 1
        return got

    @property
    def exhausted(self) -> bool:
        return self._next == len(self._given)


def _redetect(self: _Base) -> None:
    self._send("redetect", None)
    if self._inner is not None:
        self._inner.redetect()


def _description(self: _Base) -> Any:
    return self.tape.description


def _capable(base: type, redetects: bool, described: bool) -> type:
    members: dict[str, Any] = {}
    if redetects:
        members["redetect"] = _redetect
    if described:
        members["robot_description"] = property(_description)
    return type(base.__name__.strip("_").replace("Base", ""), (base,), members)


def Recorder(inner: Any) -> Any:
    """A recorder of ``inner`` with ``inner``'s capabilities."""
    cls = _capable(_RecorderBase, isinstance(inner, Redetecting), isinstance(inner, Described))
    return cls(inner)


def Replay(tape: Tape) -> Any:
    """A robot that answers with ``tape``'s answers, with the recorded robot's capabilities."""
    cls = _capable(_ReplayBase, tape.redetects, tape.description is not None)
    return cls(tape)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if a is None or b is None:
            return False
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if hasattr(a, "__dataclass_fields__") and type(a) is type(b):
        return all(_same(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
    return bool(a == b)


def first_difference(a: Tape, b: Tape, what: str = "commands") -> str | None:
    """Where two tapes' commands (or observations) first differ, None when identical tick for tick."""
    xs, ys = (a.commands, b.commands) if what == "commands" else (a.observations, b.observations)
    for k, (x, y) in enumerate(zip(xs, ys)):
        if not _same(x, y):
            return f"{what} {k} differ: {x!r} != {y!r}"
    if len(xs) != len(ys):
        return f"{len(xs)} {what} against {len(ys)}"
    return None


def first_differing_tick(a: Tape, b: Tape) -> int | None:
    """The tick of the first command in which two tapes differ (or of the first command one of them
    lacks), None when their commands are identical tick for tick."""
    for (ta, *x), (tb, *y) in zip(a.commands, b.commands):
        if not _same((ta, *x), (tb, *y)):
            return min(ta, tb)
    if len(a.commands) != len(b.commands):
        shorter = a if len(a.commands) < len(b.commands) else b
        longer = b if shorter is a else a
        return int(longer.commands[len(shorter.commands)][0])
    return None
