"""Open scenes: the robot finds its object among anonymous detections, decides how to take it,
flies to the stance it learned for that grasp and hands the arm to the pick task's skill.

:class:`SceneRuntime` and :class:`SceneRobot` (the tracks, their kinds and the goal track, and
the robot the executor is handed), :class:`SceneSkill` (the skill the executor runs),
:class:`SceneConfig` (its settings) and the models it learned from the scene demonstrations
(:func:`fit_scene_runtime_models`, :class:`SceneModels`; :func:`arm_part` is the part of a
scene demonstration the pick task's recipe fits).
"""

from ._models import (
    OBSTACLE,
    DemoStanceModel,
    ExtentClassifier,
    GraspPrior,
    SceneModels,
    WaypointPath,
    arm_part,
    fit_scene_runtime_models,
)
from ._survey import Classifier, SceneRobot, SceneRuntime
from .config import SceneConfig
from .skill import GraspDecider, SceneSkill, StancePlanner, pose_command

__all__ = [
    "OBSTACLE",
    "Classifier",
    "DemoStanceModel",
    "ExtentClassifier",
    "GraspDecider",
    "GraspPrior",
    "SceneConfig",
    "SceneModels",
    "SceneRuntime",
    "SceneSkill",
    "SceneRobot",
    "WaypointPath",
    "StancePlanner",
    "arm_part",
    "fit_scene_runtime_models",
    "pose_command",
]
