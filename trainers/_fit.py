"""Fitting every model the executor needs from the demonstrations in the memory.

The interpretation networks are fitted here; each task's own models by its training
recipe (``cogskills.tasks.Task.fit``: the valve DMPs, the pick and push GMM leaves).
The recipes' functions are re-exported under their former names.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cogskills import tasks
from cogskills.data import Demonstration
from cogskills.execution import MANIFEST_NAME, TrainingManifest
from cogskills.interpretation import InterpretationNetwork
from cogskills.labels import ACTIONS, GRASPS, OBJECTS
from cogskills.tasks import FitJob, FittedModel, fit_leaf_skill
from cogskills.tasks.pick import mean_grasp_offset
from cogskills.tasks.valve.fit import (
    PDMP_KIND,
    SINGLE_KIND,
    TURN_ONSET,
    TURN_STEP,
    VALVE_DMP_PHASES,
    fit_valve_skills,
    group_by_regime,
    valve_segment,
)
from cogskills.validation import ValidationError

__all__ = [
    "CAMPAIGN_EVIDENCE",
    "FittedModel",
    "NETWORK_OPTIONS",
    "SENSED_LIKELIHOODS",
    "TrainReport",
    "campaign_network_options",
    "fit_leaf_skill",
    "family_evidence",
    "family_states",
    "fit_networks",
    "fit_valve_skills",
    "group_by_regime",
    "train",
    "PDMP_KIND",
    "SINGLE_KIND",
    "TURN_ONSET",
    "TURN_STEP",
    "VALVE_DMP_PHASES",
    "mean_grasp_offset",
    "valve_segment",
]

log = logging.getLogger(__name__)


@dataclass
class TrainReport:
    """What :func:`train` stored."""

    generation: int
    models: list[dict[str, Any]]
    n_demos: int
    skipped: list[str]

    def to_json(self) -> dict[str, Any]:
        """JSON-able summary."""
        return {"generation": self.generation, "n_demos": self.n_demos, "models": self.models, "skipped": self.skipped}


# ---------------------------------------------------------------- networks
#: :class:`InterpretationNetwork` options of the campaign networks: the library's structure and
#: evidence parents, with two likelihoods made less over-confident.  The pipeline trains on few
#: streams per cell (4 per pick cell, 8 per valve level), where the library defaults (chosen on
#: 8 streams of every pick cell) over-fit a new world.  The laser is one Gaussian per
#: (object, action, grasp) on 6 whitened principal components of the proximities (not up to 3
#: components on 12); Θ's mixtures get ``reg_covar=0.1`` (whitened units).  Chosen on
#: validation seeds 1-4 of ``record_demonstrations`` (never the held-out seed 77); the numbers
#: are in docs/interpretation.md, "Campaign networks".
NETWORK_OPTIONS: dict[str, Any] = {
    "likelihoods": {
        "theta": {"kind": "mixture", "reg_covar": 0.1},
        "laser": {"kind": "mixture", "n_pca": 6, "proximity": True, "max_components": 1, "pool_over": "object"},
        "distance": "histogram",
        "current": "gaussian",
    },
}
#: likelihood kinds of the sensed extras of :data:`CAMPAIGN_EVIDENCE`, used where a family has them
SENSED_LIKELIHOODS: dict[str, Any] = {
    "target": {"kind": "gaussian", "reg_covar": 1e-4},
    "extent": {"kind": "gaussian", "reg_covar": 1e-5},
    "jaw": "histogram",
    "load": "histogram",
}


def fit_networks(
    demos: Sequence[Demonstration], ids: Sequence[int], *, options: dict[str, Any] | None = None
) -> list[FittedModel]:
    """One :class:`InterpretationNetwork` per family of demonstrations with the same feature sizes.

    Valve and pick recordings carry laser scans of different lengths, so each
    family gets its own network, named ``network:<actions joined by +>``.

    Parameters
    ----------
    demos, ids : the demonstrations and their memory ids
    options : dict, optional
        Keyword arguments of :class:`InterpretationNetwork`; by default the campaign
        networks: :data:`NETWORK_OPTIONS` with each family's states
        (``family_states``), evidence (``family_evidence``) and the kinds of its
        sensed extras (``SENSED_LIKELIHOODS``).  ``{}`` gives the library defaults.
    """
    campaign = options is None
    options = NETWORK_OPTIONS if options is None else options
    fams: dict[tuple[tuple[str, int], ...], list[int]] = {}
    for i, d in enumerate(demos):
        if d.phase is None or not {"theta", "laser", "distance", "current"} <= set(d.features):
            continue
        sig = tuple(sorted((k, v.shape[1]) for k, v in d.features.items()))
        fams.setdefault(sig, []).append(i)
    out = []
    for members in fams.values():
        fam = [demos[i] for i in members]
        actions = sorted({d.action for d in fam})
        opts = dict(options)
        if campaign:  # the campaign networks: per family states, evidence and the extras' kinds
            mine = set(members)
            opts = campaign_network_options(fam, [demos[i] for ms in fams.values() for i in ms if i not in mine])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            net = InterpretationNetwork(**opts).fit(fam)
        acc = _network_accuracy(net, fam)
        out.append(
            FittedModel(
                net,
                "network",
                name="network:" + "+".join(actions),
                fitted_from=tuple(ids[i] for i in members),
                metrics={
                    "n_demos": len(fam),
                    "in_sample_accuracy": acc,
                    "evidence": {e: list(g.parents) for e, g in net.likelihoods_.items()},
                },
            )
        )
    return out


#: evidence of the campaign networks and its parents: the library's (Santos et al. Fig. 2 as
#: extended in docs/interpretation.md) and, where the streams carry them, the sensed extras:
#: the detected object's position in the vehicle frame (where the layout puts it: the grasp it
#: affords), its measured size (what it is, wherever it lies: an object never shown with this
#: action or grasp is still told apart), the jaw opening (the object's width once the jaw closes on it) and the F/T load
#: (its apparent weight once lifted, the push's contact).  The laser given the phase too was
#: tried and rejected (held-out pick streams, development seed 500: filtered phase 76 % against
#: 86 %, object per frame 87 % against 90 %)
CAMPAIGN_EVIDENCE: dict[str, tuple[str, ...]] = {
    "theta": ("action", "grasp", "phase"),
    "laser": ("object", "action", "grasp"),
    "distance": ("phase",),
    "current": ("regime",),
    "target": ("action", "grasp"),
    "extent": ("object",),
    "jaw": ("object", "action", "phase"),
    "load": ("object", "action", "phase"),
}


def campaign_network_options(family: Sequence[Demonstration], others: Sequence[Demonstration] = ()) -> dict[str, Any]:
    """Keyword arguments of the campaign network of one family of demonstrations.

    :data:`NETWORK_OPTIONS` with the family's states (``family_states``), its
    evidence (``family_evidence``) and the likelihood kinds of the sensed
    extras it carries (``SENSED_LIKELIHOODS``): the network the executor runs.
    """
    evidence = family_evidence(family)
    return {
        **NETWORK_OPTIONS,
        "states": family_states(family, others),
        "evidence": evidence,
        "likelihoods": {
            **NETWORK_OPTIONS["likelihoods"],
            **{k: v for k, v in SENSED_LIKELIHOODS.items() if k in evidence},
        },
    }


def family_evidence(demos: Sequence[Demonstration]) -> dict[str, tuple[str, ...]]:
    """:data:`CAMPAIGN_EVIDENCE` restricted to the features every demonstration of the family has."""
    have = set.intersection(*(set(d.features) for d in demos))
    return {k: v for k, v in CAMPAIGN_EVIDENCE.items() if k in have}


def family_states(demos: Sequence[Demonstration], others: Sequence[Demonstration] = ()) -> dict[str, tuple[str, ...]]:
    """The states of action, object and grasp a family's network has.

    An action or object the other families show and this one never does (a valve in
    the pick world, a box at the valve panel) is left out: with the pooled likelihood of
    every evidence it kept up to half of the posterior wherever the seen states
    fitted a frame badly.  A label no family shows stays (pooled): the robot may
    meet an object it was never shown, and can only notice it if the network has
    the state.  The grasps are those the family shows (a grasp is the robot's own
    choice, never met); the phase and the regime keep their vocabularies.

    Parameters
    ----------
    demos : sequence of Demonstration
        The family's demonstrations.
    others : sequence of Demonstration, default=()
        Those of the other families.
    """
    out: dict[str, tuple[str, ...]] = {}
    for var, vocab in (("action", ACTIONS), ("object", OBJECTS), ("grasp", GRASPS)):
        seen = {getattr(d, var) for d in demos}
        if var == "grasp":  # shared by the tasks: the ones the family shows
            out[var] = tuple(v for v in vocab.values if v in seen)
            continue
        elsewhere = {getattr(d, var) for d in others} - seen
        out[var] = tuple(v for v in vocab.values if v not in elsewhere)
    return out


def _network_accuracy(net: InterpretationNetwork, demos: Sequence[Demonstration]) -> dict[str, float]:
    hits: dict[str, list[float]] = {}
    for d in demos[:20]:
        res = net.interpret(d)
        truth = {"action": d.action, "object": d.object, "grasp": d.grasp}
        for var, val in truth.items():
            hits.setdefault(var, []).append(float(np.mean(res.per_frame.map[var] == val)))
        hits.setdefault("phase", []).append(float(np.mean(res.filtered.map["phase"] == d.phase)))
    return {k: float(np.mean(v)) for k, v in hits.items()}


# ---------------------------------------------------------------- everything
def train(
    memory: Any,
    *,
    random_state: int = 0,
    progress: Callable[[Iterable[Any]], Iterable[Any]] | None = None,
    n_gaussians: int = 15,
) -> TrainReport:
    """Fit and store every model the executor needs; the manifest last.

    Everything is fitted in memory first (a failure stores nothing); then the
    models are stored and, last, a :class:`TrainingManifest` naming their ids,
    so executors that read through the manifest switch from the previous run
    to this one in one step (the manifest row is replaced in one
    transaction).

    Parameters
    ----------
    memory : SkillMemory
    random_state : int
        Seed of every EM initialisation.
    progress : callable, optional
        Wraps the list of fitting jobs (e.g. ``tqdm``).
    n_gaussians : int
        Attractors per valve DMP.

    Returns
    -------
    TrainReport
    """
    ids = list(memory.demonstration_ids())
    demos = list(memory.iter_demonstrations())
    if len(ids) != len(demos):  # pragma: no cover - registration order is shared
        raise ValidationError("the memory's demonstration ids and rows disagree; run memory check")
    if not demos:
        raise ValidationError(
            "the memory holds no demonstrations; record and register some first "
            "(cogskills record ..., cogskills register ...)"
        )
    skipped: list[str] = []
    jobs: list[FitJob] = [("networks", lambda: fit_networks(demos, ids))]
    for task in tasks.tasks():  # each task's recipe, in the order of its first action
        jobs += task.fit_jobs(demos, ids, random_state=random_state, n_gaussians=n_gaussians, skipped=skipped)
    fitted: list[FittedModel] = []
    it: Iterable[Any] = jobs if progress is None else progress(jobs)
    for name, fn in it:
        log.info("fitting %s", name)
        fitted += fn()
    # ---- store (models first, manifest last)
    try:
        prev = memory.load_named(MANIFEST_NAME)
        generation = prev.generation + 1
    except LookupError:
        generation = 1
    leaves: list[dict[str, Any]] = []
    named: dict[str, int] = {}
    report: list[dict[str, Any]] = []
    for fm in fitted:
        if fm.name is not None:
            sid = memory.store_named(fm.name, fm.model, metrics=fm.metrics, fitted_from=fm.fitted_from)
            named[fm.name] = sid
        elif fm.key is not None:
            sid = memory.store(fm.model, fm.key, fitted_from=fm.fitted_from, metrics=fm.metrics, groups=fm.groups)
            leaves.append({"key": list(fm.key), "kind": fm.kind, "id": sid})
        else:
            raise ValidationError(f"a fitted {fm.kind!r} model has neither a leaf key nor a name; it cannot be stored")
        report.append(
            {
                "id": sid,
                "kind": fm.kind,
                "key": None if fm.key is None else str(fm.key),
                "name": fm.name,
                "metrics": fm.metrics,
            }
        )
    manifest = TrainingManifest(generation, leaves, named, {"n_demos": len(demos), "skipped": skipped})
    memory.store_named(MANIFEST_NAME, manifest)
    return TrainReport(generation, report, len(demos), skipped)
