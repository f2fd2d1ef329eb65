r"""The stance frame: the navigation frame turned about the vertical by the stance's heading.

In the fixed-pose pick world the vehicle always faces one way, and the pick
task's tip paths are learned in the world frame.  In an open scene the vehicle
hovers at whatever heading its stance has, so the arm's part of each scene
demonstration is turned by :math:`-\psi` (the vehicle's heading when its flight
ended, :func:`turn_demo`) before the pick task's recipe fits it, and at run time
the pick skill sees the observation and the target turned by the stance's
heading (:func:`turn_observation`, :class:`TurnedTarget`) and its end-effector
command is turned back (:func:`unturn_setpoints`).  The turn is rigid: distances,
the grasp point in the object's frame and the push along the vehicle's axis are
unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...data import Demonstration
from ...execution._target import TargetFilter
from ...execution.robot import Observation
from ...geometry import wrap_angle

__all__ = ["TurnedTarget", "grasp_frame_yaw", "turn_demo", "turn_observation", "turn_pose", "unturn_setpoints"]


def _rot(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def turn_pose(pose: NDArray[np.float64], psi: float) -> NDArray[np.float64]:
    """A pose ``(x, y, z, roll, pitch, yaw)`` (6,) or ``(x, y, z, yaw)`` (4,) turned by ``-psi``
    about the vertical (a Z-Y-X pose keeps its roll and pitch)."""
    p = np.array(pose, float)
    p[:2] = _rot(-psi) @ p[:2]
    p[-1] = wrap_angle(float(p[-1]) - psi)
    return p


def _ro(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


def turn_observation(obs: Observation, psi: float) -> Observation:
    """``obs`` in the frame turned by ``psi``: vehicle, tip, target and detection poses (the
    body-frame velocities, the joints, the wrench and the laser are unchanged)."""
    dets = tuple(replace(d, pose=_ro(turn_pose(d.pose, psi)), covariance=None) for d in obs.detections)
    tgt = None if obs.target_pose is None else _ro(turn_pose(obs.target_pose, psi))
    return replace(
        obs,
        vehicle_pose=_ro(turn_pose(obs.vehicle_pose, psi)),
        ee_pose=_ro(turn_pose(obs.ee_pose, psi)),
        target_pose=tgt,
        detections=dets,
    )


def unturn_setpoints(v: NDArray[np.float64], psi: float) -> NDArray[np.float64]:
    """Set-points ``(vehicle (4,), ee (4,))`` (8,) given in the turned frame, back in the
    navigation frame: the end-effector's horizontal velocity turned by ``psi`` (the vehicle's
    are body-frame)."""
    out = np.array(v, float)
    out[4:6] = _rot(psi) @ out[4:6]
    return out


def grasp_frame_yaw(yaw: float, heading: float, symmetry: int) -> float:
    """The detected heading ``yaw`` of an object that looks alike under ``symmetry`` turns
    (:data:`~cogskills.tasks.scene.SYMMETRY`), taken on the branch of the grasp frame
    ``heading`` the stance was placed at: the equivalent heading nearest it; a round object's
    (eight turns or more: its detected heading is noise) is ``heading`` itself.  Rad."""
    n = int(symmetry)
    if n >= 8:
        return float(heading)
    if n <= 1:
        return float(yaw)
    step = 2.0 * math.pi / n
    d = float(wrap_angle(float(yaw) - float(heading)))
    return float(heading) + d - step * round(d / step)


class TurnedTarget(TargetFilter):
    """The executor's target estimate as seen in the frame turned by ``psi`` (read-only view;
    :meth:`carry` hands the jaw's hold to the estimate itself).

    With ``heading`` (the grasp frame's, navigation frame) and ``symmetry``, the target's
    heading is read on the grasp frame's branch (:func:`grasp_frame_yaw`): the arm's grasp
    point is learned in the grasp's frame (a front grasp's on the near side of a vessel),
    and a vessel's detected heading, or a box's other end, put it on another side.
    """

    def __init__(
        self, inner: TargetFilter, psi: float, *, heading: float | None = None, symmetry: int = 1
    ) -> None:  # no filter state of its own
        self._inner, self._psi = inner, float(psi)
        self._heading, self._symmetry = (None if heading is None else float(heading)), int(symmetry)
        self._obs: Observation | None = None  # the untouched observation of this tick

    def _xy(self, v: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
        if v is None:
            return None
        out = np.array(v, float)
        out[:2] = _rot(-self._psi) @ out[:2]
        return out

    @property
    def pos(self) -> NDArray[np.float64] | None:  # type: ignore[override]
        return self._xy(self._inner.pos)

    @property
    def velocity(self) -> NDArray[np.float64] | None:  # type: ignore[override]
        return self._xy(self._inner.velocity)

    @property
    def angles(self) -> NDArray[np.float64] | None:  # type: ignore[override]
        a = self._inner.angles
        if a is None:
            return None
        out = np.array(a, float)
        if self._heading is not None:
            out[2] = grasp_frame_yaw(float(out[2]), self._heading, self._symmetry)
        out[2] = wrap_angle(float(out[2]) - self._psi)
        return out

    @property
    def seen_pos(self) -> NDArray[np.float64] | None:
        return self._xy(self._inner.seen_pos)

    @property
    def last_seen(self) -> float:  # type: ignore[override]
        return float(self._inner.last_seen)

    @property
    def extent(self) -> NDArray[np.float64] | None:
        return self._inner.extent

    @property
    def carried(self) -> bool:
        return self._inner.carried

    def see(self, obs: Observation) -> None:
        """This tick's observation as the robot sensed it (what :meth:`carry` hands on)."""
        self._obs = obs

    def carry(self, obs: Observation) -> None:
        self._inner.carry(obs if self._obs is None else self._obs)

    def release(self) -> None:
        self._inner.release()

    def rest(self) -> None:
        self._inner.rest()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


def turn_demo(demo: Demonstration, psi: float) -> Demonstration:
    """A scene demonstration's tip (``ee_x``, ``ee_y`` of its state) and the poses it records
    (``object_pose``, ``vehicle``: ``(x, y, z, yaw)``) turned by ``-psi``; the rest (joints,
    the target in the vehicle frame, the laser, the extent) is frame-free."""
    x = np.array(demo.x, float)
    names = list(demo.dof_names)
    if "ee_x" in names and "ee_y" in names:
        i, j = names.index("ee_x"), names.index("ee_y")
        x[:, [i, j]] = x[:, [i, j]] @ _rot(-psi).T
    feats = {k: np.array(v) for k, v in demo.features.items()}
    for k in ("object_pose", "vehicle"):
        if k in feats and feats[k].ndim == 2 and feats[k].shape[1] == 4:
            f = feats[k].astype(float)
            f[:, :2] = f[:, :2] @ _rot(-psi).T
            f[:, 3] = wrap_angle(f[:, 3] - psi)
            feats[k] = f
    return dataclasses.replace(demo, x=x, features=feats, meta={**dict(demo.meta), "stance_heading": float(psi)})
