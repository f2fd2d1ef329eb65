r"""What the open-scene runtime learned from the scene demonstrations: kinds, grasps, stances.

Three models, each fitted from the robot-side record of the scene teacher's
demonstrations (``source="expert_scene"``) and each behind the call the
runtime makes of it, so that a richer model with the same call replaces it:

* :class:`ExtentClassifier` (``posterior(features)``): the object posterior of a
  track from its median measured extent, a Gaussian over the log of (height,
  longer side) per object kind fitted on the goal's median extent during each
  demonstrated flight, against a flat density over sizes from 1 cm to 3 m for
  anything else (``"obstacle"``);
* :class:`DemoStanceModel` (``path(action, object, grasp, goal_pose4, ...)``,
  ``tip_offset``): where the vehicle hovered for a grasp, relative to the object (the
  demonstrations' navigation pose at the end of the flight against the object's pose
  in the same frame, mirrored to one side), the height above that stance the flights
  rose to, and where the tip was in the vehicle's frame when the flight ended (the
  arm's descent pose); its :class:`WaypointPath` climbs, flies over the stance, turns
  and comes down.

:class:`SceneModels` keeps them with the learned approach and grasp decision
(:class:`~cogskills.tasks.scene.StanceModel`, :class:`~cogskills.tasks.scene.GraspDecider`,
from :func:`~cogskills.tasks.scene.fit_scene_models`), which the runtime flies and decides by.

Plus :func:`arm_part`, a scene demonstration from the end of its flight on: the arm's
part, which the pick task's recipe fits (its tip path relative to the grasp point).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...data import Demonstration
from ...geometry import rot_z, wrap_angle
from ...validation import ValidationError
from ._turned import turn_demo

__all__ = [
    "OBSTACLE",
    "DemoStanceModel",
    "ExtentClassifier",
    "SceneModels",
    "WaypointPath",
    "arm_part",
    "fit_scene_runtime_models",
]

#: the class of a track that is none of the mission's objects (a rock, a wall, clutter)
OBSTACLE = "obstacle"
#: log-size range of the flat "anything else" density, m
_FLAT = (math.log(0.01), math.log(3.0))
#: a vessel is round: the objects whose heading says nothing of where to stand
_ROUND = ("vessel",)


def _scene_demos(demos: Iterable[Demonstration]) -> list[Demonstration]:
    return [d for d in demos if d.source == "expert_scene" and d.meta.get("flight_end") is not None]


def _flight_phases(demo: Demonstration) -> Demonstration:
    """The demonstration with its approach ending where its flight ended (``meta["flight_end"]``).

    The learned approach ends at the first sample out of the approach; the tip of a top
    grasp comes within the reach's distance while the vehicle still comes down, so by the
    tip's distance alone the flight would end short of the stance.
    """
    k = int(demo.meta["flight_end"])
    phase = np.array(["approach"] * k + ["reach"] * (demo.n_samples - k), dtype="<U12")
    if demo.phase is not None:
        tail = np.asarray(demo.phase)[k:]
        phase[k:] = np.where(tail == "approach", "reach", tail)
    return dataclasses.replace(demo, phase=phase)


def arm_part(demo: Demonstration) -> Demonstration:
    """The demonstration from the end of its flight on (``meta["flight_end"]``), time from 0,
    in its stance frame (turned by the vehicle's heading then, ``turn_demo``).

    Raises
    ------
    ValidationError
        When the demonstration has no flight end (the vehicle never settled at its stance).
    """
    k = demo.meta.get("flight_end")
    if k is None or not 0 <= int(k) < demo.n_samples - 1:
        raise ValidationError(f"the demonstration has no usable meta['flight_end'] ({k!r}); record it anew")
    k = int(k)
    t = np.asarray(demo.t[k:], float)
    psi = float(np.asarray(demo.features["vehicle"], float)[k, 3])  # the heading it hovered at
    return turn_demo(_cut(demo, k, t), psi)


def _cut(demo: Demonstration, k: int, t: NDArray[np.float64]) -> Demonstration:
    return Demonstration(
        t - t[0],
        np.asarray(demo.x[k:], float),
        action=demo.action,
        object=demo.object,
        grasp=demo.grasp,
        dof_names=demo.dof_names,
        angular=demo.angular,
        phase=None if demo.phase is None else np.asarray(demo.phase)[k:],
        features={n: np.asarray(v)[k:] for n, v in demo.features.items()},
        source=demo.source,
        meta={**dict(demo.meta), "flight_end": 0, "flight_cut": k},
    )


@dataclass(frozen=True)
class ExtentClassifier:
    """Object posterior of a track from its median extent (see the module docstring).

    Attributes
    ----------
    means, stds : mapping of str to tuple of 2 float
        Per object kind, the mean and standard deviation of log (height, longer side).
    """

    means: Mapping[str, tuple[float, float]]
    stds: Mapping[str, tuple[float, float]]

    @classmethod
    def fit(cls, demos: Sequence[Demonstration], floor: float = 0.08) -> ExtentClassifier:
        """Fit per ``demo.object`` on one size per demonstration: the median of its finite
        ``extent`` rows during the flight (before ``meta["flight_end"]``; every row without
        one), as a track's median extent is what the survey reads at range (the rows of the
        arm's part, at the hand camera's range and with the jaw in view, read other sizes);
        ``floor`` bounds each log-size's deviation from below."""
        rows: dict[str, list[NDArray[np.float64]]] = {}
        for d in demos:
            e = np.asarray(d.features.get("extent", np.empty((0, 2))), float)
            if e.ndim != 2 or e.shape[1:] != (2,):
                continue
            k = d.meta.get("flight_end")
            e = e[: int(k)] if k is not None else e
            e = e[np.all(np.isfinite(e), axis=1) & np.all(e > 0, axis=1)]
            if e.shape[0]:
                rows.setdefault(d.object, []).append(np.log(np.median(e, axis=0)))
        if not rows:
            raise ValidationError("no demonstration carries a measured extent (feature 'extent'); record scenes first")
        means, stds = {}, {}
        for kind, v in rows.items():
            a = np.vstack(v)
            m = a.mean(axis=0)
            sd = np.maximum(a.std(axis=0) if len(v) > 1 else np.zeros(2), floor)
            means[kind], stds[kind] = (float(m[0]), float(m[1])), (float(sd[0]), float(sd[1]))
        return cls(means, stds)

    def posterior(self, features: Mapping[str, NDArray[np.float64]]) -> dict[str, float]:
        """P(kind | extent) over the fitted kinds and :data:`OBSTACLE`, flat priors; uniform
        when the features hold no finite extent."""
        kinds = [*sorted(self.means), OBSTACLE]
        ext = np.asarray(features.get("extent", np.full(2, np.nan)), float).reshape(-1)
        if ext.size != 2 or not np.all(np.isfinite(ext)) or np.any(ext <= 0):
            return {k: 1.0 / len(kinds) for k in kinds}
        z = np.log(ext)
        ll = []
        for k in kinds[:-1]:
            m, s = np.asarray(self.means[k]), np.asarray(self.stds[k])
            ll.append(float(-0.5 * np.sum(((z - m) / s) ** 2) - np.sum(np.log(s)) - math.log(2 * math.pi)))
        ll.append(-2.0 * math.log(_FLAT[1] - _FLAT[0]))
        a = np.asarray(ll) - max(ll)
        p = np.exp(a) / np.exp(a).sum()
        return {k: float(v) for k, v in zip(kinds, p)}


@dataclass(frozen=True)
class WaypointPath:
    """The vehicle's way to a stance: ``stance`` (4,) ``(x, y, z, yaw)`` and its way-points.

    ``reference(s)`` for ``s`` in [0, 1] is the piecewise-linear interpolation of the
    way-points (the first the vehicle's start) by arc length, yaw counted as ``turn`` metres
    per radian.
    """

    stance: NDArray[np.float64]
    waypoints: NDArray[np.float64]
    turn: float = 1.0

    def _knots(self) -> NDArray[np.float64]:
        w = self.waypoints
        step = np.linalg.norm(np.diff(w[:, :3], axis=0), axis=1) + self.turn * np.abs(wrap_angle(np.diff(w[:, 3])))
        k = np.r_[0.0, np.cumsum(step)]
        return k / k[-1] if k[-1] > 0 else np.linspace(0.0, 1.0, len(k))

    @property
    def length(self) -> float:
        """The way's length, m (yaw at ``turn`` m/rad)."""
        w = self.waypoints
        return float(
            np.sum(np.linalg.norm(np.diff(w[:, :3], axis=0), axis=1))
            + self.turn * np.sum(np.abs(wrap_angle(np.diff(w[:, 3]))))
        )

    def reference(self, s: float) -> NDArray[np.float64]:
        """The way's pose (4,) at fraction ``s`` of its length."""
        knots, w = self._knots(), self.waypoints
        s = min(max(float(s), 0.0), 1.0)
        i = min(int(np.searchsorted(knots, s, side="right")) - 1, len(knots) - 2)
        span = knots[i + 1] - knots[i]
        a = 0.0 if span <= 0 else (s - knots[i]) / span
        p = (1 - a) * w[i, :3] + a * w[i + 1, :3]
        yaw = float(w[i, 3] + a * wrap_angle(float(w[i + 1, 3] - w[i, 3])))
        out: NDArray[np.float64] = np.r_[p, wrap_angle(yaw)]
        return out


@dataclass(frozen=True)
class DemoStanceModel:
    """Stances relative to the object, per (action, object, grasp) (see the module docstring).

    Attributes
    ----------
    cells : mapping of str to dict
        ``"action/object/grasp"`` to ``offset`` (2,: the stance centre from the object's
        centre in the stance's heading frame, port side), ``dz`` (stance height over the
        object's centre, m), ``dyaw`` (stance heading minus the reference heading, port
        side, rad), ``rise`` (the flight's climb over the stance, m), ``tip`` (3,: the tip
        in the vehicle's frame at the end of the flight, port side), ``sided`` (lateral:
        both sides).
    """

    cells: Mapping[str, Mapping[str, Any]]

    @classmethod
    def fit(cls, demos: Sequence[Demonstration]) -> DemoStanceModel:
        """Fit on the successful scene demonstrations with a flight end."""
        acc: dict[str, list[dict[str, Any]]] = {}
        for d in _scene_demos(demos):
            if not d.meta.get("success", False):
                continue
            k = int(d.meta["flight_end"])
            veh = np.asarray(d.features["vehicle"], float)
            obj = np.asarray(d.features["object_pose"], float)
            side = float(d.meta.get("side", 1.0))
            v, o = veh[k], obj[0]  # the object lies still until the arm meets it
            ref = _reference_heading(d.action, d.object, o, d.meta.get("direction"), v)
            r = rot_z(float(v[3]))[:2, :2]
            off = r.T @ (v[:2] - o[:2])
            tip = np.asarray(d.x[k, 4:7], float)
            tip_v = rot_z(float(v[3])).T @ (tip - v[:3])
            m = np.array([1.0, side])
            acc.setdefault(f"{d.action}/{d.object}/{d.grasp}", []).append(
                {
                    "offset": off * m,
                    "dz": float(v[2] - o[2]),
                    "dyaw": side * float(wrap_angle(float(v[3]) - ref)),
                    "rise": float(np.max(veh[:k, 2]) - v[2]) if k > 0 else 0.0,
                    "tip": tip_v * np.array([1.0, side, 1.0]),
                    "side": side,
                }
            )
        cells: dict[str, dict[str, Any]] = {}
        for key, rows in acc.items():
            cells[key] = {
                "offset": [float(x) for x in np.mean([r["offset"] for r in rows], axis=0)],
                "dz": float(np.mean([r["dz"] for r in rows])),
                "dyaw": float(np.angle(np.mean(np.exp(1j * np.array([r["dyaw"] for r in rows]))))),
                "rise": float(np.mean([r["rise"] for r in rows])),
                "tip": [float(x) for x in np.mean([r["tip"] for r in rows], axis=0)],
                "sided": key.endswith("/lateral"),
                "n": len(rows),
            }
        return cls(cells)

    def knows(self, action: str, obj: str, grasp: str) -> bool:
        return f"{action}/{obj}/{grasp}" in self.cells

    def _cell(self, action: str, obj: str, grasp: str) -> Mapping[str, Any]:
        """The cell, or the nearest one (same action and grasp, another object; then any grasp)."""
        key = f"{action}/{obj}/{grasp}"
        if key in self.cells:
            return self.cells[key]
        for k in sorted(self.cells):
            a, _, g = k.split("/")
            if a == action and g == grasp:
                return self.cells[k]
        raise ValidationError(f"no stance learned for {key} (learned: {', '.join(sorted(self.cells)) or 'none'})")

    def stance_at(
        self, action: str, obj: str, grasp: str, goal_pose4: NDArray[np.float64], heading: float, side: float
    ) -> NDArray[np.float64]:
        """The stance ``(x, y, z, yaw)`` (4,) learned for the cell against ``heading`` (the goal
        frame's: the approach of a pick-up, the direction of a push) on ``side``."""
        cell = self._cell(action, obj, grasp)
        g = np.asarray(goal_pose4, float)
        yaw = float(wrap_angle(float(heading) + side * float(cell["dyaw"])))
        off = np.asarray(cell["offset"], float) * np.array([1.0, side])
        xy = g[:2] + rot_z(yaw)[:2, :2] @ off
        out: NDArray[np.float64] = np.r_[xy, g[2] + float(cell["dz"]), yaw]
        return out

    def tip_offset(self, action: str, obj: str, grasp: str, side: float) -> NDArray[np.float64]:
        """The tip's descent position in the vehicle frame (3,), on ``side``."""
        out: NDArray[np.float64] = np.asarray(self._cell(action, obj, grasp)["tip"], float) * np.array([1.0, side, 1.0])
        return out

    def path(
        self,
        action: str,
        obj: str,
        grasp: str,
        goal_pose4: NDArray[np.float64],
        *,
        start: NDArray[np.float64],
        direction: Sequence[float] | None = None,
    ) -> tuple[WaypointPath, float]:
        """The way from ``start`` (4,) to the stance nearest it, and the stance's side (+1 port).

        Candidates: both ends of a box's or a stone's detected heading (its jaw closes
        across the short side either way), the heading from the start for a round object,
        the asked direction for a push; both sides for a lateral grasp.
        """
        cell = self._cell(action, obj, grasp)
        g = np.asarray(goal_pose4, float)
        refs = _candidate_headings(action, obj, g, direction, np.asarray(start, float))
        sides = (1.0, -1.0) if cell["sided"] else (1.0,)
        best: tuple[float, NDArray[np.float64], float] = (math.inf, np.zeros(4), 1.0)
        for ref in refs:
            for side in sides:
                yaw = float(wrap_angle(ref + side * float(cell["dyaw"])))
                off = np.asarray(cell["offset"], float) * np.array([1.0, side])
                xy = g[:2] + rot_z(yaw)[:2, :2] @ off
                st = np.r_[xy, g[2] + float(cell["dz"]), yaw]
                d = float(np.linalg.norm(st[:2] - start[:2]))
                if d < best[0]:
                    best = (d, st, side)
        _, st, side = best
        s0 = np.asarray(start, float)
        z_t = max(float(s0[2]), float(st[2]) + float(cell["rise"]))
        way = st[:2] - s0[:2]
        along = math.atan2(way[1], way[0]) if float(np.linalg.norm(way)) > 0.5 else float(st[3])
        pts = np.array(
            [
                s0,
                [s0[0], s0[1], z_t, along],
                [st[0], st[1], z_t, along],
                [st[0], st[1], z_t, st[3]],
                st,
            ]
        )
        return WaypointPath(st, pts), side


def _reference_heading(
    action: str,
    obj: str,
    obj_pose: NDArray[np.float64],
    direction: Sequence[float] | None,
    vehicle: NDArray[np.float64],
) -> float:
    """The heading a stance is learned against: a push's direction; a round object's bearing
    from the vehicle; else the object's own heading."""
    if action == "push" and direction is not None:
        return math.atan2(float(direction[1]), float(direction[0]))
    if obj in _ROUND:
        d = np.asarray(obj_pose[:2], float) - np.asarray(vehicle[:2], float)
        return math.atan2(float(d[1]), float(d[0]))
    return float(obj_pose[3])


def _candidate_headings(
    action: str, obj: str, goal: NDArray[np.float64], direction: Sequence[float] | None, start: NDArray[np.float64]
) -> list[float]:
    if action == "push":
        if direction is None:
            raise ValidationError("a push's stance needs the mission's direction")
        return [math.atan2(float(direction[1]), float(direction[0]))]
    if obj in _ROUND:
        d = goal[:2] - start[:2]
        return [math.atan2(d[1], d[0])]
    return [float(goal[3]), float(wrap_angle(float(goal[3]) + math.pi))]


@dataclass(frozen=True)
class SceneModels:
    """The open-scene runtime's models, saved as one JSON file.

    Attributes
    ----------
    classifier : ExtentClassifier
        The tracks' kinds.
    stance_model : StanceModel
        The learned approach per (action, object, grasp).
    decider : GraspDecider
        The learned grasp decision.
    tips : DemoStanceModel
        The arm's descent pose per cell (:meth:`DemoStanceModel.tip_offset`).
    track_classifier : TrackClassifier or None
        The tracks' kinds learned from labelled track recordings; the runtime reads it in
        place of ``classifier`` when there is one (:meth:`kinds`).
    """

    classifier: ExtentClassifier
    stance_model: Any
    decider: Any
    tips: DemoStanceModel
    track_classifier: Any = None

    def kinds(self) -> Any:
        """What the runtime classifies the tracks with: the track classifier, else the extent one's posterior."""
        return self.track_classifier if self.track_classifier is not None else self.classifier.posterior

    def to_json(self) -> dict[str, Any]:
        return {
            "classifier": {"means": dict(self.classifier.means), "stds": dict(self.classifier.stds)},
            "stance_model": self.stance_model.to_json(),
            "decider": self.decider.to_json(),
            "tips": {k: dict(v) for k, v in self.tips.cells.items()},
            "track_classifier": None if self.track_classifier is None else self.track_classifier.to_json(),
        }

    @classmethod
    def from_json(cls, js: Mapping[str, Any]) -> SceneModels:
        from ...execution._track_classifier import TrackClassifier
        from ._decision import GraspDecider
        from ._stance import StanceModel

        try:
            c = js["classifier"]
            return cls(
                ExtentClassifier(
                    {k: (float(v[0]), float(v[1])) for k, v in c["means"].items()},
                    {k: (float(v[0]), float(v[1])) for k, v in c["stds"].items()},
                ),
                StanceModel.from_json(js["stance_model"]),
                GraspDecider.from_json(js["decider"]),
                DemoStanceModel(js["tips"]),
                None if js.get("track_classifier") is None else TrackClassifier.from_json(js["track_classifier"]),
            )
        except (KeyError, TypeError, IndexError) as exc:
            raise ValidationError(
                f"not a scene models file (missing {exc}); fit it with fit_scene_runtime_models"
            ) from None

    def save(self, path: str) -> None:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.to_json(), f, indent=1)

    @classmethod
    def load(cls, path: str) -> SceneModels:
        with open(path, encoding="utf-8") as f:
            return cls.from_json(json.load(f))


def fit_scene_runtime_models(
    demos: Sequence[Demonstration], views: Sequence[Any] | None = None, track_classifier: Any = None
) -> SceneModels:
    """The runtime's models from the scene demonstrations (``source="expert_scene"``).

    ``views`` (one :class:`~cogskills.tasks.scene.SceneView` or None per scene demonstration,
    in order) are the scenes as the robot would see them, for the grasp decision's features;
    without them it learns the prior :math:`P(G \\mid A, O)` alone.
    """
    from .fit import fit_scene_models

    scene = _scene_demos(demos)
    if not scene:
        raise ValidationError("no scene demonstration with a flight end; record some with record_scene")
    if views is not None:
        keep = {id(d) for d in scene}
        views = [v for d, v in zip(demos, views) if id(d) in keep]
    stance, decider = fit_scene_models([_flight_phases(d) for d in scene], views=views)
    return SceneModels(ExtentClassifier.fit(scene), stance, decider, DemoStanceModel.fit(scene), track_classifier)
