"""Task frames and the canonical form of pick demonstrations (shared by trainers and executor).

Valve task: the 8 DoF (vehicle x, y, z, yaw; end-effector x, y, z, roll) live
in the valve frame; at run time the executor builds that frame from the
*estimated* target pose (never from the simulator's ground truth).

Pick task: the end-effector path is expressed relative to the grasp point
and mirrored to a canonical side for lateral grasps and all pushes, so that
demonstrations made on the port and the starboard side share one model.
The grasp point of a recorded demonstration is the tip position of least
distance d within the first 20 samples of the manipulation phase (d <= 2.5 cm,
Santos §IV-A), and for a push the tip where manipulation starts (the target
moves with the pushed object afterwards, so d stays small); the sensed target
stands for it at run time when the skill learned no grasp point.  When the
teacher recorded the object's true pose (feature ``object_pose``), the grasp
point is also expressed in the object's frame (:func:`grasp_in_object`; for a
push, the frame of the line it was pushed along, :func:`push_heading`: the teacher
meets the object on that line whatever its heading, and the object's advance along
that line over the manipulation is the push's demonstrated effect,
``meta["push_advance"]``); the trainers average both per cell and the executor
places the grasp point on the detected object (:func:`grasp_point`, for a push in
the frame of the line it pushes along).  When the memory answers with a leaf learned on
another object (its fallback), :func:`carry_grasp_over` moves that grasp point
onto the object in front of the robot by the two objects' measured sizes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..data import Demonstration
from ..geometry import euler_to_matrix
from ..validation import ValidationError

__all__ = [
    "PICK_DOFS",
    "canonical_pick_demo",
    "carry_grasp_over",
    "euler_to_matrix",
    "grasp_in_object",
    "grasp_point",
    "jaw_roll_error",
    "pick_side",
    "push_heading",
    "tool_roll",
]

#: DoFs of a canonical pick demonstration: tip position relative to the grasp point
PICK_DOFS = ("rel_x", "rel_y", "rel_z")


def tool_roll(r_tip: NDArray[np.float64], frame: NDArray[np.float64]) -> float:
    """Angle of the tool's z axis about the frame's x axis (0 = vertical), rad."""
    z = frame.T @ r_tip[:, 2]
    return math.atan2(-z[1], z[2])


def jaw_roll_error(ee_angles: NDArray[np.float64], yaw: float) -> float:
    """Roll (rad) that turns the jaw to close across the narrow side of an object at heading ``yaw``.

    Parameters
    ----------
    ee_angles : ndarray, shape (3,)
        The tool's roll, pitch, yaw (world frame).
    yaw : float
        The object's heading, rad; its narrow side is across it.

    Returns
    -------
    float
        The signed roll about the tool's x axis from its y axis to the object's across
        direction projected on the tool's y-z plane (the nearer of its two signs); 0 when
        that direction is along the tool's axis.
    """
    r_tip = euler_to_matrix(ee_angles)
    x_t, y_t = r_tip[:, 0], r_tip[:, 1]
    want = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    want = want - (want @ x_t) * x_t
    n = float(np.linalg.norm(want))
    if n < 1e-6:
        return 0.0
    want /= n
    if want @ y_t < 0:
        want = -want
    return math.atan2(float(np.cross(y_t, want) @ x_t), float(y_t @ want))


def pick_side(grasp: str, action: str, target_y_in_vehicle: float) -> float:
    """+1 (port) or -1 (starboard) for lateral grasps and every push, else +1.

    A forward push is mirrored too: it runs along a chord off the arm's axis
    on the seeded side, and the jaw comes in from beside the object on that
    side (``scenarios.pick``), so port and starboard pushes are mirror images.
    """
    if grasp == "lateral" or action == "push":
        return 1.0 if target_y_in_vehicle >= 0 else -1.0
    return 1.0


def canonical_pick_demo(demo: Demonstration) -> Demonstration:
    """A pick demonstration as the tip path relative to its grasp point, canonical side.

    Parameters
    ----------
    demo : Demonstration
        Recorded by ``scenarios.expert_pick``: DoFs
        ``(slew, elevation, elbow, roll, ee_x, ee_y, ee_z)``, per-sample phase,
        features ``distance`` and ``theta``; ``meta["side"]`` for lateral cells.

    Returns
    -------
    Demonstration
        DoFs :data:`PICK_DOFS`, same times, phases, labels and features
        (``theta[0]`` and ``theta[3]``, the slew and the roll, mirrored with the side).  Lateral grasps and
        every push (forward ones run on the seeded side too, see
        ``pick_side``) are mirrored by ``meta["side"]``; averaging port and
        starboard pushes unmirrored cancelled the sideways detour of the reach
        and led the jaw over the object.
    """
    for name in ("ee_x", "ee_y", "ee_z"):
        if name not in demo.dof_names:
            raise ValidationError(
                f"a pick demonstration needs DoF {name!r}; got {demo.dof_names} (record it with scenarios.expert_pick)"
            )
    if demo.phase is None or "distance" not in demo.features:
        raise ValidationError("a pick demonstration needs per-sample phase and features['distance']")
    idx = [demo.dof_names.index(n) for n in ("ee_x", "ee_y", "ee_z")]
    ee = demo.x[:, idx]
    manip = np.flatnonzero(demo.phase == "manipulation")
    d = demo.features["distance"][:, 0]
    if manip.size and demo.action == "push":
        # the object moves as soon as the push starts: the contact is where manipulation starts
        i0 = int(manip[0])
    elif manip.size:  # the closest approach within the first 20 samples of manipulation
        w = np.arange(manip[0], min(manip[0] + 20, demo.n_samples))
        i0 = int(w[np.argmin(np.where(np.isfinite(d[w]), d[w], np.inf))])
    else:
        i0 = int(np.argmin(np.where(np.isfinite(d), d, np.inf)))
    rel = ee - ee[i0]
    mirrored = demo.grasp == "lateral" or demo.action == "push"
    side = float(demo.meta.get("side", 1.0)) if mirrored else 1.0
    rel[:, 1] *= side
    extra: dict[str, object] = {}
    obj = demo.features.get("object_pose")
    if obj is not None and np.shape(obj) == (demo.n_samples, 4) and np.all(np.isfinite(obj[i0])):
        frame = np.array(obj[i0], float)
        if demo.action == "push" and manip.size:
            # a push's contact is made on the line the teacher pushes along, whatever the
            # object's heading: its frame is that line (the tip's travel in manipulation)
            frame[3] = push_heading(ee[manip], ee[i0], float(frame[3]))
            # what the push did: the object's advance along that line over the manipulation
            end = obj[int(manip[-1]), :2]
            if np.all(np.isfinite(end)):
                u = np.array([math.cos(frame[3]), math.sin(frame[3])])
                extra["push_advance"] = float((np.asarray(end, float) - frame[:2]) @ u)
        extra["grasp_in_object"] = grasp_in_object(ee[i0], frame, side)
    feats = {k: np.array(v) for k, v in demo.features.items()}
    if "theta" in feats:  # slew and roll turn the other way on the other side
        feats["theta"][:, 0] *= side
        if feats["theta"].shape[1] > 3:
            feats["theta"][:, 3] *= side
    return Demonstration(
        demo.t,
        rel,
        action=demo.action,
        object=demo.object,
        grasp=demo.grasp,
        dof_names=PICK_DOFS,
        phase=demo.phase,
        regime=demo.regime,
        features=feats,
        source=demo.source,
        meta={**dict(demo.meta), "canonical_side": side, **extra},
    )


def push_heading(path: NDArray[np.float64], contact: NDArray[np.float64], default: float = 0.0) -> float:
    """Heading (rad) of a demonstrated push: from the contact to the farthest point of the
    tip's path (n, 3) in the horizontal plane; ``default`` when the tip did not move (< 1 cm)."""
    d = np.asarray(path, float)[:, :2] - np.asarray(contact, float)[:2]
    k = int(np.argmax(np.einsum("ij,ij->i", d, d)))
    if float(np.hypot(*d[k])) < 0.01:
        return float(default)
    return float(math.atan2(d[k, 1], d[k, 0]))


def grasp_in_object(tip: NDArray[np.float64], object_pose: NDArray[np.float64], side: float = 1.0) -> list[float]:
    r"""The grasp point in the object's gravity-aligned frame, on the canonical side.

    .. math::

        o = M_s\, R_z(\psi)^	op (p_{tip} - c)

    with the object's centre :math:`c` and heading :math:`\psi`, and
    :math:`M_s = \mathrm{diag}(1, s, 1)` the mirror to the canonical side
    (a mirrored world has heading :math:`-\psi` and offset :math:`M_s o`).
    At run time the grasp point is :func:`grasp_point` of the detected pose.

    Parameters
    ----------
    tip : ndarray, shape (3,)
        Tip position at the grasp, world frame, m.
    object_pose : ndarray, shape (4,)
        Object centre (3,) and heading (rad), world frame.
    side : float
        +1 or -1 (``pick_side``).

    Returns
    -------
    list of float, length 3
    """
    c, psi = np.asarray(object_pose[:3], float), float(object_pose[3])
    co, si = math.cos(psi), math.sin(psi)
    d = np.asarray(tip, float) - c
    o = np.array([co * d[0] + si * d[1], -si * d[0] + co * d[1], d[2]])
    o[1] *= side
    return [float(v) for v in o]


def grasp_point(
    position: NDArray[np.float64], yaw: float, offset: NDArray[np.float64], side: float = 1.0
) -> NDArray[np.float64]:
    """Grasp point (3,), world frame, from an object pose and a canonical offset (inverse of :func:`grasp_in_object`).

    Parameters
    ----------
    position : ndarray, shape (3,)
        Object centre, m.
    yaw : float
        Object heading, rad.
    offset : ndarray, shape (3,)
        Grasp point in the object's frame, canonical side, m.
    side : float
        +1 or -1.
    """
    o = np.array(offset, float)
    o[1] *= side
    co, si = math.cos(yaw), math.sin(yaw)
    point: NDArray[np.float64] = np.asarray(position, float) + np.array(
        [co * o[0] - si * o[1], si * o[0] + co * o[1], o[2]]
    )
    return point


def carry_grasp_over(
    offset: NDArray[np.float64],
    grasp: str,
    leaf_extent: NDArray[np.float64],
    extent: NDArray[np.float64],
    action: str = "pick-up",
) -> NDArray[np.float64]:
    r"""A grasp point learned on one object, moved onto another by their measured sizes.

    The offset :math:`o` is in the object's frame (:func:`grasp_in_object`),
    learned on an object of height :math:`h_l` and longer side :math:`L_l`; the
    object now in front of the robot measures :math:`h, L`.  A top grasp keeps
    its depth below the top; a side grasp that picks the object up (``front``,
    ``lateral``) keeps its place as a fraction of the object's height, where the
    jaw holds it as it held the learned one; a push keeps its contact's height
    over the seabed the object stands on (a higher contact tips a tall object).
    A side grasp or a push made along the object's :math:`x` axis keeps its
    distance from the face it is made at:

    .. math::

        o'_z = \begin{cases}
            o_z + \tfrac{1}{2}(h - h_l) & \text{top} \\
            o_z\, h / h_l & \text{side pick-up} \\
            o_z - \tfrac{1}{2}(h - h_l) & \text{push}
        \end{cases}, \qquad
        o'_x = \operatorname{sign}(o_x)\,\max\big(0,\ |o_x| + \tfrac{1}{2}(L - L_l)\big)

    (:math:`o'_x = o_x` for a top grasp and for a point on the centre; the point
    never crosses the object's centre).  Equal sizes give :math:`o` back.

    Parameters
    ----------
    offset : ndarray, shape (3,)
        The learned grasp point in the object's frame, m.
    grasp : str
        The grasp (``top``, ``front``, ``lateral``).
    leaf_extent, extent : ndarray, shape (2,)
        Height and longer horizontal side of the learned object and of this one, m.
    action : str
        ``pick-up`` or ``push``.

    Returns
    -------
    ndarray, shape (3,)

    Examples
    --------
    >>> import numpy as np
    >>> # a push learned on a 5 cm stone, carried onto a 20 cm vessel: still 4.5 cm over the seabed
    >>> o = carry_grasp_over(
    ...     np.array([-0.085, 0.0, 0.02]), "front", np.array([0.05, 0.11]), np.array([0.20, 0.065]), action="push"
    ... )
    >>> np.round(o, 4).tolist()
    [-0.0625, 0.0, -0.055]
    >>> # a lateral pick-up learned 1 cm over a 5 cm stone's centre, on the 20 cm vessel: 4 cm over its centre
    >>> o = carry_grasp_over(np.array([0.0, 0.04, 0.01]), "lateral", np.array([0.05, 0.11]), np.array([0.20, 0.065]))
    >>> np.round(o, 4).tolist()
    [0.0, 0.04, 0.04]
    """
    o = np.array(offset, float)
    le, e = np.asarray(leaf_extent, float), np.asarray(extent, float)
    for name, v in (("offset", o), ("leaf_extent", le), ("extent", e)):
        if v.shape != ((3,) if name == "offset" else (2,)) or not np.all(np.isfinite(v)):
            raise ValidationError(f"{name} must be {3 if name == 'offset' else 2} finite numbers, got {v!r}")
    if np.any(le <= 0) or np.any(e <= 0):
        raise ValidationError(f"extents must be > 0 m, got leaf_extent={le.tolist()} extent={e.tolist()}")
    if action not in ("pick-up", "push"):
        raise ValidationError(f"action must be 'pick-up' or 'push', got {action!r}")
    dh = 0.5 * (e[0] - le[0])
    if grasp == "top":
        o[2] += dh
        return o
    if action == "push":
        o[2] -= dh
    else:
        o[2] *= e[0] / le[0]
    if o[0] != 0.0:  # a point on the centre stays there
        o[0] = math.copysign(max(0.0, abs(o[0]) + 0.5 * (e[1] - le[1])), o[0])
    return o
