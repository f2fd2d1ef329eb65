"""Fitting every model the executor needs from the demonstrations in the memory."""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cogskills.data import Context, Demonstration
from cogskills.execution import MANIFEST_NAME, TrainingManifest, canonical_pick_demo
from cogskills.geometry import wrap_angle
from cogskills.interpretation import InterpretationNetwork, regime_level
from cogskills.labels import ACTIONS, GRASPS, OBJECTS, PHASES
from cogskills.skills import AttractorDMP, GMMSkill, ParametricDMP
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
]

log = logging.getLogger(__name__)

#: model kind of the regime-blended valve skill (the p-DMP, :class:`~cogskills.skills.ParametricDMP`)
PDMP_KIND = "pdmp"
#: model kind of the single-strategy baseline (one DMP from calm demonstrations)
SINGLE_KIND = "dmp"
#: phases of the valve task synthesised by DMPs (manipulation is the turning controller)
VALVE_DMP_PHASES = ("approach", "reach")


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


def _ok(d: Demonstration) -> bool:
    return bool(d.meta.get("success", True))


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
    fams: dict[tuple, list[int]] = {}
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


# ---------------------------------------------------------------- GMM leaves
def grasp_in_object(demos: Sequence[Demonstration]) -> dict[str, Any]:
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


# ---------------------------------------------------------------- valve DMPs
def group_by_regime(demos: Sequence[Demonstration]) -> dict[str, list[int]]:
    """Indices of demonstrations per current level.

    ``meta["regime_level"]`` when the recording knows it, else the level of
    the estimated current (:func:`cogskills.interpretation.regime_level`).
    """
    groups: dict[str, list[int]] = {}
    for i, d in enumerate(demos):
        level = d.meta.get("regime_level")
        if level is None:
            if d.regime is None:
                continue
            level = regime_level(d.regime)
        groups.setdefault(str(level), []).append(i)
    return groups


def _dmp_metrics(dmp: AttractorDMP, slices: Sequence[Demonstration]) -> dict[str, Any]:
    errs, finals = [], []
    for s in slices:
        dt = max(s.duration / 100.0, 0.02)
        roll = dmp.rollout(s.x[0], duration=s.duration, dt=dt)
        tt = np.linspace(0, s.duration, roll.shape[0])
        ref = np.column_stack([np.interp(tt, s.t - s.t[0], s.x[:, j]) for j in range(s.n_dofs)])
        diff = roll - ref
        diff[:, dmp.angular_] = wrap_angle(diff[:, dmp.angular_])
        errs.append(float(np.sqrt(np.mean(diff**2))))
        finals.append(float(np.linalg.norm(diff[-1])))
    return {
        "n_demos": len(slices),
        "rollout_rmse_median": float(np.median(errs)),
        "final_error_median": float(np.median(finals)),
        "duration_mean": float(np.mean([s.duration for s in slices])),
    }


def _phase_slices(
    demos: Sequence[Demonstration], ids: Sequence[int], members: Sequence[int], phase: str
) -> tuple[list[Demonstration], list[int]]:
    """The ``phase`` segment (:func:`valve_segment`) of each member demonstration that has one, with its memory id."""
    slices, sid = [], []
    for i in members:
        try:
            slices.append(valve_segment(demos[i], phase))
        except ValidationError:
            continue
        sid.append(ids[i])
    return slices, sid


#: the tool has turned the bar when its roll has left the reach's start by this much, rad
TURN_ONSET = 0.15
#: roll increments (rad per sample) above this still belong to the turn when the onset is traced back
TURN_STEP = 0.003


def valve_segment(d: Demonstration, phase: str) -> Demonstration:
    """The approach or the reach of a valve demonstration as one contiguous movement.

    The per-sample labels come from a noisy distance and flicker near their
    thresholds (and the retreat after the turn passes them again), so the
    movement of a DMP phase is cut at two events instead:

    * the approach runs from the start to the first sample not labelled approach;
    * the reach runs from there to the onset of the turn: the first sample where the
      tool's roll (DoF 7) has left its value at the reach's start by
      :data:`TURN_ONSET`, traced back while the roll still moved by more than
      :data:`TURN_STEP` a sample.  The reach so ends where the tool met the bar
      (the pilot turns as soon as the F/T sensor feels the contact).

    Raises
    ------
    ValidationError
        When the demonstration has no labels, never leaves the approach, or the
        segment has fewer than 3 samples.
    """
    PHASES.check(phase)
    if d.phase is None:
        raise ValidationError("this demonstration has no per-sample phase; pass phase=... when creating it")
    lab = np.asarray(d.phase)
    out_of_approach = np.flatnonzero(lab != "approach")
    if out_of_approach.size == 0:
        raise ValidationError("the demonstration never leaves the approach")
    i_r = int(out_of_approach[0])
    if phase == "approach":
        lo, hi = 0, i_r + 1
    elif phase == "reach":
        roll = np.unwrap(d.x[:, 7]) if d.n_dofs > 7 else np.zeros(d.n_samples)
        moved = np.flatnonzero(np.abs(roll[i_r:] - roll[i_r]) > TURN_ONSET)
        if moved.size:
            k = i_r + int(moved[0])
            while k > i_r + 1 and abs(roll[k] - roll[k - 1]) > TURN_STEP:
                k -= 1
        else:  # no turn: up to the first manipulation label, or the end
            man = np.flatnonzero(lab[i_r:] == "manipulation")
            k = i_r + int(man[0]) if man.size else d.n_samples - 1
        lo, hi = i_r, k + 1
    else:
        raise ValidationError(f"valve DMP phases are approach and reach, got {phase!r}")
    if hi - lo < 3:
        raise ValidationError(f"the {phase} segment has {hi - lo} samples; at least 3 are needed")
    return Demonstration(
        d.t[lo:hi],
        d.x[lo:hi],
        action=d.action,
        object=d.object,
        grasp=d.grasp,
        dof_names=d.dof_names,
        angular=d.angular,
        phase=np.full(hi - lo, phase),
        regime=d.regime,
        features={k: v[lo:hi] for k, v in d.features.items()},
        source=d.source,
        meta=d.meta,
    )


def fit_valve_skills(
    demos: Sequence[Demonstration],
    ids: Sequence[int],
    *,
    n_gaussians: int = 15,
    single_level: str = "none",
    pdmp_levels: Sequence[str] | None = ("none", "high"),
) -> list[FittedModel]:
    """The valve skill per DMP phase: the p-DMP over regime groups and the single-strategy DMP.

    Per phase (approach, reach) one :class:`~cogskills.skills.ParametricDMP`
    (kind :data:`PDMP_KIND`) with one group per current level, and one
    :class:`~cogskills.skills.AttractorDMP` (kind :data:`SINGLE_KIND`) from the
    ``single_level`` demonstrations.  How the executor weights the groups
    (``influence``) is a run-time option of the same stored model.

    Parameters
    ----------
    demos, ids : the valve-turn demonstrations and their memory ids
        Only successful ones are used.
    n_gaussians : int
        Attractors per DMP.
    single_level : str
        The level whose demonstrations make the single-strategy baseline.
    pdmp_levels : sequence of str or None
        Levels grouped into the p-DMP (None: every level found).

    Returns
    -------
    list of FittedModel
        Per phase: the p-DMP (its metrics per group), then the single-strategy DMP.
    """
    use = [i for i, d in enumerate(demos) if _ok(d) and d.action == "valve-turn"]
    if not use:
        return []
    groups = group_by_regime([demos[i] for i in use])
    groups = {lv: [use[k] for k in idx] for lv, idx in groups.items()}
    levels = [lv for lv in ("none", "moderate", "high") if lv in groups and (pdmp_levels is None or lv in pdmp_levels)]
    d0 = demos[use[0]]
    out: list[FittedModel] = []
    for phase in VALVE_DMP_PHASES:
        key = Context(d0.action, d0.object, d0.grasp, phase)
        sliced = {lv: _phase_slices(demos, ids, groups[lv], phase) for lv in groups}
        labels = [lv for lv in levels if sliced[lv][0]]
        if labels:
            sl = [d for lv in labels for d in sliced[lv][0]]
            gl = [lv for lv in labels for _ in sliced[lv][0]]
            pd = ParametricDMP(n_gaussians).fit(sl, groups=gl)
            grp_ids = [sliced[lv][1] for lv in labels]
            per = {lv: _dmp_metrics(dmp, sliced[lv][0]) for lv, dmp in zip(labels, pd.dmps_)}
            out.append(
                FittedModel(
                    pd,
                    PDMP_KIND,
                    key=key,
                    fitted_from=tuple(i for g in grp_ids for i in g),
                    metrics={
                        "groups": per,
                        "levels": list(pd.groups_),
                        "regimes": [[float(v) for v in r] for r in pd.params_],
                    },
                    groups=[([float(v) for v in r], list(g)) for r, g in zip(pd.params_, grp_ids)],
                )
            )
        if single_level in groups:
            slices, sid = sliced[single_level]
            if slices:
                dmp = AttractorDMP(n_gaussians).fit(slices)
                out.append(
                    FittedModel(
                        dmp,
                        SINGLE_KIND,
                        key=key,
                        fitted_from=tuple(sid),
                        metrics={"level": single_level, **_dmp_metrics(dmp, slices)},
                    )
                )
    return out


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
    jobs: list[tuple[str, Callable[[], list[FittedModel]]]] = []
    jobs.append(("networks", lambda: fit_networks(demos, ids)))
    cells: dict[tuple[str, str, str], list[int]] = {}
    for i, d in enumerate(demos):
        if _ok(d) and d.phase is not None and "theta" in d.features and "distance" in d.features:
            cells.setdefault((d.action, d.object, d.grasp), []).append(i)
    skipped: list[str] = []
    for cell, idx in sorted(cells.items()):

        def job(cell: tuple[str, str, str] = cell, idx: list[int] = idx) -> list[FittedModel]:
            sel = [demos[i] for i in idx]
            grasp: dict[str, Any] = {}
            if cell[0] in ("pick-up", "push"):
                sel = [canonical_pick_demo(d) for d in sel]
                grasp = grasp_in_object(sel)
            res = []
            for phase in PHASES:
                try:
                    skill, met = fit_leaf_skill(sel, phase, random_state=random_state)
                except ValidationError as exc:
                    skipped.append(f"{'/'.join(cell)}/{phase}: {exc}")
                    continue
                met.update(grasp)
                res.append(
                    FittedModel(
                        skill, "gmm", key=Context(*cell, phase), fitted_from=tuple(ids[i] for i in idx), metrics=met
                    )
                )
            return res

        jobs.append(("gmm " + "/".join(cell), job))
    valve = [i for i, d in enumerate(demos) if d.action == "valve-turn"]
    if valve:
        jobs.append(
            (
                "valve dmps",
                lambda: fit_valve_skills([demos[i] for i in valve], [ids[i] for i in valve], n_gaussians=n_gaussians),
            )
        )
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
    leaves, named, report = [], {}, []
    for fm in fitted:
        if fm.name is not None:
            sid = memory.store_named(fm.name, fm.model, metrics=fm.metrics, fitted_from=fm.fitted_from)
            named[fm.name] = sid
        else:
            sid = memory.store(fm.model, fm.key, fitted_from=fm.fitted_from, metrics=fm.metrics, groups=fm.groups)
            leaves.append({"key": list(fm.key), "kind": fm.kind, "id": sid})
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
