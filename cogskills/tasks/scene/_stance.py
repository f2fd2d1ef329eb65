r"""The vehicle's approach to a grasp's stance, learned in the goal object's frame.

In an open scene the vehicle flies from wherever it starts to the stance it
hovers at for the chosen grasp.  As the valve approach is learned relative to
the valve (Carrera et al.: the demonstrations are expressed in the target's
frame, so one model serves every target pose), the flight is learned relative
to the goal object: per cell (action, object kind, grasp) a Gaussian mixture
over :math:`(s, x, y, z, \psi)`, with :math:`s \in [0, 1]` the flight's
progress (normalised time) and the vehicle's pose expressed in the *goal
frame*, synthesised by GMR (Santos et al., eqs. 2-10).

Goal frame
----------
Origin at the goal's centre ``(x, y, z)`` (navigation frame), x axis
horizontal at the frame heading :math:`\phi`, z up:

* **pick-up**: :math:`\phi` is the jaw's horizontal approach onto the object.
  A box or a stone is grasped across its short side, so the approach runs along
  its long axis, from either end: the detected heading is ambiguous by
  :math:`\pi`, and both ends are candidate frames (:data:`SYMMETRY`: two
  headings).  A vessel is round: it is approached from eight headings
  :math:`\psi_0 + 2\pi k / 8` around its detected one, each a candidate frame.
  The demonstrations' ``object_pose`` carries exactly this heading (the
  grasp's frame), so the learned offsets are consistent across demonstrations
  whatever end the teacher took;
* **push**: :math:`\phi` is the push direction's heading (the mission's, in
  the navigation frame); the object's own heading does not enter the frame.

A lateral grasp or a push works to one side of the vehicle's axis (``side``
+1: the arm to port).  The vehicle is symmetric about its axis, so a stance of
side -1 is the mirror image of one of side +1 across the frame's x axis
(:math:`y \to -y`, :math:`\psi \to -\psi`): demonstrations of side -1 are
mirrored before the fit, and every cell is learned for side +1.

Reference
---------
:meth:`StancePath.reference` goes from a start :math:`p_0` to the stance
:math:`\bar p`, both in the goal frame:

.. math::

    r(s) = p_0 + w(s) (\bar p - p_0) + \rho(s),
    \qquad w(s) = 10 s^3 - 15 s^4 + 6 s^5,

the minimum-jerk blend from the start to the stance plus the learned residual
:math:`\rho(s)`: per demonstration its flight less its own blend from its
start to its stance (zero at both ends), whose mixture over
:math:`(s, \rho)` GMR synthesises (less its own blend from :math:`\rho(0)` to
:math:`\rho(1)`, which the smoothing leaves near but not at zero).  The
flights start anywhere around the goal, so their poses against progress
spread widely; their residuals (the climb to the transit height, the turns,
the descent) are alike.  The stance
:math:`\bar p` is the demonstrations' mean final pose (goal frame) and
:math:`p_0` the vehicle's start (the demonstrations' mean start when none is
given).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cogskills.data import Demonstration
from cogskills.geometry import wrap_angle
from cogskills.skills import GMMSkill
from cogskills.validation import ValidationError, check_array

__all__ = [
    "SYMMETRY",
    "StanceModel",
    "StancePath",
    "demo_flight",
    "demo_frame",
    "from_goal_frame",
    "to_goal_frame",
]

#: headings under which an object kind looks alike (its candidate goal frames)
SYMMETRY: Mapping[str, int] = {"box": 2, "stone": 2, "vessel": 8}
#: the vehicle has settled at its stance when it stays this close (m, rad) to where the arm starts
_SETTLED = (0.08, 0.08)
_POSE = ("x", "y", "z", "yaw")
#: the jitter a singular input block of a cell's mixture gets (gmr_predict's default)
_GMR_JITTER = 1e-6


# ------------------------------------------------------------------ frames
def _pose4(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = check_array(name, value)
    if arr.shape != (4,):
        raise ValidationError(f"{name} must be a pose (x, y, z, yaw) of shape (4,), got shape {arr.shape}")
    return arr


def _poses(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = check_array(name, value)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValidationError(f"{name} must hold poses (x, y, z, yaw) of shape (n, 4), got shape {arr.shape}")
    return arr


def to_goal_frame(poses: ArrayLike, frame: ArrayLike, side: float = 1.0) -> NDArray[np.float64]:
    """Navigation-frame poses ``(n, 4)`` (or ``(4,)``) in the goal frame ``frame (4,)``.

    ``frame`` is ``(x, y, z, heading)`` of the goal frame (module docstring); ``side`` -1
    mirrors the result across its x axis.  The relative yaw is wrapped to [-pi, pi].
    """
    p, f = _poses("poses", poses), _pose4("frame", frame)
    c, s = math.cos(f[3]), math.sin(f[3])
    d = p[:, :3] - f[:3]
    out = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2], wrap_angle(p[:, 3] - f[3])])
    if side < 0:
        out[:, 1] *= -1.0
        out[:, 3] *= -1.0
    res: NDArray[np.float64] = out if np.ndim(poses) == 2 else out[0]
    return res


def from_goal_frame(poses: ArrayLike, frame: ArrayLike, side: float = 1.0) -> NDArray[np.float64]:
    """Goal-frame poses ``(n, 4)`` (or ``(4,)``) back in the navigation frame (inverse of
    :func:`to_goal_frame`; the yaw is not wrapped, so a continuous path stays continuous)."""
    p, f = _poses("poses", poses).copy(), _pose4("frame", frame)
    if side < 0:
        p[:, 1] *= -1.0
        p[:, 3] *= -1.0
    c, s = math.cos(f[3]), math.sin(f[3])
    out = np.column_stack(
        [f[0] + c * p[:, 0] - s * p[:, 1], f[1] + s * p[:, 0] + c * p[:, 1], f[2] + p[:, 2], f[3] + p[:, 3]]
    )
    res: NDArray[np.float64] = out if np.ndim(poses) == 2 else out[0]
    return res


def _blend(s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Minimum-jerk blend w(s) and dw/ds."""
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


# ------------------------------------------------------------------ demonstrations
def _side(demo: Demonstration) -> float:
    return -1.0 if float(demo.meta.get("side", 1.0)) < 0 else 1.0


def demo_frame(demo: Demonstration) -> NDArray[np.float64]:
    """The goal frame ``(4,)`` of a scene demonstration, navigation frame (module docstring).

    A pick-up's is the goal's recorded pose (``features["object_pose"]``, its heading the
    grasp's frame).  A push's heading is the push direction (``meta["direction"]``, world),
    turned into the navigation frame by the heading error the demonstration shows at its
    stance (its held navigation heading less the stance's recorded heading,
    ``meta["stance"]``).
    """
    if "object_pose" not in demo.features:
        raise ValidationError("a scene demonstration needs features['object_pose'] (n, 4); record it with record_scene")
    goal: NDArray[np.float64] = np.array(demo.features["object_pose"], float)[0]
    if demo.action != "push":
        return goal
    direction, stance = demo.meta.get("direction"), demo.meta.get("stance")
    if direction is None or stance is None:
        raise ValidationError("a push demonstration needs meta['direction'] and meta['stance']")
    held = demo_flight(demo)[-1]
    dyaw = float(wrap_angle(float(held[3]) - float(stance[3])))
    goal[3] = math.atan2(float(direction[1]), float(direction[0])) + dyaw
    return goal


def _settled_index(vehicle: NDArray[np.float64], end: int) -> int:
    """First index from which the vehicle stays settled at ``vehicle[end]`` up to ``end``."""
    d = np.linalg.norm(vehicle[: end + 1, :3] - vehicle[end, :3], axis=1)
    a = np.abs(wrap_angle(vehicle[: end + 1, 3] - vehicle[end, 3]))
    away = np.flatnonzero((d > _SETTLED[0]) | (a > _SETTLED[1]))
    return int(away[-1]) + 1 if away.size else 0


def demo_flight(demo: Demonstration) -> NDArray[np.float64]:
    """The vehicle's flight ``(m, 4)`` of a scene demonstration (navigation frame): from the
    start to the sample where it has settled at its stance (from which it stays within
    ``_SETTLED`` of its pose when the arm leaves its approach), that last sample replaced by
    the median pose it held from there on (the stance)."""
    if "vehicle" not in demo.features:
        raise ValidationError("a scene demonstration needs features['vehicle'] (n, 4); record it with record_scene")
    v = np.asarray(demo.features["vehicle"], float)
    out_of_approach = np.flatnonzero(np.asarray(demo.phase) != "approach") if demo.phase is not None else np.array([])
    end = int(out_of_approach[0]) if out_of_approach.size else v.shape[0] - 1
    k = max(_settled_index(v, end), 1)
    held = v[k : end + 1]
    stance = np.r_[np.median(held[:, :3], axis=0), v[end, 3] + np.median(wrap_angle(held[:, 3] - v[end, 3]))]
    return np.vstack([v[:k], stance])


def _flight_in_goal_frame(demo: Demonstration, samples: int) -> tuple[NDArray[np.float64], float]:
    """The flight resampled at ``samples`` progress values, goal frame (side +1), and its duration."""
    v = demo_flight(demo)
    t = np.asarray(demo.t, float)[: v.shape[0]]
    rel = to_goal_frame(v, demo_frame(demo), _side(demo))
    rel[:, 3] = np.unwrap(rel[:, 3])
    rel[:, 3] -= 2 * math.pi * round(float(rel[-1, 3]) / (2 * math.pi))  # the stance's yaw in [-pi, pi]
    dur = float(t[-1] - t[0])
    s = (t - t[0]) / dur if dur > 0 else np.linspace(0.0, 1.0, t.size)
    q = np.linspace(0.0, 1.0, samples)
    return np.column_stack([np.interp(q, s, rel[:, j]) for j in range(4)]), dur


# ------------------------------------------------------------------ the model
@dataclass(frozen=True)
class _Cell:
    priors: NDArray[np.float64]
    means: NDArray[np.float64]
    covariances: NDArray[np.float64]
    start: NDArray[np.float64]
    stance: NDArray[np.float64]
    spread: NDArray[np.float64]
    duration: float
    n_demos: int

    @cached_property
    def _gmr(self) -> GMMSkill:
        """The mixture conditioned on its progress column once (the regression terms kept):
        the same terms and queries as :func:`~cogskills.skills.gmr_predict`, so the same means."""
        return GMMSkill.from_parameters(self.priors, self.means, self.covariances, ["s"], _POSE, reg_covar=_GMR_JITTER)

    @cached_property
    def ends(self) -> NDArray[np.float64]:
        """The mean at progress 0 and 1 ``(2, 4)``, read-only."""
        out = self.mean(np.array([0.0, 1.0]))
        out.setflags(write=False)
        return out

    def mean(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        """The mixture's mean ``(m, 4)`` at progress ``s (m,)``."""
        out: NDArray[np.float64] = np.asarray(self._gmr.predict(s[:, None]), float)
        return out


@dataclass(frozen=True)
class StancePath:
    """The learned approach of one cell placed at one goal frame.

    ``spread`` of its cell (``StanceModel.cells_``) is the demonstrated stances' standard
    deviation, goal frame.

    Attributes
    ----------
    action, object, grasp : str
        The cell.
    side : float
        +1 with the arm to port of the vehicle's axis, -1 to starboard.
    frame : ndarray, shape (4,)
        The goal frame ``(x, y, z, heading)`` it is placed in, navigation frame.
    stance : ndarray, shape (4,)
        The learned stance ``(x, y, z, yaw)``, navigation frame (the reference at s = 1).
    duration : float
        The demonstrations' mean flight time, s: a velocity per unit progress divided by it
        is one per second at the teacher's pace.
    start : ndarray, shape (4,) or None
        The start the reference blends in from (None: the learned mean start).
    n_demos : int
        Demonstrations the cell was learned from.
    """

    action: str
    object: str
    grasp: str
    side: float
    frame: NDArray[np.float64]
    stance: NDArray[np.float64]
    duration: float
    start: NDArray[np.float64] | None
    n_demos: int
    _cell: _Cell

    @cached_property
    def _start_rel(self) -> NDArray[np.float64]:
        """The start the reference blends in from ``(4,)``, goal frame, its yaw the turn nearest
        the cell's stance; read-only."""
        cell = self._cell
        if self.start is None:
            return cell.start
        p0 = to_goal_frame(self.start, self.frame, self.side)
        p0[3] = cell.stance[3] + float(wrap_angle(p0[3] - cell.stance[3]))
        p0.setflags(write=False)
        return p0

    def _rel(self, s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Goal-frame reference (m, 4) and its derivative per unit progress (m, 4)."""
        h = 1e-4
        cell = self._cell
        lo, hi = np.clip(s - h, 0, 1), np.clip(s + h, 0, 1)
        m = len(s)
        means = cell.mean(np.concatenate([s, hi, lo]))  # one regression for the three
        r, dr = means[:m], (means[m : 2 * m] - means[2 * m :]) / (hi - lo)[:, None]
        w, dw = _blend(s)
        r0, r1 = cell.ends
        r, dr = r - r0 - w[:, None] * (r1 - r0), dr - dw[:, None] * (r1 - r0)  # zero at both ends
        p0 = self._start_rel
        span = cell.stance - p0
        return p0 + w[:, None] * span + r, dw[:, None] * span + dr

    def reference(self, s: ArrayLike, *, return_velocity: bool = False) -> Any:
        """Poses ``(m, 4)`` along the approach at progress ``s (m,)`` in [0, 1] (clipped),
        navigation frame; with ``return_velocity`` also their derivative ``(m, 4)`` per unit
        progress (divide by :attr:`duration` for m/s and rad/s at the teacher's pace)."""
        q = np.clip(np.atleast_1d(check_array("s", s)).astype(float).ravel(), 0.0, 1.0)
        rel, drel = self._rel(q)
        pose = from_goal_frame(rel, self.frame, self.side)
        if not return_velocity:
            return pose
        c, sn = math.cos(self.frame[3]), math.sin(self.frame[3])
        dv = drel.copy()
        if self.side < 0:
            dv[:, 1] *= -1.0
            dv[:, 3] *= -1.0
        vel = np.column_stack([c * dv[:, 0] - sn * dv[:, 1], sn * dv[:, 0] + c * dv[:, 1], dv[:, 2], dv[:, 3]])
        return pose, vel


class StanceModel:
    """Per (action, object, grasp) the vehicle's approach in the goal frame (module docstring).

    Parameters
    ----------
    n_components : int, default=5
        Gaussians per cell (fewer when a cell has fewer samples).
    samples : int, default=40
        Progress samples taken from each demonstration's flight.
    reg_covar : float, default=1e-4
        Added to every covariance's diagonal (m^2, rad^2).
    random_state : int, default=0
        Seed of the EM initialisation.

    Attributes
    ----------
    cells_ : dict
        ``(action, object, grasp) -> _Cell`` (the mixture, mean flight time, demo count).
    """

    def __init__(self, *, n_components: int = 5, samples: int = 40, reg_covar: float = 1e-4, random_state: int = 0):
        self.n_components = n_components
        self.samples = samples
        self.reg_covar = reg_covar
        self.random_state = random_state

    def _check(self) -> None:
        if not isinstance(self.n_components, (int, np.integer)) or self.n_components < 1:
            raise ValidationError(f"StanceModel.n_components must be an int >= 1, got {self.n_components!r}")
        if not isinstance(self.samples, (int, np.integer)) or self.samples < 3:
            raise ValidationError(f"StanceModel.samples must be an int >= 3, got {self.samples!r}")
        if not (isinstance(self.reg_covar, (int, float)) and self.reg_covar > 0):
            raise ValidationError(f"StanceModel.reg_covar must be > 0, got {self.reg_covar!r}")

    def fit(self, demos: Iterable[Demonstration]) -> StanceModel:
        """Learn every cell the scene demonstrations ``demos`` cover (those whose vehicle
        arrived at its stance, ``meta["arrived"]``; the others are left out).

        Raises
        ------
        ValidationError
            When no demonstration is usable, or one lacks the scene features.
        """
        self._check()
        groups: dict[tuple[str, str, str], list[Demonstration]] = {}
        for d in demos:
            if d.grasp is None or not bool(d.meta.get("arrived", True)):
                continue
            groups.setdefault((d.action, d.object, d.grasp), []).append(d)
        if not groups:
            raise ValidationError("StanceModel.fit needs scene demonstrations whose vehicle arrived at its stance")
        self.cells_: dict[tuple[str, str, str], _Cell] = {}
        for key, group in sorted(groups.items()):
            self.cells_[key] = self._fit_cell(group)
        return self

    def _fit_cell(self, group: list[Demonstration]) -> _Cell:
        flights = [_flight_in_goal_frame(d, int(self.samples)) for d in group]
        q = np.linspace(0.0, 1.0, int(self.samples))
        w = _blend(q)[0][:, None]
        residuals = [f - f[0] - w * (f[-1] - f[0]) for f, _ in flights]
        t = q * 10.0  # GMMSkill normalises its "s" input from t
        fake = [
            Demonstration(t, r, action=group[0].action, object=group[0].object, grasp=group[0].grasp, dof_names=_POSE)
            for r in residuals
        ]
        k = int(min(self.n_components, max(1, len(fake) * int(self.samples) // 10)))
        skill = GMMSkill(n_components=k, inputs=("s",), reg_covar=float(self.reg_covar), random_state=self.random_state)
        skill.fit(fake)
        ends = np.array([f[-1] for f, _ in flights])
        return _Cell(
            np.asarray(skill.priors_, float),
            np.asarray(skill.means_, float),
            np.asarray(skill.covariances_, float),
            np.array([f[0] for f, _ in flights]).mean(axis=0),
            ends.mean(axis=0),
            ends.std(axis=0),
            float(np.mean([dur for _, dur in flights])),
            len(group),
        )

    # ------------------------------------------------------------------ queries
    def _fitted(self) -> dict[tuple[str, str, str], _Cell]:
        if not hasattr(self, "cells_"):
            raise ValidationError("StanceModel is not fitted: call fit(demos) or from_json first")
        return self.cells_

    def cells(self) -> tuple[tuple[str, str, str], ...]:
        """The learned cells ``(action, object, grasp)``."""
        return tuple(self._fitted())

    def nearest_cell(self, action: str, obj: str, grasp: str) -> tuple[str, str, str] | None:
        """The learned cell to fall back on for ``(action, obj, grasp)``: itself, else the same
        action and grasp with another object, else None (no demonstration of that grasp)."""
        cells = self._fitted()
        if (action, obj, grasp) in cells:
            return (action, obj, grasp)
        same = sorted(k for k in cells if k[0] == action and k[2] == grasp)
        return same[0] if same else None

    def path(
        self,
        action: str,
        obj: str,
        grasp: str,
        goal_pose4: ArrayLike,
        *,
        direction: ArrayLike | None = None,
        side: float = 1.0,
        start_pose4: ArrayLike | None = None,
    ) -> StancePath | None:
        """The learned approach of ``(action, obj, grasp)`` placed at the goal.

        Parameters
        ----------
        action, obj, grasp : str
        goal_pose4 : array-like, shape (4,)
            The goal's ``(x, y, z, yaw)``, navigation frame; for a pick-up its yaw is the
            frame heading (pass each of :meth:`candidates`' headings to try the symmetric ones).
        direction : array-like, shape (2,), optional
            A push's direction (navigation frame); required for a push, whose frame heading it is.
        side : float, default=1.0
            +1 with the arm to port, -1 to starboard (mirrors the learned stance).
        start_pose4 : array-like, shape (4,), optional
            The vehicle's pose to blend the reference in from.

        Returns
        -------
        StancePath or None
            None when the cell has no demonstrations (see :meth:`nearest_cell`).
        """
        cell = self._fitted().get((action, obj, grasp))
        if cell is None:
            return None
        frame = _pose4("goal_pose4", goal_pose4).copy()
        if action == "push":
            if direction is None:
                raise ValidationError("StanceModel.path: a push needs its direction (2,), navigation frame")
            d = check_array("direction", direction)
            if d.shape != (2,) or float(np.hypot(*d)) < 1e-9:
                raise ValidationError(f"direction must be a non-zero (2,) vector, got {d.tolist()}")
            frame[3] = math.atan2(float(d[1]), float(d[0]))
        sd = -1.0 if side < 0 else 1.0
        start = None if start_pose4 is None else _pose4("start_pose4", start_pose4)
        stance = from_goal_frame(cell.stance, frame, sd)
        stance[3] = float(wrap_angle(stance[3]))
        return StancePath(action, obj, grasp, sd, frame, stance, cell.duration, start, cell.n_demos, cell)

    def candidates(
        self,
        action: str,
        obj: str,
        grasp: str,
        goal_pose4: ArrayLike,
        *,
        direction: ArrayLike | None = None,
        start_pose4: ArrayLike | None = None,
    ) -> list[StancePath]:
        """Every stance of ``(action, obj, grasp)`` the goal's symmetry allows: per symmetric
        heading (:data:`SYMMETRY`; a push's one frame) and, for a lateral grasp or a push, per
        side; empty when the cell has no demonstrations."""
        g = _pose4("goal_pose4", goal_pose4)
        n = 1 if action == "push" else int(SYMMETRY.get(obj, 1))
        sides = (1.0, -1.0) if action == "push" or grasp == "lateral" else (1.0,)
        out = []
        for k in range(n):
            frame = g.copy()
            frame[3] = float(wrap_angle(g[3] + 2 * math.pi * k / n))
            for sd in sides:
                p = self.path(action, obj, grasp, frame, direction=direction, side=sd, start_pose4=start_pose4)
                if p is not None:
                    out.append(p)
        return out

    # ------------------------------------------------------------------ storage
    def to_json(self) -> dict[str, Any]:
        """The fitted model as plain JSON data (no pickle)."""
        cells = self._fitted()
        return {
            "type": "StanceModel",
            "version": 1,
            "params": {
                "n_components": int(self.n_components),
                "samples": int(self.samples),
                "reg_covar": float(self.reg_covar),
                "random_state": int(self.random_state),
            },
            "cells": [
                {
                    "action": a,
                    "object": o,
                    "grasp": g,
                    "priors": c.priors.tolist(),
                    "means": c.means.tolist(),
                    "covariances": c.covariances.tolist(),
                    "start": c.start.tolist(),
                    "stance": c.stance.tolist(),
                    "spread": c.spread.tolist(),
                    "duration": c.duration,
                    "n_demos": c.n_demos,
                }
                for (a, o, g), c in cells.items()
            ],
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> StanceModel:
        """A model from :meth:`to_json`'s data.

        Raises
        ------
        ValidationError
            When the data is not a stance model's, or a cell's mixture is malformed.
        """
        if not isinstance(data, Mapping) or data.get("type") != "StanceModel" or data.get("version") != 1:
            raise ValidationError("StanceModel.from_json needs the data of StanceModel.to_json (type, version 1)")
        m = cls(**dict(data.get("params", {})))
        m._check()
        m.cells_ = {}
        for c in data.get("cells", []):
            pri, mu = np.asarray(c["priors"], float), np.asarray(c["means"], float)
            cov = np.asarray(c["covariances"], float)
            if mu.ndim != 2 or mu.shape[1] != 5 or pri.shape != (mu.shape[0],) or cov.shape != (mu.shape[0], 5, 5):
                raise ValidationError(
                    f"StanceModel cell {c.get('action')}/{c.get('object')}/{c.get('grasp')}: a mixture over "
                    f"(s, x, y, z, yaw) needs priors (K,), means (K, 5), covariances (K, 5, 5)"
                )
            start, stance = np.asarray(c["start"], float), np.asarray(c["stance"], float)
            spread = np.asarray(c["spread"], float)
            if start.shape != (4,) or stance.shape != (4,) or spread.shape != (4,):
                raise ValidationError(
                    f"StanceModel cell {c.get('action')}/{c.get('object')}/{c.get('grasp')}: start, stance and "
                    "spread need 4 values (x, y, z, yaw)"
                )
            key = (str(c["action"]), str(c["object"]), str(c["grasp"]))
            m.cells_[key] = _Cell(pri, mu, cov, start, stance, spread, float(c["duration"]), int(c["n_demos"]))
        return m

    def __repr__(self) -> str:
        n = len(self.cells_) if hasattr(self, "cells_") else 0
        return f"StanceModel(n_components={self.n_components}, samples={self.samples}, cells={n})"
