"""The pick task's training recipe: one leaf GMM per phase of each pick-up and push cell.

Each cell's demonstrations are first put in the canonical form
(:func:`~cogskills.execution.canonical_pick_demo`: the tip path relative to the
grasp point, mirrored to one side), and every phase's metrics carry the cell's
grasp point in the object's frame (:func:`mean_grasp_offset`), the record the skill
reads back as :class:`~cogskills.tasks.pick.PickMetrics`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...data import Demonstration
from ...execution._frames import canonical_pick_demo
from .._fit import FitJob, FittedModel, leaf_jobs
from .metrics import PickMetrics

__all__ = ["PICK_ACTIONS", "mean_grasp_offset", "training_jobs"]

#: the actions of the pick task
PICK_ACTIONS = ("pick-up", "push")


def mean_grasp_offset(demos: Sequence[Demonstration]) -> dict[str, Any]:
    """The demonstrated grasp point in the object's frame, averaged over a pick cell.

    Each canonical pick demonstration may carry ``meta["grasp_in_object"]``
    (3,): the tip at the grasp, in the object's gravity-aligned frame (its
    yaw), mirrored to the canonical side (:func:`~cogskills.execution.canonical_pick_demo`
    computes it from the teacher's record of the object pose).  The executor
    composes the mean with the detected object pose to find where to grasp.

    Parameters
    ----------
    demos : sequence of Demonstration
        Canonical pick demonstrations of one cell.

    Returns
    -------
    dict
        ``{"grasp_in_object": [x, y, z], "grasp_in_object_std": [...], "grasp_n": k}``
        (m), ``"push_advance"`` and ``"push_advance_min"`` (m: the object's mean and least
        advance along the pushed line over the manipulation, ``meta["push_advance"]``) for a
        push, and ``"object_extent": [height, longer side]`` (m) when the recordings carry
        the measured size (feature ``extent``); empty when no demonstration carries the label.
    """
    offs = [np.asarray(d.meta["grasp_in_object"], float) for d in demos if "grasp_in_object" in d.meta]
    offs = [o for o in offs if o.shape == (3,) and np.all(np.isfinite(o))]
    if not offs:
        return {}
    arr = np.vstack(offs)
    out: dict[str, Any] = {
        "grasp_in_object": [float(v) for v in arr.mean(axis=0)],
        "grasp_in_object_std": [float(v) for v in arr.std(axis=0)],
        "grasp_n": len(offs),
    }
    advances = [float(d.meta["push_advance"]) for d in demos if "push_advance" in d.meta]
    advances = [a for a in advances if math.isfinite(a)]
    if advances:
        out["push_advance"] = float(np.mean(advances))
        out["push_advance_min"] = float(np.min(advances))
    # the size the robot measured of the cell's object (median over each recording, then the
    # mean): what the grasp point is carried over by when the leaf answers for another object
    sizes = [
        np.median(d.features["extent"], axis=0)
        for d in demos
        if "extent" in d.features and np.shape(d.features["extent"])[1:] == (2,)
    ]
    sizes = [e for e in sizes if np.all(np.isfinite(e))]
    if sizes:
        out["object_extent"] = [float(v) for v in np.mean(sizes, axis=0)]
    return out


def _canonical(demos: list[Demonstration]) -> tuple[list[Demonstration], dict[str, Any]]:
    sel = [canonical_pick_demo(d) for d in demos]
    return sel, mean_grasp_offset(sel)


def _typed(job: FitJob) -> FitJob:
    """The job with each model's metrics read back through :class:`PickMetrics` (the skill's reader)."""
    name, fn = job

    def run() -> list[FittedModel]:
        out = fn()
        for fm in out:
            fm.metrics = PickMetrics.from_json(fm.metrics).to_json()
        return out

    return name, run


def training_jobs(
    demos: Sequence[Demonstration],
    ids: Sequence[int],
    *,
    random_state: int = 0,
    n_gaussians: int = 15,
    skipped: list[str],
) -> list[FitJob]:
    """The pick task's training jobs: the leaf GMMs of its cells, on canonical demonstrations.

    Parameters
    ----------
    demos, ids : every demonstration of the memory and its id
    random_state : seed of every EM initialisation
    n_gaussians : unused (the valve DMPs' attractors)
    skipped : list of str, filled with the leaves that could not be fitted
    """
    jobs = leaf_jobs(demos, ids, PICK_ACTIONS, random_state=random_state, skipped=skipped, prepare=_canonical)
    return [_typed(j) for j in jobs]
