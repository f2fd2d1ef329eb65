"""Open scenes: the learned approach to a grasp's stance and the learned grasp decision."""

from ._decision import (
    CLEAR,
    FEATURES,
    FREE,
    DecisionRecord,
    GraspDecider,
    SceneView,
    VehicleGeometry,
    scene_features,
    stance_for,
)
from ._stance import SYMMETRY, StanceModel, StancePath, demo_flight, demo_frame, from_goal_frame, to_goal_frame
from .fit import decision_records, fit_scene_models

__all__ = [
    "CLEAR",
    "FEATURES",
    "FREE",
    "SYMMETRY",
    "DecisionRecord",
    "GraspDecider",
    "SceneView",
    "StanceModel",
    "StancePath",
    "VehicleGeometry",
    "decision_records",
    "demo_flight",
    "demo_frame",
    "fit_scene_models",
    "from_goal_frame",
    "scene_features",
    "stance_for",
    "to_goal_frame",
]
