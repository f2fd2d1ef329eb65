"""What every task's training recipe shares: the fitted model record, named jobs, the GMM leaf."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..data import Context, Demonstration
from ..labels import PHASES
from ..skills import GMMSkill
from ..validation import ValidationError

__all__ = ["FitJob", "FittedModel", "fit_leaf_skill", "leaf_cells", "leaf_jobs", "succeeded"]


@dataclass
class FittedModel:
    """One model ready to be stored: at a leaf ``key`` or under a ``name``."""

    model: Any
    kind: str
    key: Context | None = None
    name: str | None = None
    fitted_from: tuple[int, ...] = ()
    metrics: dict[str, Any] = field(default_factory=dict)
    groups: list[tuple[list[float], list[int]]] | None = None


#: one named training job: its name (logged, shown by the progress bar) and what it fits
FitJob = tuple[str, Callable[[], list[FittedModel]]]


def succeeded(d: Demonstration) -> bool:
    """The demonstration's ``meta["success"]`` (True when it does not say)."""
    return bool(d.meta.get("success", True))


def fit_leaf_skill(
    demos: Sequence[Demonstration], phase: str, *, random_state: int = 0, max_components: int = 6
) -> tuple[GMMSkill, dict[str, Any]]:
    """The GMM of one leaf: a joint mixture over (s, d, θ_1..m[, tip path]).

    Santos et al. encode d = f(t), θ_i = f(t) and θ_i = f(d) (eq. 2); all three
    are conditionals of one joint mixture over the phase's normalised time
    ``s``, the distance ``d``, the joint angles and (pick task) the tip path
    relative to the grasp point, so one model per leaf serves them all
    (:func:`~cogskills.skills.gmr_predict` with any input/output split).
    """
    PHASES.check(phase)
    slices = []
    for d in demos:
        try:
            slices.append(d.phase_slice(phase))
        except ValidationError:
            continue
    if not slices:
        raise ValidationError(f"no demonstration has at least 2 samples in phase {phase!r}")
    m = slices[0].features["theta"].shape[1]
    outs = ["distance", *(f"theta[{i}]" for i in range(m))]
    outs += [n for n in slices[0].dof_names if n.startswith("rel_")]
    n_tot = sum(s.n_samples for s in slices)
    kmax = int(max(1, min(max_components, n_tot // (4 * len(outs) + 4))))
    skill = GMMSkill(
        "bic", inputs=("s",), outputs=tuple(outs), max_components=kmax, reg_covar=1e-5, random_state=random_state
    ).fit(slices)
    rmse = []
    for s in slices:
        X, Y = skill.columns(s)
        rmse.append(np.sqrt(np.mean((skill.predict(X) - Y) ** 2, axis=0)))
    durs = np.array([s.duration for s in slices])
    metrics = {
        "n_demos": len(slices),
        "n_components": int(skill.n_components_),
        "outputs": list(outs),
        "rmse_per_output": [float(v) for v in np.mean(rmse, axis=0)],
        "duration_mean": float(durs.mean()),
        "duration_std": float(durs.std()),
    }
    return skill, metrics


def leaf_cells(demos: Sequence[Demonstration], actions: Sequence[str]) -> list[tuple[tuple[str, str, str], list[int]]]:
    """The (action, object, grasp) cells of ``actions`` with the indices of their usable demonstrations, sorted.

    A demonstration is used when it succeeded and carries per-sample phases and the
    features ``theta`` and ``distance``.
    """
    cells: dict[tuple[str, str, str], list[int]] = {}
    for i, d in enumerate(demos):
        if d.action not in actions:
            continue
        if succeeded(d) and d.phase is not None and "theta" in d.features and "distance" in d.features:
            cells.setdefault((d.action, d.object, d.grasp), []).append(i)
    return sorted(cells.items())


def leaf_jobs(
    demos: Sequence[Demonstration],
    ids: Sequence[int],
    actions: Sequence[str],
    *,
    random_state: int,
    skipped: list[str],
    prepare: Callable[[list[Demonstration]], tuple[list[Demonstration], dict[str, Any]]] | None = None,
) -> list[FitJob]:
    """One job per cell of ``actions``: the leaf GMM of every phase (kind ``"gmm"``).

    Parameters
    ----------
    demos, ids : the demonstrations and their memory ids
    actions : the task's actions
    random_state : seed of every EM initialisation
    skipped : list of str
        Filled with the leaves that could not be fitted (``"action/object/grasp/phase: why"``).
    prepare : callable, optional
        ``prepare(cell_demos) -> (demos to fit, metrics added to every phase's)``: the task's
        own form of its demonstrations (the pick task's canonical tip path and grasp point).
    """
    jobs: list[FitJob] = []
    for cell, idx in leaf_cells(demos, actions):

        def job(cell: tuple[str, str, str] = cell, idx: list[int] = idx) -> list[FittedModel]:
            sel = [demos[i] for i in idx]
            extra: dict[str, Any] = {}
            if prepare is not None:
                sel, extra = prepare(sel)
            res = []
            for phase in PHASES:
                try:
                    skill, met = fit_leaf_skill(sel, phase, random_state=random_state)
                except ValidationError as exc:
                    skipped.append(f"{'/'.join(cell)}/{phase}: {exc}")
                    continue
                met.update(extra)
                res.append(
                    FittedModel(
                        skill, "gmm", key=Context(*cell, phase), fitted_from=tuple(ids[i] for i in idx), metrics=met
                    )
                )
            return res

        jobs.append(("gmm " + "/".join(cell), job))
    return jobs
