"""Execution: the robot interface protocol, the phase-chain executor and its skill interface.

:class:`Executor` runs T(a, o, g) = approach -> reach -> manipulation on any
:class:`Robot`, reading its skills from the skill memory through a
:class:`MemoryProbe`; the task's :class:`Skill` (handed to it, or found by action among the
registered tasks, see ``cogskills.tasks`` and :func:`register_skill`) sees each tick through a :class:`SkillContext` and
answers with a :class:`Command`; a :class:`TargetFilter` fuses the robot's
target detections (:class:`Detection`, latency compensated, outliers gated), a
:class:`MultiTargetTracker` the anonymous detections of an open scene (tracks kept by
gated optimal assignment, described by :func:`track_features`, classified by kind by a
:class:`TrackClassifier` and chosen by :func:`select_track`), and a
:class:`ContextInference` the object, grasp and phase the robot infers.  Every run fills a :class:`RunLog` (NPZ + JSON),
with every tick's command split into named parts (:data:`PARTS`: the model's, the DMP
coupling's, tracking, hand-written, safety; :func:`part_fractions`) and the learned
share (:func:`learned_share`).  :class:`PhaseStopping` and
:func:`goal_shift` are the general DMP extensions a skill may use.
"""

import sys
import warnings
from typing import Any

from ..memory import QueryResult
from ._common import SafetyAbort
from ._config import VALVE_KINDS, ExecutorConfig
from ._context import SENSED_FEATURES, ContextInference, Hysteresis, decide_grasp, sensed_features
from ._coupling import PhaseStopping, goal_shift
from ._executor import Executor, RunResult
from ._frames import (
    PICK_DOFS,
    canonical_pick_demo,
    carry_grasp_over,
    euler_to_matrix,
    grasp_in_object,
    grasp_point,
    jaw_roll_error,
    push_heading,
    tool_roll,
)
from ._log import LEARNED_PARTS, PARTS, SHARE_EPS, SKILL_PARTS, RunLog, learned_share, part_fractions, stack_setpoints
from ._probe import MANIFEST_NAME, MemoryProbe, TrainingManifest
from ._registry import SkillFactory, register_skill, registered_actions, skill_for
from ._skill import Command, Skill, SkillBase, SkillContext
from ._target import TargetFilter
from ._track_classifier import (
    OBSTACLE_LABELS,
    TRACK_KINDS,
    TrackClassifier,
    TrackConfusion,
    TrackKindBelief,
    track_confusion,
)
from ._track_features import (
    LOG_EXTENT_FLOOR,
    TRACK_FEATURES,
    TrackSelection,
    select_track,
    track_evidence,
    track_features,
)
from ._track_state import Track, TrackerConfig
from ._tracks import MultiTargetTracker, gated_assignment
from .robot import (
    CurrentInput,
    Described,
    Detection,
    LaserDescription,
    Observation,
    Redetecting,
    Robot,
    RobotDescription,
    RobotView,
    robot_view,
)

__all__ = [
    "Command",
    "ContextInference",
    "CurrentInput",
    "Described",
    "Detection",
    "Executor",
    "ExecutorConfig",
    "Hysteresis",
    "LaserDescription",
    "MANIFEST_NAME",
    "MemoryProbe",
    "MultiTargetTracker",
    "Observation",
    "PICK_DOFS",
    "PhaseStopping",
    "Redetecting",
    "Robot",
    "RobotDescription",
    "RobotView",
    "RunLog",
    "RunResult",
    "SENSED_FEATURES",
    "SHARE_EPS",
    "SafetyAbort",
    "Skill",
    "SkillBase",
    "SkillContext",
    "SkillFactory",
    "LOG_EXTENT_FLOOR",
    "OBSTACLE_LABELS",
    "TRACK_FEATURES",
    "TRACK_KINDS",
    "TargetFilter",
    "Track",
    "TrackClassifier",
    "TrackConfusion",
    "TrackKindBelief",
    "TrackSelection",
    "TrackerConfig",
    "TrainingManifest",
    "VALVE_KINDS",
    "canonical_pick_demo",
    "carry_grasp_over",
    "decide_grasp",
    "euler_to_matrix",
    "grasp_in_object",
    "gated_assignment",
    "goal_shift",
    "grasp_point",
    "jaw_roll_error",
    "push_heading",
    "robot_view",
    "learned_share",
    "part_fractions",
    "stack_setpoints",
    "LEARNED_PARTS",
    "PARTS",
    "SKILL_PARTS",
    "register_skill",
    "registered_actions",
    "select_track",
    "sensed_features",
    "skill_for",
    "tool_roll",
    "track_confusion",
    "track_evidence",
    "track_features",
]


#: names kept for old code: (what replaces them, the object)
_DEPRECATED: dict[str, tuple[str, Any]] = {
    "ProbeAnswer": ("cogskills.memory.QueryResult (the memory's own answer type)", QueryResult),
    "TargetTrack": ("cogskills.execution.TargetFilter (the executor's target estimate)", TargetFilter),
}


#: skills that moved into their tasks' packages: (module, name); the tasks sit above the
#: executor, so the old names are looked up among the loaded modules, not imported
_MOVED = {
    "ValveSkill": ("cogskills.tasks.valve.skill", "cogskills.tasks.valve.ValveSkill"),
    "PickSkill": ("cogskills.tasks.pick.skill", "cogskills.tasks.pick.PickSkill"),
}


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        module, new = _MOVED[name]
        loaded = sys.modules.get(module)
        if loaded is None:
            raise AttributeError(f"cogskills.execution.{name} moved to {new}; import it from there")
        warnings.warn(f"cogskills.execution.{name} is deprecated; use {new}", DeprecationWarning, stacklevel=2)
        return getattr(loaded, name)
    if name in _DEPRECATED:
        what, obj = _DEPRECATED[name]
        warnings.warn(f"cogskills.execution.{name} is deprecated; use {what}", DeprecationWarning, stacklevel=2)
        return obj
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
