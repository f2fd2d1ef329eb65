"""A robot proxy that lets through the Robot protocol alone (the information-flow tests)."""

from __future__ import annotations

#: the Robot protocol and its documented optional capabilities
PROTOCOL = frozenset(
    {
        "reset",
        "sense",
        "command_vehicle",
        "command_arm",
        "command_end_effector",
        "command_gripper",
        "advance",
        "time",
        "close",
        "redetect",
        "robot_description",
    }
)


class ProtocolOnly:
    """A robot that exposes only :data:`PROTOCOL` of the robot it wraps; records what was used."""

    def __init__(self, inner: object) -> None:
        object.__setattr__(self, "_inner", inner)
        object.__setattr__(self, "used", set())
        object.__setattr__(self, "refused", [])

    def __getattribute__(self, name: str):
        if name.startswith("__") or name in ("_inner", "used", "refused"):
            return object.__getattribute__(self, name)
        if name not in PROTOCOL:
            object.__getattribute__(self, "refused").append(name)
            raise AttributeError(f"{name!r} is not part of the Robot protocol")
        object.__getattribute__(self, "used").add(name)
        return getattr(object.__getattribute__(self, "_inner"), name)

    def __setattr__(self, name: str, value: object) -> None:
        object.__getattribute__(self, "refused").append(f"set {name}")
        raise AttributeError(f"setting {name!r} on the robot is not part of the Robot protocol")
