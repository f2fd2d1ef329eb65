"""Open scenes: the robot finds its object among anonymous detections, decides how to take it,
flies the approach it learned to the grasp's stance and hands the arm to the pick task's skill.

The learned approach (:class:`StanceModel`, :class:`StancePath`) and grasp decision
(:class:`GraspDecider`, :func:`scene_features`, :func:`fit_scene_models`); the runtime:
:class:`SceneRuntime` and :class:`SceneRobot` (the tracks, their kinds and the goal track, and
the robot the executor is handed), :class:`SceneSearch` (where the vehicle looks when its first
look confirms no goal track), :class:`SceneSkill` (the skill the executor runs),
:class:`SceneConfig` (its settings), and the models it reads
(:func:`fit_scene_runtime_models`, :class:`SceneModels`; :func:`arm_part` is the part of a
scene demonstration the pick task's recipe fits).
"""

from ._decision import (
    CLEAR,
    FEATURES,
    FREE,
    PUSH_TRAVEL,
    DecisionRecord,
    GraspDecider,
    SceneView,
    VehicleGeometry,
    scene_features,
    stance_for,
)
from ._models import (
    OBSTACLE,
    DemoStanceModel,
    ExtentClassifier,
    SceneModels,
    WaypointPath,
    arm_part,
    fit_scene_runtime_models,
)
from ._search import SceneSearch, Waypoint
from ._stance import SYMMETRY, StanceModel, StancePath, demo_flight, demo_frame, from_goal_frame, to_goal_frame
from ._survey import Classifier, SceneRobot, SceneRuntime
from .config import SceneConfig
from .fit import decision_records, fit_scene_models
from .skill import SceneSkill, pose_command

__all__ = [
    "CLEAR",
    "FEATURES",
    "FREE",
    "PUSH_TRAVEL",
    "OBSTACLE",
    "SYMMETRY",
    "Classifier",
    "DecisionRecord",
    "DemoStanceModel",
    "ExtentClassifier",
    "GraspDecider",
    "SceneConfig",
    "SceneModels",
    "SceneRobot",
    "SceneRuntime",
    "SceneSearch",
    "SceneSkill",
    "SceneView",
    "StanceModel",
    "StancePath",
    "VehicleGeometry",
    "Waypoint",
    "WaypointPath",
    "arm_part",
    "decision_records",
    "demo_flight",
    "demo_frame",
    "fit_scene_models",
    "fit_scene_runtime_models",
    "from_goal_frame",
    "pose_command",
    "scene_features",
    "stance_for",
    "to_goal_frame",
]
