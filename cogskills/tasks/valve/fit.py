"""The valve task's training recipe: the p-DMP over regime groups and the single-strategy DMP.

Per DMP phase (approach, reach) the regime-blended
:class:`~cogskills.skills.ParametricDMP` of Santos et al. (one group per current
level) and one :class:`~cogskills.skills.AttractorDMP` from calm demonstrations
(the single-strategy baseline), on the movement segments of :func:`valve_segment`;
each valve cell also gets the leaf GMMs every task has (:func:`~cogskills.tasks.leaf_jobs`).
Every valve DMP's metrics carry the skill's switches fitted from the same demonstrations
(:func:`~cogskills.tasks.valve.switches.fit_switches`: the contact force that ends the
reach, the distance that starts it).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...data import Context, Demonstration
from ...geometry import wrap_angle
from ...interpretation._levels import regime_level
from ...labels import PHASES
from ...skills import AttractorDMP, ParametricDMP
from ...validation import ValidationError
from .._fit import FitJob, FittedModel, leaf_jobs, succeeded
from .metrics import VALVE_FRAME_KEY, DMPFit, ValveFrameFit, ValveMetrics
from .state import EE_ROLL
from .switches import fit_switches

__all__ = [
    "PDMP_KIND",
    "SINGLE_KIND",
    "TURN_ONSET",
    "TURN_STEP",
    "VALVE_DMP_PHASES",
    "training_jobs",
    "fit_valve_frame",
    "fit_valve_skills",
    "group_by_regime",
    "valve_segment",
]

#: model kind of the regime-blended valve skill (the p-DMP, :class:`~cogskills.skills.ParametricDMP`)
PDMP_KIND = "pdmp"
#: model kind of the single-strategy baseline (one DMP from calm demonstrations)
SINGLE_KIND = "dmp"
#: phases of the valve task synthesised by DMPs (manipulation is the turning controller)
VALVE_DMP_PHASES = ("approach", "reach")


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


def _dmp_metrics(dmp: AttractorDMP, slices: Sequence[Demonstration]) -> DMPFit:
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
    return DMPFit(
        n_demos=len(slices),
        rollout_rmse_median=float(np.median(errs)),
        final_error_median=float(np.median(finals)),
        duration_mean=float(np.mean([s.duration for s in slices])),
    )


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


def reach_start(d: Demonstration) -> int:
    """Index of a demonstration's first sample out of the approach (its reach starts there).

    Raises
    ------
    ValidationError
        When the demonstration has no per-sample phase or never leaves the approach.
    """
    if d.phase is None:
        raise ValidationError("this demonstration has no per-sample phase; pass phase=... when creating it")
    out_of_approach = np.flatnonzero(np.asarray(d.phase) != "approach")
    if out_of_approach.size == 0:
        raise ValidationError("the demonstration never leaves the approach")
    return int(out_of_approach[0])


def valve_segment(d: Demonstration, phase: str) -> Demonstration:
    """The approach or the reach of a valve demonstration as one contiguous movement.

    The per-sample labels come from a noisy distance and flicker near their
    thresholds (and the retreat after the turn passes them again), so the
    movement of a DMP phase is cut at two events instead:

    * the approach runs from the start to the first sample not labelled approach;
    * the reach runs from there to the onset of the turn: the first sample where the
      tool's roll (``EE_ROLL``) has left its value at the reach's start by
      ``TURN_ONSET``, traced back while the roll still moved by more than
      ``TURN_STEP`` a sample.  The reach so ends where the tool met the bar
      (the pilot turns as soon as the F/T sensor feels the contact).

    Raises
    ------
    ValidationError
        When the demonstration has no labels, never leaves the approach, or the
        segment has fewer than 3 samples.
    """
    PHASES.check(phase)
    i_r = reach_start(d)
    lab = np.asarray(d.phase)
    if phase == "approach":
        lo, hi = 0, i_r + 1
    elif phase == "reach":
        roll = np.unwrap(d.x[:, EE_ROLL]) if d.n_dofs > EE_ROLL else np.zeros(d.n_samples)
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
        Per phase: the p-DMP (its metrics per group), then the single-strategy DMP; each
        model's metrics also hold the valve frame fitted from the same demonstrations
        (:func:`fit_valve_frame`, key ``"valve_frame"``) when they recorded their contact.
    """
    use = [i for i, d in enumerate(demos) if succeeded(d) and d.action == "valve-turn"]
    if not use:
        return []
    groups = group_by_regime([demos[i] for i in use])
    groups = {lv: [use[k] for k in idx] for lv, idx in groups.items()}
    levels = [lv for lv in ("none", "moderate", "high") if lv in groups and (pdmp_levels is None or lv in pdmp_levels)]
    d0 = demos[use[0]]
    # the switches the skill uses (the contact that ends the reach, the distance that starts it),
    # fitted once from every successful demonstration and stored with each valve DMP
    switches = fit_switches([demos[i] for i in use])
    out: list[FittedModel] = []
    for phase in VALVE_DMP_PHASES:
        key = Context(d0.action, d0.object, d0.grasp, phase)
        sliced = {lv: _phase_slices(demos, ids, groups[lv], phase) for lv in groups}
        labels = [lv for lv in levels if sliced[lv][0]]
        if labels:
            sl = [d for lv in labels for d in sliced[lv][0]]
            gl = [lv for lv in labels for _ in sliced[lv][0]]
            pd = ParametricDMP(dmp=AttractorDMP(n_gaussians=n_gaussians)).fit(sl, groups=gl)
            grp_ids = [sliced[lv][1] for lv in labels]
            per: dict[str, DMPFit] = {lv: _dmp_metrics(dmp, sliced[lv][0]) for lv, dmp in zip(labels, pd.dmps_)}
            out.append(
                FittedModel(
                    pd,
                    PDMP_KIND,
                    key=key,
                    fitted_from=tuple(i for g in grp_ids for i in g),
                    metrics=ValveMetrics(
                        groups=per,
                        levels=tuple(pd.groups_),
                        regimes=tuple(tuple(float(v) for v in r) for r in pd.params_),
                        switches=switches,
                    ).to_json(),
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
                        metrics=ValveMetrics(
                            level=single_level, fit=_dmp_metrics(dmp, slices), switches=switches
                        ).to_json(),
                    )
                )
    _add_valve_frame(out, [demos[i] for i in use])
    return out


def training_jobs(
    demos: Sequence[Demonstration],
    ids: Sequence[int],
    *,
    random_state: int = 0,
    n_gaussians: int = 15,
    skipped: list[str],
) -> list[FitJob]:
    """The valve task's training jobs: the leaf GMMs of its cells, then the valve DMPs.

    Parameters
    ----------
    demos, ids : every demonstration of the memory and its id
    random_state : seed of every EM initialisation
    n_gaussians : attractors per valve DMP
    skipped : list of str, filled with the leaves that could not be fitted
    """
    jobs = leaf_jobs(demos, ids, ("valve-turn",), random_state=random_state, skipped=skipped)
    valve = [i for i, d in enumerate(demos) if d.action == "valve-turn"]
    if valve:
        jobs.append(
            (
                "valve dmps",
                lambda: fit_valve_skills([demos[i] for i in valve], [ids[i] for i in valve], n_gaussians=n_gaussians),
            )
        )
    return jobs


# --------------------------------------------------------------------------------------------
# The valve frame fitted from the demonstrations (ValveFrameFit, stored beside each DMP's fit)
# --------------------------------------------------------------------------------------------


def fit_valve_frame(demos: Sequence[Demonstration]) -> ValveFrameFit | None:
    """The valve frame relative to the detected target, from the demonstrations' contacts.

    Each demonstration that recorded its first contact (``meta["contact_in_target"]``, the
    tool tip in the frame of the detected target then, and ``meta["contact_in_valve"]``,
    the same tip in the valve frame the demonstration was recorded in) gives one offset,
    their difference; the fit is the per-axis median (robust to a demonstration whose
    detection was an outlier) and the median contact depth.

    Parameters
    ----------
    demos : sequence of Demonstration
        Valve demonstrations (successful ones, as the trainer uses).

    Returns
    -------
    ValveFrameFit or None
        None when no demonstration recorded its contact (older recordings).
    """
    offs, depths = [], []
    for d in demos:
        a, b = d.meta.get("contact_in_target"), d.meta.get("contact_in_valve")
        if a is None or b is None:
            continue
        a_, b_ = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
        if a_.shape != (3,) or b_.shape != (3,) or not (np.all(np.isfinite(a_)) and np.all(np.isfinite(b_))):
            continue
        offs.append(a_ - b_)
        depths.append(float(b_[0]))
    if not offs:
        return None
    med = np.median(np.array(offs), axis=0)
    return ValveFrameFit((float(med[0]), float(med[1]), float(med[2])), float(np.median(depths)), len(offs))


def _add_valve_frame(models: Sequence[FittedModel], demos: Sequence[Demonstration]) -> None:
    """Store the fitted valve frame in each model's metrics (nothing when none could be fitted)."""
    frame = fit_valve_frame(demos)
    if frame is None:
        return
    for fm in models:
        fm.metrics = {**(fm.metrics or {}), VALVE_FRAME_KEY: frame.to_json()}
