"""The turn's lateral law: the tool complies with the bar in the V, a hold catches only a drift.

The V-gripper centres the bar between its two plates by itself when the tool is free to
move across the bar: a plate pressing on the bar pushes the tool sideways (the plates open
at 35 degrees from the tool's axis, so most of a plate's normal is lateral).  A stiff
position hold on an estimated grip point keeps the tool from that: a set-point a
centimetre off the bar's seat (the fused valve frame's error, times the arc turned) holds
the bar on one plate, and the turning bar walks out along it.  An arm whose motors give
way under the load lets the tool centre anyway; a rigid one does not.  So the lateral
command here moves the tool with the force the F/T sensor feels across the V's groove (an
admittance, Hogan 1985), holds it on the grip point turned with the bar along the groove
(where the V does not hold it), and across the groove pulls it back only beyond a band as
wide as the frame's own error (a hull that carries the tool off the bar).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ...execution._config import ExecutorConfig
from ...geometry import euler_to_matrix

__all__ = [
    "TARGET_ERROR_AT_REACH",
    "TURN_COMPLIANCE",
    "TURN_CONFIRM_BACK",
    "TURN_FORCE_DEADBAND",
    "TURN_HOLD_BAND",
    "TURN_HOLD_GAIN",
    "TURN_HOLD_SPEED",
    "TURN_PUSH",
    "turn_lateral",
]

#: forward push keeping the F/T contact, m/s: the tip's encoder noise, 0.0005 rad at the arm's
#: 1 m reach, each 0.1 s tick (the least advance the arm resolves)
TURN_PUSH = 0.0005 / 0.1
#: gain of the lateral hold (1/s: one fifth of the tick's rate, ``1 / (5 dt)`` with ``dt``
#: 0.1 s, the discrete loop's pole at 0.8, no overshoot) and the lateral speed limit (m/s: a
#: quarter of the end-effector's safety limit, ``ExecutorConfig.ee_speed_limit``)
TURN_HOLD_GAIN = 1.0 / (5.0 * ExecutorConfig.dt)
TURN_HOLD_SPEED = ExecutorConfig.ee_speed_limit / 4.0
#: the lateral compliance, m/s per N: a lateral force of 1 N moves the tool as fast as the
#: push; the F/T sensor's 0.2 N of noise moves it 1 mm/s, about 1 mm over a 10 s turn
TURN_COMPLIANCE = TURN_PUSH / 1.0
#: the compliance answers only the force across the V's groove beyond this, N: the tool's weight
#: in water (0.86 N, the F/T reading at rest), which the tared reading carries turned with the
#: tool's roll, and the sensor's 0.2 N of noise
TURN_FORCE_DEADBAND = 0.86 + 0.2
#: one standard deviation of the fused target's error at the reach's range, m: the hand
#: camera's 0.006 m + 0.03 r at r = 0.2 m, and its slow 0.004 m bias
TARGET_ERROR_AT_REACH = math.hypot(0.006 + 0.03 * 0.2, 0.004)
#: the hold acts only on the grip point's error beyond this, m: two standard deviations of
#: :data:`TARGET_ERROR_AT_REACH`, inside which the set-point's own error and a drift are not
#: told apart
TURN_HOLD_BAND = 2.0 * TARGET_ERROR_AT_REACH

#: the held turn's estimate may fall back this much below ``turn_angle`` and the turn still be
#: confirmed (``ValveSkill``), rad: the roll an arm gives back when the tool holds still against a
#: valve at its stop (1-3 mrad on development seed 800), four times over; without it the hold and
#: the turning alternate there until the phase's time limit
TURN_CONFIRM_BACK = 0.01


def turn_lateral(
    p_set: NDArray[np.float64],
    p: NDArray[np.float64],
    wrench: NDArray[np.float64],
    ee_rpy: NDArray[np.float64],
    frame: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The tool's lateral velocity in the turn, in the valve frame's (y, z) plane, m/s.

    Parameters
    ----------
    p_set : ndarray, shape (2,)
        The grip point turned with the bar (valve frame's y, z), m.
    p : ndarray, shape (2,)
        The tool's position now (valve frame's y, z), m.
    wrench : ndarray, shape (6,)
        The F/T reading in the tool's frame (the force holding the tool, the opposite of
        the force the bar applies to it), N and N m.
    ee_rpy : ndarray, shape (3,)
        The tool's orientation (roll, pitch, yaw), world frame, rad.
    frame : ndarray, shape (3, 3)
        The valve frame's rotation in the world.

    Returns
    -------
    ndarray, shape (2,)
        ``clip(-c F_lat + clip(k e_out, +-s), +-s)`` with ``F_lat`` the reading's force across
        the V's groove (the tool's y) beyond :data:`TURN_FORCE_DEADBAND`, in the valve frame's
        (y, z), ``c`` :data:`TURN_COMPLIANCE`, ``k``
        :data:`TURN_HOLD_GAIN`, ``s`` :data:`TURN_HOLD_SPEED` and ``e_out`` the error
        ``p_set - p`` along the V's groove (the tool's z: the bar's direction, which the V does
        not hold) and the part of its component across the groove beyond :data:`TURN_HOLD_BAND`.
    """
    tool = frame.T @ euler_to_matrix(ee_rpy)  # the tool's axes in the valve frame
    fy = float(wrench[1])  # across the V's groove: the plates' push on the bar
    fy = math.copysign(max(abs(fy) - TURN_FORCE_DEADBAND, 0.0), fy)
    f = tool @ np.array([0.0, fy, 0.0])
    comply = -TURN_COMPLIANCE * f[1:]  # move with the force the bar applies to the tool
    e = np.asarray(p_set, float) - np.asarray(p, float)
    groove = tool[1:, 2]  # the V's groove (the tool's z), where the bar lies: the V does not hold it there
    n = float(np.linalg.norm(groove))
    along = (e @ groove) / n**2 * groove if n > 1e-6 else np.zeros(2)
    across = e - along
    m = float(np.linalg.norm(across))
    out = along + (across * max(0.0, 1.0 - TURN_HOLD_BAND / m) if m > 0.0 else 0.0)
    hold = np.clip(TURN_HOLD_GAIN * out, -TURN_HOLD_SPEED, TURN_HOLD_SPEED)
    result: NDArray[np.float64] = np.clip(comply + hold, -TURN_HOLD_SPEED, TURN_HOLD_SPEED)
    return result
