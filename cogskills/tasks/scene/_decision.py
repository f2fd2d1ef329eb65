r"""The robot's grasp decision in an open scene, learned from the teacher's choices.

The mission names the goal's kind only; which grasp to take depends on the
scene around the goal.  Per candidate grasp the robot measures, from its own
tracks, what keeps a stance free (:func:`scene_features`), and a small
Bayesian network learned from the demonstrations turns those measurements into
:math:`P(G \mid A, O, f)` (:class:`GraspDecider`), the scene counterpart of
Santos et al.'s :math:`P(G \mid A, O)`.

Features per grasp
------------------
Each candidate stance comes from the learned approach (:class:`StanceModel`:
per symmetric goal heading and side); a grasp's features are those of its
best stance: of the stances :data:`FREE` m clear (``min(hull_clearance,
arm_clearance)``) the one nearest the vehicle, as the teacher takes its free
stance nearest the start, else the freest.
Another track ``(pose4, extent)`` is taken as the segment of its measured
longer side along its heading, its height the measured one (the detector's
``extent`` is ``(height, longer side)``; its width is not measured).

``hull_clearance``
    Horizontal distance (m) from the vehicle's hull footprint at the stance to
    the nearest track taller than the hull's clearance above the seabed there
    (a front push: the hull at the stance and at the push's end, the vehicle
    following the goal :data:`PUSH_TRAVEL` m along the push).
``arm_clearance``
    Distance (m) from the arm's corridor (the segment from the slew axis at the
    stance to the goal's centre; a push: to where the push leaves it,
    :data:`PUSH_TRAVEL` m on) to the nearest track taller than the arm
    there: above the hull's clearance when the vehicle hovers over the goal's
    top (the arm reaches down onto it), any track otherwise (it sweeps near the
    seabed).
``under_margin``
    The hull's clearance above the seabed at the stance less the height of the
    tallest track under the hull (the clearance itself when none is).
``along``
    :math:`|\cos|` of the angle between the stance's approach and the goal's
    detected heading (its long side): 1 when the jaw closes across the short side.
``distance``
    Horizontal distance (m) from the vehicle to the stance.
``sight``
    How far (m) the line of sight from the vehicle's camera at the stance to the
    goal's centre passes above the tops of the tracks it crosses (their footprint
    segments widened by half their length, at most :data:`SIGHT_HALF_WIDTH`), the least over them (:func:`sight_margin`):
    below zero a track stands between the camera and the goal, which the arm's
    reach then works without sight of.

Distances are capped at :data:`CLEAR` (nothing near).  The seabed is taken at
the goal's centre less half its measured height.

Of a grasp's candidate stances, those :data:`SIGHT_FREE` m clear from which the
camera sees the goal (``sight`` > 0) come first; then the rule above.

Network
-------
A discrete Bayesian network (pgmpy) in the spirit of
Santos et al.'s :math:`P(G \mid A, O)`:

.. math::

    P(G \mid A, O, f) = \sum_{x} P(G \mid A, O, x) \prod_{a g} P(x_{a g} \mid F_{a g}(f)),

with, per action :math:`a` and grasp :math:`g`, the admissibility node
:math:`X_{a g}` (the teacher admits :math:`g`, ``meta["admissible"]``, and the
robot has an approach to it) over the bins :math:`F_{a g}` of the grasp's
features (cut points learned from the teacher's admissibility by a greedy
BIC-scored joint discretisation, ``learn_cuts``; ``"none"``
when nothing was measured), and the choice :math:`G` over :math:`A`, :math:`O`
and every :math:`X`: the teacher takes the first admissible grasp in its
order of preference, which this CPD holds (:attr:`GraspDecider.order_`).
Every CPD is a Dirichlet estimate from the records with pseudo count
:math:`\alpha` = ``prior_count`` per cell, except where the structure rules a
state out: a grasp without an approach is not admissible, and the teacher
chooses an admissible grasp (the choice's pseudo counts go to the admissible
grasps, shared as the choices pooled over the objects).  The query is pgmpy's
variable elimination; without features it is the prior :math:`P(G \mid A, O)`.
A memory's outcome record of the grasps' cells weights the posterior by their
expected success (:meth:`GraspDecider.posterior`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.execution import Track
from cogskills.validation import ValidationError, check_array

from ._footprints import check_track, rect, rect_segment, segment, segment_distance
from ._grasp_network import GraspNetwork, fit_network
from ._stance import StanceModel, StancePath

__all__ = [
    "CLEAR",
    "FEATURES",
    "FREE",
    "PUSH_TRAVEL",
    "DecisionRecord",
    "GraspDecider",
    "SceneView",
    "VehicleGeometry",
    "scene_features",
    "stance_for",
]

#: a distance feature with nothing near, m
CLEAR = 3.0
#: how far a push moves the goal along the mission's direction, m (the mission asks at least this)
PUSH_TRAVEL = 0.2
#: a stance this far from every blocker is free: of the free stances the nearest is taken, m
FREE = 0.5
#: a stance this clear from which the camera sees the goal beats every stance it does not see it from, m
SIGHT_FREE = 0.25
#: the most a track's footprint segment is widened by (each side) when the line of sight crosses
#: it, m: the detector measures a body's height and longer side, not its width, so a track is
#: taken as wide as it is long up to this
SIGHT_HALF_WIDTH = 0.15
#: every feature :func:`scene_features` measures
FEATURES = ("hull_clearance", "arm_clearance", "under_margin", "along", "distance", "sight")
#: the features the decider's admissibility models use by default
DEFAULT_FEATURES = ("hull_clearance", "arm_clearance", "under_margin")


@dataclass(frozen=True)
class VehicleGeometry:
    """The robot's own geometry the features need: ``hull`` (length, width, height) of its
    collision box (m), ``slew_axis`` the arm's slew axis and ``camera`` the mount of the camera
    that sees the scene, in the vehicle frame (m), ``shoulder`` the elevation joint's offset from
    the slew axis along the arm (m), ``min_reach`` the least distance from the elevation joint
    the tip can be held at, its elbow short of its limit (m), and ``max_reach`` the farthest,
    its elbow still bent (m; straight, the arm's 0.35 m upper arm and 0.46 m forearm reach
    0.81 m)."""

    hull: tuple[float, float, float] = (1.5, 1.0, 1.0)
    slew_axis: tuple[float, float, float] = (0.80, 0.0, -0.30)
    camera: tuple[float, float, float] = (0.55, 0.0, -0.55)
    shoulder: float = 0.10
    min_reach: float = 0.56
    max_reach: float = 0.80

    def __post_init__(self) -> None:
        if len(self.hull) != 3 or not all(math.isfinite(v) and v > 0 for v in self.hull):
            raise ValidationError(f"VehicleGeometry.hull must be 3 sizes > 0 m, got {self.hull!r}")
        if len(self.slew_axis) != 3 or not all(math.isfinite(v) for v in self.slew_axis):
            raise ValidationError(f"VehicleGeometry.slew_axis must be 3 finite numbers (m), got {self.slew_axis!r}")
        if len(self.camera) != 3 or not all(math.isfinite(v) for v in self.camera):
            raise ValidationError(f"VehicleGeometry.camera must be 3 finite numbers (m), got {self.camera!r}")
        for name in ("shoulder", "min_reach", "max_reach"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValidationError(f"VehicleGeometry.{name} must be a distance >= 0 m, got {v!r}")
        if self.max_reach <= self.min_reach:
            raise ValidationError(
                f"VehicleGeometry.max_reach ({self.max_reach!r} m) must exceed min_reach ({self.min_reach!r} m)"
            )


@dataclass(frozen=True)
class SceneView:
    """What the robot senses of a scene when it decides: the goal's ``goal_pose4 (4,)`` and
    ``goal_extent (2,)`` (height, longer side), the ``others`` tracks as ``(pose4 (4,), extent
    (2,))`` pairs, the vehicle's ``vehicle_pose4 (4,)`` and a push's ``direction (2,)`` (None for
    a pick-up); navigation frame."""

    goal_pose4: NDArray[np.float64]
    goal_extent: NDArray[np.float64]
    others: tuple[tuple[NDArray[np.float64], NDArray[np.float64]], ...]
    vehicle_pose4: NDArray[np.float64]
    direction: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        for name, shape in (("goal_pose4", (4,)), ("goal_extent", (2,)), ("vehicle_pose4", (4,))):
            arr = check_array(f"SceneView.{name}", getattr(self, name))
            if arr.shape != shape:
                raise ValidationError(f"SceneView.{name} must have shape {shape}, got {arr.shape}")
            object.__setattr__(self, name, arr)
        tracks = tuple(check_track(f"SceneView.others[{k}]", p, e) for k, (p, e) in enumerate(self.others))
        object.__setattr__(self, "others", tracks)
        if self.direction is not None:
            d = check_array("SceneView.direction", self.direction)
            if d.shape != (2,) or float(np.hypot(*d)) < 1e-9:
                raise ValidationError(f"SceneView.direction must be a non-zero (2,) vector or None, got {d.tolist()}")
            object.__setattr__(self, "direction", d)

    @classmethod
    def from_tracks(
        cls,
        goal: Track,
        others: Iterable[Track],
        vehicle_pose4: ArrayLike,
        direction: ArrayLike | None = None,
    ) -> SceneView:
        """The view from the robot's tracks (:class:`~cogskills.execution.Track`: ``state``
        (x, y, z, yaw) and ``extent`` (height, longer side)).  Another track without a measured
        extent is taken as a point :data:`CLEAR` m tall (it blocks whatever passes over it).

        Raises
        ------
        ValidationError
            When the goal's track has no measured extent (its height places the seabed).
        """
        ext = goal.extent
        if ext is None:
            raise ValidationError("SceneView.from_tracks: the goal's track has no measured extent yet; wait for one")
        rest = tuple(
            (t.state, np.array([CLEAR, 0.0]) if t.extent is None else np.asarray(t.extent, float)[:2]) for t in others
        )
        d = None if direction is None else np.asarray(direction, float)
        return cls(goal.state, np.asarray(ext, float)[:2], rest, np.asarray(vehicle_pose4, float), d)


@dataclass(frozen=True)
class DecisionRecord:
    """One teacher's choice: ``grasp`` for ``action`` on ``object`` with the per-grasp
    ``features`` the robot measured, and the grasps the teacher found ``admissible``
    (None: not recorded)."""

    action: str
    object: str
    features: Mapping[str, Mapping[str, float]]
    grasp: str
    admissible: tuple[str, ...] | None = field(default=None)


def sight_margin(
    camera: ArrayLike,
    aim: ArrayLike,
    others: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]],
    *,
    half_width: float = SIGHT_HALF_WIDTH,
    samples: int = 48,
) -> float:
    r"""How far (m) the line of sight from ``camera (3,)`` to ``aim (3,)`` passes above the tracks
    it crosses; :data:`CLEAR` when it crosses none.

    A track ``(pose4, extent)`` stands from its centre less half its height up to its top,
    on the segment of its longer side widened by half that side, at most ``half_width``.  The line is sampled at
    ``samples`` points :math:`c + t (a - c)`, :math:`t \in (0, 1)`; a sample within the
    widened segment counts :math:`z(t) - z_{top}`, and the least count is the margin (below
    zero: the track hides ``aim``).  :math:`O(n \cdot` ``samples``:math:`)` for ``n`` tracks.
    """
    c, a = np.asarray(camera, float), np.asarray(aim, float)
    t = (np.arange(samples) + 0.5) / samples
    line = c[None, :] + t[:, None] * (a - c)[None, :]
    out = CLEAR
    for pose, ext in others:
        (x0, y0), (x1, y1) = segment(pose, ext)
        d = np.array([x1 - x0, y1 - y0])
        n = float(d @ d)
        rel = line[:, :2] - [x0, y0]
        u = np.clip(rel @ d / n, 0.0, 1.0) if n > 0 else np.zeros(samples)
        near = np.hypot(*(rel - u[:, None] * d).T) <= min(float(ext[1]) / 2, half_width)
        if near.any():
            top = float(pose[2]) + float(ext[0]) / 2
            out = min(out, float(np.min(line[near, 2] - top)))
    return float(out)


def _stance_features(
    path: StancePath,
    goal: NDArray[np.float64],
    seabed: float,
    tops: float,
    others: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    vehicle: NDArray[np.float64],
    geom: VehicleGeometry,
) -> dict[str, float]:
    st = path.stance
    length, width, height = geom.hull
    clearance = float(st[2] - height / 2 - seabed)
    hulls = [rect(st[:2], float(st[3]), length, width)]
    c, s = math.cos(st[3]), math.sin(st[3])
    ax, ay = geom.slew_axis[0], geom.slew_axis[1]
    slew = (float(st[0]) + c * ax - s * ay, float(st[1]) + s * ax + c * ay)
    centre = (float(goal[0]), float(goal[1]))
    end = centre
    if path.action == "push":  # the arm pushes the goal PUSH_TRAVEL along the push frame's heading
        push = PUSH_TRAVEL * np.array([math.cos(path.frame[3]), math.sin(path.frame[3])])
        end = (centre[0] + float(push[0]), centre[1] + float(push[1]))
        if path.grasp == "front":  # the vehicle follows the goal: its hull at the push's end too
            hulls.append(rect(st[:2] + push, float(st[3]), length, width))
    arm_over = clearance if clearance > tops else 0.0  # the arm reaches down onto the goal from above it
    hull_d, arm_d, under = CLEAR, CLEAR, clearance
    for pose, ext in others:
        a, b = segment(pose, ext)
        h = float(ext[0])
        dh = min(rect_segment(hull, a, b) for hull in hulls)
        if h > clearance:
            hull_d = min(hull_d, dh)
        if dh <= 0.0:
            under = min(under, clearance - h)
        if h > arm_over:
            arm_d = min(arm_d, segment_distance(slew, end, a, b))
    ang = float(path.frame[3] - goal[3])
    cx, cy, cz = geom.camera
    cam = (float(st[0]) + c * cx - s * cy, float(st[1]) + s * cx + c * cy, float(st[2]) + cz)
    return {
        "hull_clearance": float(hull_d),
        "arm_clearance": float(arm_d),
        "under_margin": float(under),
        "along": abs(math.cos(ang)),
        "distance": float(np.linalg.norm(st[:2] - vehicle[:2])),
        "sight": sight_margin(cam, goal[:3], others),
    }


def stance_clearance(features: Mapping[str, float]) -> float:
    """How free a stance is: its hull's and its arm's clearance, the lesser, counted up to :data:`FREE`, m."""
    return min(float(features["hull_clearance"]), float(features["arm_clearance"]), FREE)


def better_stance(here: Mapping[str, float], best: Mapping[str, float], gain: float) -> bool:
    """Whether the candidate stance of features ``best`` is worth flying to instead of the planned
    one of features ``here``: it is ``gain`` m freer (:func:`stance_clearance`), or the camera
    does not see the goal from the planned one (``sight`` <= 0) and does from ``best``, which
    is :data:`SIGHT_FREE` m clear."""
    if float(here["sight"]) <= 0.0 < float(best["sight"]) and stance_clearance(best) >= SIGHT_FREE:
        return True
    return stance_clearance(best) >= stance_clearance(here) + gain


def freest_stance(
    paths: Iterable[StancePath],
    goal: NDArray[np.float64],
    seabed: float,
    tops: float,
    others: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    vehicle: NDArray[np.float64],
    geom: VehicleGeometry,
    admit: Callable[[StancePath, Mapping[str, float]], bool] | None = None,
) -> dict[str, float] | None:
    """The features of the best of the candidate stances ``paths`` (:func:`scene_features`' rule:
    those :data:`SIGHT_FREE` m clear that see the goal first; then of those :data:`FREE` m
    clear the nearest, else the freest; the first of equals), with its ``side`` and
    ``heading``; only the stances ``admit(path, features)`` accepts compete (None: none did)."""
    best: tuple[float, float, float] | None = None
    out: dict[str, float] | None = None
    for p in paths:
        f = _stance_features(p, goal, seabed, tops, others, vehicle, geom)
        if admit is not None and not admit(p, f):
            continue
        f["side"], f["heading"] = float(p.side), float(p.frame[3])
        clear = stance_clearance(f)
        key = (float(clear >= SIGHT_FREE and f["sight"] > 0.0), clear, -f["distance"])
        if best is None or key > best:
            best, out = key, f
    return out


def scene_features(
    action: str,
    obj: str,
    goal_pose4: ArrayLike,
    goal_extent: ArrayLike,
    others: Sequence[tuple[ArrayLike, ArrayLike]],
    vehicle_pose4: ArrayLike,
    stance_model: StanceModel,
    *,
    direction: ArrayLike | None = None,
    grasps: Sequence[str] | None = None,
    geometry: VehicleGeometry | None = None,
) -> dict[str, dict[str, float]]:
    """Robot-side features per candidate grasp (module docstring).

    Parameters
    ----------
    action, obj : str
        The mission's action and the goal's kind.
    goal_pose4 : array-like, shape (4,)
        The goal's tracked ``(x, y, z, yaw)``, navigation frame.
    goal_extent : array-like, shape (2,)
        Its measured ``(height, longer side)``, m.
    others : sequence of (pose4 (4,), extent (2,))
        Every other track (objects and obstacles), navigation frame.
    vehicle_pose4 : array-like, shape (4,)
        The vehicle's ``(x, y, z, yaw)``, navigation frame.
    stance_model : StanceModel
        The learned approaches (their stances are the candidates).
    direction : array-like, shape (2,), optional
        A push's direction (required for a push).
    grasps : sequence of str, optional
        The grasps to measure; by default every one the model has a cell of for ``action``
        (falling back to another object's cell, :meth:`StanceModel.nearest_cell`).
    geometry : VehicleGeometry, optional

    Returns
    -------
    dict
        ``grasp -> {feature -> value}`` (:data:`FEATURES`), plus ``"side"`` and ``"heading"``
        of the best stance; a grasp without any learned cell is left out.
    """
    goal = check_array("goal_pose4", goal_pose4)
    ext = check_array("goal_extent", goal_extent)
    veh = check_array("vehicle_pose4", vehicle_pose4)
    if goal.shape != (4,) or veh.shape != (4,) or ext.shape != (2,):
        raise ValidationError(
            "scene_features: goal_pose4 and vehicle_pose4 must have shape (4,) and goal_extent (2,) "
            f"(height, longer side), got {goal.shape}, {veh.shape}, {ext.shape}"
        )
    tracks = [check_track(f"others[{k}]", p, e) for k, (p, e) in enumerate(others)]
    geom = geometry or VehicleGeometry()
    seabed, tops = float(goal[2] - ext[0] / 2), float(ext[0])
    if grasps is None:
        grasps = sorted({k[2] for k in stance_model.cells() if k[0] == action})
    out: dict[str, dict[str, float]] = {}
    for g in grasps:
        cell = stance_model.nearest_cell(action, obj, g)
        if cell is None:
            continue
        paths = stance_model.candidates(action, cell[1], g, goal, direction=direction)
        f = freest_stance(paths, goal, seabed, tops, tracks, veh, geom)
        if f is not None:
            out[g] = f
    return out


def stance_for(
    action: str,
    obj: str,
    grasp: str,
    feats: Mapping[str, Mapping[str, float]],
    goal_pose4: ArrayLike,
    stance_model: StanceModel,
    *,
    direction: ArrayLike | None = None,
    start_pose4: ArrayLike | None = None,
) -> StancePath | None:
    """The approach to fly for ``grasp``: its best stance as :func:`scene_features` measured it
    (its ``heading`` and ``side`` in ``feats[grasp]``), from the learned cell or the nearest one
    (:meth:`StanceModel.nearest_cell`); None when ``feats`` has no entry for ``grasp`` or no cell
    of that grasp was learned.  ``goal_pose4``, ``direction`` and ``start_pose4`` as for
    :meth:`StanceModel.path`."""
    f = feats.get(grasp)
    cell = stance_model.nearest_cell(action, obj, grasp)
    if f is None or cell is None:
        return None
    frame = check_array("goal_pose4", goal_pose4).copy()
    if frame.shape != (4,):
        raise ValidationError(f"goal_pose4 must be a pose (x, y, z, yaw) of shape (4,), got shape {frame.shape}")
    frame[3] = float(f["heading"])
    return stance_model.path(
        action, cell[1], grasp, frame, direction=direction, side=float(f["side"]), start_pose4=start_pose4
    )


# ------------------------------------------------------------------ the network
class GraspDecider:
    """:math:`P(G \\mid A, O, f)` learned from the teacher's choices (module docstring).

    Parameters
    ----------
    features : sequence of str, default=("hull_clearance", "arm_clearance", "under_margin")
        The per-grasp features the network reads (one node each per grasp).
    prior_count : float, default=0.5
        :math:`\\alpha`: the Dirichlet pseudo count of every CPD cell.
    max_bins : int, default=4
        At most this many bins per feature node (learned from the teacher's admissibility, see the module docstring).
    l2, prior_weight : optional
        Deprecated, ignored: the parameters of the former logistic admissibility models.

    Attributes
    ----------
    network_ : object
        The fitted network (its CPD tables ``cpds``, its bins ``cuts``).
    prior_ : dict
        ``(action, object) -> {grasp -> probability}``: :math:`P(G \\mid A, O)` of the network.
    order_ : dict
        ``(action, object) -> grasps`` in the teacher's order of preference the ``G`` CPD holds.
    grasps_ : dict
        ``action -> grasps`` seen for it.
    """

    def __init__(
        self,
        *,
        features: Sequence[str] = DEFAULT_FEATURES,
        prior_count: float = 0.5,
        max_bins: int = 4,
        l2: float | None = None,
        prior_weight: float | None = None,
    ) -> None:
        self.features = features
        self.prior_count = prior_count
        self.max_bins = max_bins
        self.l2 = l2
        self.prior_weight = prior_weight

    def _check(self) -> None:
        feats = tuple(self.features)
        if not feats or any(f not in FEATURES for f in feats) or len(set(feats)) != len(feats):
            raise ValidationError(f"GraspDecider.features must be distinct names from {FEATURES}, got {feats!r}")
        v = self.prior_count
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValidationError(f"GraspDecider.prior_count must be a number > 0, got {v!r}")
        b = self.max_bins
        if not (isinstance(b, int) and not isinstance(b, bool) and 1 <= b <= 16):
            raise ValidationError(f"GraspDecider.max_bins must be an integer in [1, 16], got {b!r}")
        for name in ("l2", "prior_weight"):
            if getattr(self, name) is not None:
                warnings.warn(
                    f"GraspDecider.{name} is ignored: the decision is a discrete Bayesian network "
                    "(set prior_count and max_bins instead)",
                    DeprecationWarning,
                    stacklevel=3,
                )

    def fit(self, records: Iterable[DecisionRecord]) -> GraspDecider:
        """Learn the bins and the CPDs from the teacher's choices.

        Raises
        ------
        ValidationError
            When there is no record, or a record's grasp has no features while others do.
        """
        self._check()
        recs = list(records)
        if not recs:
            raise ValidationError("GraspDecider.fit needs at least one DecisionRecord")
        for r in recs:
            if r.features and r.grasp not in r.features:
                raise ValidationError(f"DecisionRecord: the chosen grasp {r.grasp!r} has no features")
        self.grasps_: dict[str, tuple[str, ...]] = {}
        for r in recs:
            self.grasps_[r.action] = tuple(sorted({*self.grasps_.get(r.action, ()), r.grasp, *(r.admissible or ())}))
        self.network_ = fit_network(recs, self.grasps_, tuple(self.features), float(self.prior_count), self.max_bins)
        self._derive()
        return self

    def _derive(self) -> None:
        net = self.network_
        self.prior_ = {}
        self.order_ = {}
        for a in net.cpds["A"].states:
            for o in net.cpds["O"].states:
                self.prior_[(a, o)] = self._restrict(a, net.query({"A": a, "O": o}))
                self.order_[(a, o)] = net.order(a, o, self.grasps_.get(a, ()))

    def _restrict(self, action: str, p: Mapping[str, float]) -> dict[str, float]:
        gs = self.grasps_[action]
        tot = sum(p.get(g, 0.0) for g in gs)
        if tot <= 0.0:
            return {g: 1.0 / len(gs) for g in gs}
        return {g: p.get(g, 0.0) / tot for g in gs}

    def _fitted(self) -> None:
        if not hasattr(self, "network_"):
            raise ValidationError("GraspDecider is not fitted: call fit(records) or from_json first")

    def _seen(self, action: str) -> None:
        if action not in self.grasps_:
            raise ValidationError(f"GraspDecider: no demonstration of {action!r}; seen: {sorted(self.grasps_)}")

    def prior(self, action: str, obj: str) -> dict[str, float]:
        """:math:`P(G \\mid A, O)`; uniform over the action's grasps for an unseen object.

        Raises
        ------
        ValidationError
            When the action was never demonstrated.
        """
        self._fitted()
        if (action, obj) in self.prior_:
            return dict(self.prior_[(action, obj)])
        self._seen(action)
        gs = self.grasps_[action]
        return {g: 1.0 / len(gs) for g in gs}

    def admissibility(self, action: str, feats: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
        """:math:`P(X_g \\mid A, f_g)` per grasp with features and a node in the network."""
        self._fitted()
        self._seen(action)
        return self.network_.admissibility(action, feats)

    def posterior(
        self,
        action: str,
        obj: str,
        feats: Mapping[str, Mapping[str, float]] | None = None,
        *,
        outcomes: Mapping[str, tuple[int, int]] | None = None,
    ) -> dict[str, float]:
        """:math:`P(G \\mid A, O, f)` over the action's grasps (the prior when ``feats`` is None).

        A grasp without features (no learned approach) is evidence ``"none"`` on its feature
        nodes, which the network learned as not admissible.  With ``outcomes`` (per grasp the
        memory's ``(successes, failures)`` of its cell) each grasp's probability is weighted by
        its cell's expected success :math:`(s + 1) / (s + f + 2)` (a uniform Beta prior) and
        renormalised: a grasp whose cell failed more often is down-weighted.

        Raises
        ------
        ValidationError
            When the action was never demonstrated, or an outcome count is negative.
        """
        self._fitted()
        self._seen(action)
        if feats is None and outcomes is None:
            return self.prior(action, obj)
        net = self.network_
        post = self._restrict(action, net.query(net.evidence(action, obj, feats)))
        if outcomes is None:
            return post
        w = {}
        for g, p in post.items():
            s, f = outcomes.get(g, (0, 0))
            if s < 0 or f < 0:
                raise ValidationError(f"GraspDecider.posterior: outcomes[{g!r}] must be counts >= 0, got {(s, f)}")
            w[g] = p * (s + 1.0) / (s + f + 2.0)
        tot = sum(w.values())
        return {g: v / tot for g, v in w.items()} if tot > 0 else post

    def decide(self, action: str, obj: str, feats: Mapping[str, Mapping[str, float]] | None = None) -> str:
        """The most probable grasp of :meth:`posterior`."""
        post = self.posterior(action, obj, feats)
        return max(post, key=lambda g: post[g])

    # ------------------------------------------------------------------ storage
    def to_json(self) -> dict[str, Any]:
        """The fitted decider as plain JSON data (the network's CPD tables and bins)."""
        self._fitted()
        return {
            "type": "GraspDecider",
            "version": 2,
            "params": {
                "features": list(self.features),
                "prior_count": float(self.prior_count),
                "max_bins": int(self.max_bins),
            },
            "grasps": {a: list(g) for a, g in self.grasps_.items()},
            "network": self.network_.to_json(),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> GraspDecider:
        """A decider from :meth:`to_json`'s data.

        Raises
        ------
        ValidationError
            When the data is not a decider's, or a CPD table's sizes disagree.
        """
        if not isinstance(data, Mapping) or data.get("type") != "GraspDecider" or data.get("version") != 2:
            raise ValidationError(
                "GraspDecider.from_json needs the data of GraspDecider.to_json (type, version 2); "
                "refit scene models saved by an older version (fit_scene_runtime_models)"
            )
        p = dict(data.get("params", {}))
        m = cls(**{**p, "features": tuple(p.get("features", DEFAULT_FEATURES))})
        m._check()
        m.grasps_ = {a: tuple(g) for a, g in data["grasps"].items()}
        m.network_ = GraspNetwork.from_json(data["network"], tuple(m.features))
        m._derive()
        return m

    def __repr__(self) -> str:
        return (
            f"GraspDecider(features={tuple(self.features)!r}, prior_count={self.prior_count}, max_bins={self.max_bins})"
        )
