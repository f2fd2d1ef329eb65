"""The robot's switches and servo numbers are its own: none is a number of the teacher's.

The scripted teachers of the demonstrations (``scenarios.expert``, ``scenarios.expert_pick``,
``scenarios._pilot``) may use the truth and their own thresholds; the robot fits its switches
from the demonstrations or designs its numbers from its own limits.  The one value they share
is the mission's (:data:`SHARED_MISSION`), named once and read by both.

Every numeric constant a teacher module defines is classified here by its unit and by the
robot constants of the same role; a new teacher constant fails the test until it is.  The
checks: no robot constant equals a teacher constant of its role (inside a teacher's range
counts), none of the robot's task constants in a physical unit (m, m/s, rad, rad/s, N)
equals any teacher constant of that unit, and the shared mission values are one object.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import math
import numbers
from pathlib import Path
from typing import Any

import pytest

import cogskills.tasks.pick.skill as pick_skill
import cogskills.tasks.valve.skill as valve_skill
import scenarios._pilot as pilot
from cogskills.execution import ExecutorConfig
from cogskills.tasks.pick import PickConfig
from cogskills.tasks.valve import TURN_ANGLE, ValveConfig

#: robot value -> the teacher's value it shares, named once (the mission's parameters)
SHARED_MISSION = {"ValveConfig.turn_angle": ("scenarios.expert", "TURN_ANGLE")}

#: every numeric constant of the teacher modules: (unit, robot constants of the same role)
TEACHER: dict[str, tuple[str, tuple[str, ...]]] = {
    # the valve pilot
    "scenarios.expert.PHASE_THRESHOLDS": ("m", ("ValveConfig.reach_distance",)),  # labels; the reach's start
    "scenarios.expert.ANGLED_YAW": ("rad", ()),  # the pilot's strategy; the robot's p-DMP learns it
    "scenarios.expert.ANGLED_FORCE": ("N", ()),
    "scenarios.expert.STANDOFF": ("m", ()),
    "scenarios.expert._CONTACT_FORCE": ("N", ("ValveConfig.contact_force",)),
    "scenarios.expert._REACH_SPEED": ("m/s", ()),  # the robot's reach is its DMP's
    "scenarios.expert._ROLL_RATE": ("rad/s", ("ValveConfig.turn_rate",)),
    "scenarios.expert._CENTRING_GAIN": ("1/s", ("valve.TURN_HOLD_GAIN",)),
    "scenarios.expert._CENTRING_SPEED": ("m/s", ("valve.TURN_HOLD_SPEED",)),
    "scenarios.expert._CENTRED": ("m", ()),
    "scenarios.expert._ALIGNED": ("rad", ()),
    "scenarios.expert._ROLL_GAIN": ("1/s", ("valve.TURN_RATE_GAIN",)),
    "scenarios.expert._ROLL_SPEED": ("rad/s", ("ValveConfig.turn_rate",)),
    "scenarios.expert._MISS_DEPTH": ("m", ("valve.MISS_DEPTH",)),
    "scenarios.expert._RETRACT_SPEED": ("m/s", ("valve.RECOVERY_SPEED",)),
    "scenarios.expert._RETRACT_BACKOFF": ("m", ("valve.RECOVERY_BACKOFF",)),
    "scenarios.expert._TURN_PUSH": ("m/s", ("valve.TURN_PUSH",)),
    "scenarios.expert._TURN_HOLD_SPEED": ("m/s", ("valve.TURN_HOLD_SPEED",)),
    "scenarios.expert._SLIP": ("rad", ("ValveConfig.slip_margin", "valve.SLIP_MARGIN")),
    "scenarios.expert._OVERTURN": ("rad", ()),
    "scenarios.expert._RETREAT_TIME": ("s", ()),
    # the pick pilot
    "scenarios.expert_pick.REACH_DISTANCE": ("m", ("ValveConfig.reach_distance",)),  # labels
    "scenarios.expert_pick.MANIPULATION_DISTANCE": ("m", ()),
    "scenarios.expert_pick.TICK": ("s", ()),  # the pilot's tick
    "scenarios.expert_pick._MIN_REACH": ("m", ()),  # the arm's geometry, as the pilot sees it
    "scenarios.expert_pick.PUSH_ROLL": ("rad", ()),
    "scenarios.expert_pick.PUSH_BEHIND": ("m", ()),
    "scenarios.expert_pick.PUSH_ADVANCE": ("m", ()),  # the robot reads the demonstrated advance
    "scenarios.expert_pick.PUSH_ADVANCE_SPREAD": ("m", ()),
    "scenarios.expert_pick.PUSH_SPEED": ("m/s", ()),
    "scenarios.expert_pick.PUSH_RAMP": ("s", ()),
    "scenarios.expert_pick.PUSH_SLOW": ("m", ()),
    "scenarios.expert_pick.PUSH_CENTRING": ("1/s", ("pick.PUSH_CENTRE_GAIN",)),
    "scenarios.expert_pick.PUSH_CENTRING_MAX": ("m/s", ()),
    "scenarios.expert_pick.PUSH_EXTRA_TRAVEL": ("m", ()),
    "scenarios.expert_pick.PUSH_TIME_LIMIT": ("s", ()),
    "scenarios.expert_pick._ROLL_GAIN": ("1/s", ("pick.ROLL_GAIN",)),
    "scenarios.expert_pick._ROLL_SPEED": ("rad/s", ("pick.ROLL_RATE",)),
    "scenarios.expert_pick._REACH_SPEED": ("m/s", ("pick.REACH_SPEED", "PickConfig.reach_speed")),
    "scenarios.expert_pick._SETTLED": ("m", ("pick.SETTLED", "PickConfig.settled", "pick.PUSH_END_TOL")),
    "scenarios.expert_pick._REACH_SETTLE": ("s", ("pick.REACH_SETTLE", "PickConfig.reach_settle")),
    "scenarios.expert_pick._KP_RANGE": ("1/s", ("pick.PATH_GAIN", "PickConfig.path_gain")),
    # the pilots' outer loops
    "scenarios._pilot.PoseController.kp": ("1/s", ("valve.HOLD_GAIN",)),
    "scenarios._pilot.PoseController.vmax": ("m/s", ()),  # (surge, sway, heave m/s, yaw rad/s)
    "scenarios._pilot.joint_velocity_toward.gain": ("1/s", ()),
    "scenarios._pilot.joint_velocity_toward.vmax": ("rad/s", ()),
}

#: the robot's task constants in a physical unit (m, m/s, rad, rad/s, N), by unit
ROBOT_UNITS: dict[str, tuple[str, ...]] = {
    "m": (
        "valve.MISS_DEPTH",
        "valve.RECOVERY_BACKOFF",
        "pick.PUSH_MOVED",
        "pick.PUSH_END_TOL",
        "pick.PUSH_STALL",
        "pick.PUSH_CENTRE_MAX",
        "pick.SETTLED",
        "PickConfig.settled",
        "ValveConfig.reach_distance",
    ),
    "m/s": (
        "valve.RECOVERY_SPEED",
        "valve.TURN_PUSH",
        "valve.TURN_HOLD_SPEED",
        "pick.REACH_SPEED",
        "PickConfig.reach_speed",
    ),
    "rad": ("valve.SLIP_MARGIN", "ValveConfig.slip_margin"),
    "rad/s": ("valve.TURN_RATE_MIN", "ValveConfig.turn_rate", "pick.ROLL_RATE"),
    "N": ("ValveConfig.contact_force",),
}


def _numbers(v: Any) -> list[float]:
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return []
    if isinstance(v, numbers.Real):
        return [float(v)]
    if isinstance(v, (tuple, list)):
        return [x for e in v for x in _numbers(e)]
    return []


def _module_constants(name: str) -> dict[str, Any]:
    """The numeric constants a module defines itself (top-level assignments), by full name."""
    mod = importlib.import_module(name)
    tree = ast.parse(Path(inspect.getfile(mod)).read_text())
    out: dict[str, Any] = {}
    for node in tree.body:
        targets = (
            node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        )
        for t in targets:
            names = [t] if isinstance(t, ast.Name) else list(t.elts) if isinstance(t, ast.Tuple) else []
            for n in names:
                if isinstance(n, ast.Name) and n.id.lstrip("_").isupper():
                    v = getattr(mod, n.id)
                    if not isinstance(v, int) or isinstance(v, bool):  # indices and counts are not numbers
                        if _numbers(v):
                            out[f"{name}.{n.id}"] = v
    return out


def _teacher_values() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in ("scenarios.expert", "scenarios.expert_pick", "scenarios._pilot"):
        out.update(_module_constants(name))
    for fn, qual in (
        (pilot.PoseController.__init__, "PoseController"),
        (pilot.joint_velocity_toward, "joint_velocity_toward"),
    ):
        for p in inspect.signature(fn).parameters.values():
            if _numbers(p.default):
                out[f"scenarios._pilot.{qual}.{p.name}"] = p.default
    return out


def _robot_value(name: str) -> Any:
    owner, attr = name.split(".", 1)
    if owner in ("valve", "pick"):
        return getattr(valve_skill if owner == "valve" else pick_skill, attr)
    cfg = {"ValveConfig": ValveConfig(), "PickConfig": PickConfig(), "ExecutorConfig": ExecutorConfig()}[owner]
    return getattr(cfg, attr)


def _same(robot: Any, teacher: Any, teacher_name: str) -> bool:
    r, t = _numbers(robot), _numbers(teacher)
    if teacher_name.endswith("_RANGE"):  # the robot's value may not lie in a range the teacher draws from
        lo, hi = min(t), max(t)
        return any(lo <= x <= hi for x in r)
    return any(math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12) for x in r for y in t if x != 0.0)


def test_every_teacher_constant_is_classified():
    found = set(_teacher_values())
    assert found == set(TEACHER), (
        f"unclassified teacher constants {sorted(found - set(TEACHER))}; gone {sorted(set(TEACHER) - found)}"
    )


def test_every_robot_constant_named_here_exists():
    for _, robots in TEACHER.values():
        for r in robots:
            _robot_value(r)
    for robots in ROBOT_UNITS.values():
        for r in robots:
            _robot_value(r)


@pytest.mark.parametrize("teacher", sorted(TEACHER))
def test_no_robot_constant_is_the_teacher_s_of_its_role(teacher):
    values = _teacher_values()
    for robot in TEACHER[teacher][1]:
        if robot in SHARED_MISSION:
            continue
        assert not _same(_robot_value(robot), values[teacher], teacher), (
            f"{robot} = {_robot_value(robot)!r} is the teacher's {teacher} = {values[teacher]!r}: fit it from the "
            "demonstrations, share it as a named mission parameter or derive it from the robot"
        )


@pytest.mark.parametrize("unit", sorted(ROBOT_UNITS))
def test_no_robot_task_constant_equals_a_teacher_constant_of_its_unit(unit):
    values = _teacher_values()
    theirs = {t: values[t] for t, (u, _) in TEACHER.items() if u == unit}
    for robot in ROBOT_UNITS[unit]:
        if robot in SHARED_MISSION:
            continue
        for t, v in theirs.items():
            assert not _same(_robot_value(robot), v, t), f"{robot} = {_robot_value(robot)!r} equals {t} = {v!r}"


def test_the_shared_mission_values_are_one_named_value():
    import scenarios.expert as expert

    for robot, (mod, name) in SHARED_MISSION.items():
        assert getattr(importlib.import_module(mod), name) is TURN_ANGLE
        assert _robot_value(robot) == TURN_ANGLE
    assert expert.TURN_ANGLE is TURN_ANGLE  # the teacher imports it, it does not repeat it


def test_the_robot_config_has_no_teacher_number_left():
    """The task configurations' defaults, field by field, against every teacher number of the same unit."""
    values = _teacher_values()
    units = {r: u for u, rs in ROBOT_UNITS.items() for r in rs}
    for cfg in (ValveConfig(), PickConfig()):
        for f in dataclasses.fields(cfg):
            name = f"{type(cfg).__name__}.{f.name}"
            if name in SHARED_MISSION or name not in units:
                continue
            for t, (u, _) in TEACHER.items():
                if u == units[name]:
                    assert not _same(getattr(cfg, f.name), values[t], t), f"{name} equals {t}"
