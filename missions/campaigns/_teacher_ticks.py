"""The teacher's labelling of an autonomous run's own ticks: the campaign's scorer, never the robot.

The scripted experts label each recorded sample's phase from the world's truth
(:func:`scenarios.expert_pick.phases_from_distance`: the true tip-to-grasp-point
distance and the tool's contact, made monotone; the valve expert's
:func:`scenarios.expert.phase_from_distance` thresholds).  :class:`TeacherTicks`
applies the same rule to the true state of an autonomous run, sampled after every
control period of the robot, and reads it at the ticks of the executor's run log,
so that the robot's own estimates (its filtered MAP phase, indexed as
:data:`cogskills.labels.PHASES`; its logged context posteriors) are scored against what the teacher would have labelled (Santos et al.
Table II on the robot's own streams: :func:`cogskills.reports.robot_stream_counts`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.labels import PHASES
from cogskills.reports import robot_stream_counts
from scenarios.expert import phase_from_distance
from scenarios.expert_pick import phases_from_distance

__all__ = ["TeacherTicks", "robot_stream"]


class TeacherTicks:
    """The truth of a run after every control period, and the teacher's phase labels of given ticks.

    Parameters
    ----------
    robot : scenarios.iauv.IAUV
        The world's robot (its control hooks are called after every control period).
    distance : callable () -> float
        The true tip-to-target distance, m (the world's truth).
    contact : callable () -> bool, optional
        Whether the tool touches the object (the pick expert's manipulation cue);
        given, the labels follow the pick expert's monotone rule, else the valve's.
    """

    def __init__(self, robot: Any, distance: Callable[[], float], contact: Callable[[], bool] | None = None) -> None:
        self._distance = distance
        self._contact = contact
        self.t: list[float] = []
        self.d: list[float] = []
        self.c: list[bool] = []
        robot.add_control_hook(self._sample)
        self._sample(robot)  # the state the run starts from

    def _sample(self, robot: Any) -> None:
        self.t.append(float(robot.time))
        self.d.append(float(self._distance()))
        self.c.append(bool(self._contact()) if self._contact is not None else False)

    def labels(self, ticks: NDArray[np.float64]) -> NDArray[np.str_]:
        """The teacher's phase of each tick (n,): the label of the last truth sample at or before it."""
        d = np.asarray(self.d, float)
        lab = phases_from_distance(d, contact=self.c) if self._contact is not None else phase_from_distance(d)
        idx = np.searchsorted(np.asarray(self.t, float), np.asarray(ticks, float), side="right") - 1
        return np.asarray(lab, dtype=np.str_)[np.clip(idx, 0, len(lab) - 1)]


def robot_stream(spec: Mapping[str, Any], log: Any, teacher: TeacherTicks) -> dict[str, Any]:
    """The episode's result fields ``robot_stream`` and ``teacher_phase`` (the labels of its ticks, a trace).

    ``robot_stream`` holds the family (the action), the counts of
    :func:`~cogskills.reports.robot_stream_counts` and the truth they were scored against.
    The truth of the static variables is the world's: the object it holds (a swapped
    cell's, not the one believed there), the cell's grasp and, in the valve protocol
    at a steady level, the current's level (the pick world's water is still).
    """
    arr = log.arrays()
    ticks = arr["t"][:, 0]
    phase = teacher.labels(ticks)
    truth = {"object": str(spec.get("object", "valve")), "grasp": str(spec.get("grasp", "front"))}
    if spec["task"] == "pick":
        truth["regime"] = "none"
    elif not spec.get("switch") and spec.get("current_force") is None:
        truth["regime"] = str(spec["level"])
    counts = robot_stream_counts(arr["phase_filtered"][:, 0], phase, log.events, truth, phases=PHASES.values)
    family = str(spec.get("action", "valve-turn"))
    return {"robot_stream": {"family": family, "counts": counts, "truth": truth}, "teacher_phase": phase.tolist()}
