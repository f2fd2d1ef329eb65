"""The pick task's state: the recorded arm state and the canonical tip path the skill learns.

Recorded (the teacher, ``scenarios.expert_pick``): the four arm joint angles,
then the tool tip's position in the world, :data:`RECORDED_DOFS`.  Learned (the
trainers' :func:`~cogskills.execution.canonical_pick_demo`, the skill at run
time): the tip relative to the grasp point, mirrored to the canonical side,
:data:`PICK_DOFS` (Santos et al., §IV).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...execution._frames import PICK_DOFS

__all__ = ["JOINTS", "PICK_DOFS", "RECORDED_ANGULAR", "RECORDED_DOFS", "TIP", "PickState"]

#: names of the recorded state's columns: the arm joints, then the tool tip (world), in order
RECORDED_DOFS = ("slew", "elevation", "elbow", "roll", "ee_x", "ee_y", "ee_z")
#: the angular columns (the joints)
RECORDED_ANGULAR = (True, True, True, True, False, False, False)
#: the arm joint angles (slew, elevation, elbow, roll), rad
JOINTS = slice(0, 4)
#: the tool tip's position, world frame, m
TIP = slice(4, 7)


@dataclass(frozen=True)
class PickState:
    """The recorded state of the pick task, named.

    Attributes
    ----------
    joints : ndarray, shape (4,)
        Arm joint angles (slew, elevation, elbow, roll), rad.
    tip : ndarray, shape (3,)
        Tool tip position, world frame, m.
    """

    joints: NDArray[np.float64]
    tip: NDArray[np.float64]

    @classmethod
    def from_sensed(cls, joint_positions: ArrayLike, ee_pose: ArrayLike) -> PickState:
        """The state of a robot whose arm joints read ``joint_positions`` (>= 4) and tip ``ee_pose`` (>= 3)."""
        return cls(np.asarray(joint_positions, float)[JOINTS].copy(), np.asarray(ee_pose, float)[:3].copy())

    @classmethod
    def from_array(cls, x: ArrayLike) -> PickState:
        """The state of an array ``x`` (7,) in :data:`RECORDED_DOFS` order."""
        a = np.asarray(x, float)
        return cls(a[JOINTS].copy(), a[TIP].copy())

    def as_array(self) -> NDArray[np.float64]:
        """The state as an array (7,) in :data:`RECORDED_DOFS` order."""
        return np.concatenate([self.joints, self.tip])

    @staticmethod
    def stack(joints: ArrayLike, tips: ArrayLike) -> NDArray[np.float64]:
        """A recording's states (n, 7) from its joint angles (n, 4) and tip positions (n, 3)."""
        return np.hstack([np.asarray(joints, float), np.asarray(tips, float)])
