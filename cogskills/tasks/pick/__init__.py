"""The pick-up and push task: its state, settings, skill, training recipe and fit record.

Santos et al.: a GMR tip path per phase, learned relative to the grasp point
and replayed on the sensed one, placed between the tip and its goal
(:class:`PlacedPath`); a push is closed on the tracked object.
"""

from .._registry import Task
from ._path import PlacedPath
from .config import PickConfig
from .fit import PICK_ACTIONS, mean_grasp_offset, training_jobs
from .metrics import PickMetrics
from .skill import PickSkill, Round
from .state import PICK_DOFS, RECORDED_DOFS, PickState

__all__ = [
    "PICK_ACTIONS",
    "PICK_DOFS",
    "PickConfig",
    "PickMetrics",
    "PickSkill",
    "PickState",
    "PlacedPath",
    "RECORDED_DOFS",
    "Round",
    "TASK",
    "mean_grasp_offset",
]

#: the pick task, registered for the actions "pick-up" and "push"
TASK = Task(
    name="pick",
    actions=PICK_ACTIONS,
    skill=PickSkill,
    config=PickConfig,
    state=PickState,
    fit=training_jobs,
    metrics=PickMetrics,
)
