"""Touch the marker: a small task written as one package (state, settings, skill, recipe, record).

Registering it is one line: ``cogskills.tasks.register(TASK, replace=True)``.
"""

from cogskills.tasks import Task

from .config import TouchConfig
from .fit import training_jobs
from .metrics import TouchMetrics
from .skill import TouchSkill
from .state import TouchState

__all__ = ["TASK", "TouchConfig", "TouchMetrics", "TouchSkill", "TouchState"]

#: the touch task, run for the action "push" (an action label the executor accepts)
TASK = Task(
    name="touch",
    actions=("push",),
    skill=TouchSkill,
    config=TouchConfig,
    state=TouchState,
    fit=training_jobs,
    metrics=TouchMetrics,
)
