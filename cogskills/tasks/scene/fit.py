"""The scene models from the teacher's scene demonstrations: the approach and the grasp decision.

:func:`fit_scene_models` learns the :class:`StanceModel` from the vehicle's
recorded flights and the :class:`GraspDecider` from the teacher's choices
(``grasp``, ``meta["admissible"]``) with the features :func:`scene_features`
measures on the robot's view of each scene.  A demonstration records the
goal's track only; the other tracks of its scene come in ``views`` (one
:class:`SceneView` per demonstration), and without them the decider learns the
prior :math:`P(G \\mid A, O)` alone.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from cogskills.data import Demonstration
from cogskills.validation import ValidationError

from ._decision import DecisionRecord, GraspDecider, SceneView, VehicleGeometry, scene_features
from ._stance import StanceModel

__all__ = ["decision_records", "fit_scene_models"]


def decision_records(
    demos: Sequence[Demonstration],
    views: Sequence[SceneView | None],
    stance_model: StanceModel,
    *,
    geometry: VehicleGeometry | None = None,
) -> list[DecisionRecord]:
    """One :class:`DecisionRecord` per demonstration: its grasp, its ``meta["admissible"]`` and
    the features measured on its ``views`` entry (none when that entry is None).

    Raises
    ------
    ValidationError
        When ``views`` and ``demos`` differ in length.
    """
    if len(views) != len(demos):
        raise ValidationError(f"views must hold one SceneView per demonstration: {len(views)} for {len(demos)}")
    out = []
    for d, v in zip(demos, views):
        if d.grasp is None:
            continue
        adm = d.meta.get("admissible")
        feats = (
            {}
            if v is None
            else scene_features(
                d.action,
                d.object,
                v.goal_pose4,
                v.goal_extent,
                v.others,
                v.vehicle_pose4,
                stance_model,
                direction=v.direction,
                geometry=geometry,
            )
        )
        if d.grasp not in feats:
            feats = {}
        out.append(DecisionRecord(d.action, d.object, feats, d.grasp, None if adm is None else tuple(adm)))
    return out


def fit_scene_models(
    demos: Iterable[Demonstration],
    *,
    views: Sequence[SceneView | None] | None = None,
    approach_only: Iterable[Demonstration] = (),
    stance_model: StanceModel | None = None,
    decider: GraspDecider | None = None,
    geometry: VehicleGeometry | None = None,
) -> tuple[StanceModel, GraspDecider]:
    """Fit the approach and the grasp decision from ``record_scene`` demonstrations.

    Parameters
    ----------
    demos : iterable of Demonstration
        Scene demonstrations (``features["vehicle"]``, ``features["object_pose"]``,
        ``meta["admissible"]``, ``meta["side"]``).
    views : sequence of SceneView or None, optional
        The robot's view of each demonstration's scene (aligned with ``demos``); None: the
        decider learns the prior alone.
    approach_only : iterable of Demonstration, optional
        Further demonstrations of the approach alone: grasps the teacher showed without choosing
        them (the approach of every grasp is learned, the decision from its choices only).
    stance_model, decider : optional
        Unfitted models with their parameters (defaults otherwise).
    geometry : VehicleGeometry, optional

    Returns
    -------
    (StanceModel, GraspDecider)
    """
    ds = list(demos)
    stance = (stance_model or StanceModel()).fit([*ds, *approach_only])
    records = decision_records(ds, [None] * len(ds) if views is None else views, stance, geometry=geometry)
    recs = [r for r in records if r.features] if views is not None else records
    if views is not None and not recs:
        raise ValidationError("fit_scene_models: no demonstration's view yields features of its grasp")
    rest = [r for r in records if not r.features]
    dec = (decider or GraspDecider()).fit(recs if recs else rest)
    return stance, dec
