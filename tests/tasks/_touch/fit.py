"""The touch task's training recipe: one GMM of the tip path relative to the marker over the reach's time."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cogskills.data import Context, Demonstration
from cogskills.skills import GMMSkill
from cogskills.tasks import FitJob, FittedModel

from .metrics import TouchMetrics
from .state import DOF_NAMES


def fit_reach(demos: Sequence[Demonstration], ids: Sequence[int], *, random_state: int = 0) -> list[FittedModel]:
    """The reach GMR (inputs ``s``, outputs the relative tip) of the touch demonstrations."""
    slices = [d.phase_slice("reach") for d in demos]
    skill = GMMSkill(
        "bic", inputs=("s",), outputs=DOF_NAMES, max_components=4, reg_covar=1e-6, random_state=random_state
    ).fit(slices)
    d0 = demos[0]
    metrics = TouchMetrics(len(slices), float(np.mean([s.duration for s in slices])))
    key = Context(d0.action, d0.object, d0.grasp, "reach")
    return [FittedModel(skill, "gmm", key=key, fitted_from=tuple(ids), metrics=metrics.to_json())]


def training_jobs(
    demos: Sequence[Demonstration],
    ids: Sequence[int],
    *,
    random_state: int = 0,
    n_gaussians: int = 15,
    skipped: list[str],
) -> list[FitJob]:
    """One job: the reach GMM of the touch demonstrations (``source == "touch"``)."""
    use = [i for i, d in enumerate(demos) if d.source == "touch"]
    if not use:
        return []
    return [
        ("touch reach", lambda: fit_reach([demos[i] for i in use], [ids[i] for i in use], random_state=random_state))
    ]
