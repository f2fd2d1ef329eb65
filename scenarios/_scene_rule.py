r"""The scripted teacher's grasp rule in an open scene: a pure function of the TRUE layout.

For each grasp the teacher knows the stances it would take (the pick world's
arm configurations, :func:`scenarios.pick.arm_tip`): where the vehicle hovers,
how high, and the corridor the arm sweeps to the object.  A box's or a stone's
jaw closes across its short side, so the approaches run along its long axis
(both ends); a vessel is round, so it is approached from eight headings.  A
stance is free when

* no obstacle or other object under the vehicle's hull (its 1.5 x 1.0 m box
  with a 0.1 m margin) stands taller than the hull's clearance above the seabed
  at that stance (``top``: the vehicle hovers high, 0.4-0.5 m under the hull;
  ``front``/``lateral``: low, about 0.15 m), and
* none lies in the arm's corridor (0.25 m wide, from the slew axis to the grasp
  point) taller than the arm's height there (anything for ``front``/``lateral``,
  which sweep near the seabed; above the elbow for ``top``).

A grasp is admissible when one of its stances is free; the object's heading
decides where its corridors lie, so the same rock blocks a grasp of one
heading and not of another.  A push (Santos et al. §V: ``front`` pushes
forward, ``lateral`` sweeps sideways) also needs the object's path
(the push's 0.2 m plus a 0.1 m margin) clear.

Every reason is one the robot can sense: obstacles and objects are detected,
their extents measured, the goal's heading estimated.  The teacher chooses the
first admissible grasp in its order of preference per kind (box, stone:
``top``, then ``front``, ``lateral``; vessel, tall and narrow: ``front``,
``lateral``, ``top``; push: ``front``, ``lateral``) and, of its free stances,
the one nearest the vehicle's start.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from cogskills.geometry import rot_z
from cogskills.validation import ValidationError

from ._scene_layout import PUSH_PATH, VEHICLE_SIZE, SceneLayout, SceneObject, footprint, overlaps, swept_footprint
from .pick import _GRASP_CONFIG, _PUSH_TIP, _SLEW_AXIS, LATERAL_SLEW, arm_tip, grasp_geometry, push_contact_offset

__all__ = ["PREFERENCE", "GraspDecision", "Stance", "pick_stances", "push_stances", "stance_blocked", "teacher_grasp"]

#: margin around the vehicle's hull in a stance, m
HULL_MARGIN = 0.1
#: width of the arm's corridor, m
CORRIDOR_WIDTH = 0.25
#: the teacher's preference per object kind (pick-up) and for a push
PREFERENCE: Mapping[str, tuple[str, ...]] = {
    "box": ("top", "front", "lateral"),
    "stone": ("top", "front", "lateral"),
    "vessel": ("front", "lateral", "top"),
    "push": ("front", "lateral"),
}


@dataclass(frozen=True)
class Stance:
    """Where the vehicle would hover for one grasp: centre ``xy (2,)``, heading ``yaw`` (rad),
    ``clearance`` of its hull above the seabed (m); ``approach (2,)`` the jaw's horizontal
    direction onto the object (for a push: the push direction); ``corridor (4, 2)`` the arm's
    footprint, ``arm_height`` the arm's lowest height above the seabed along it (m);
    ``hull (4, 2)`` the hull's footprint with its margin (a push's swept along the push);
    ``side`` +1 when the arm works to port of the vehicle's axis, -1 to starboard (a lateral
    grasp's slew, a push's tip; +1 for the grasps straight ahead)."""

    grasp: str
    xy: NDArray[np.float64]
    yaw: float
    clearance: float
    approach: NDArray[np.float64]
    corridor: NDArray[np.float64]
    arm_height: float
    hull: NDArray[np.float64]
    side: float = 1.0


@dataclass(frozen=True)
class GraspDecision:
    """The rule's answer: the ``admissible`` grasps, the ``chosen`` one (None: none is), its
    ``stance``, and per excluded grasp the ``reasons`` (one per blocked stance)."""

    admissible: tuple[str, ...]
    chosen: str | None
    stance: Stance | None
    excluded: Mapping[str, str] = field(default_factory=dict)


def _corridor(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    d = b - a
    return footprint((a + b) / 2, math.atan2(d[1], d[0]), float(np.linalg.norm(d)), CORRIDOR_WIDTH)


def _stance(
    grasp: str,
    tip_v: NDArray[np.float64],
    grip: NDArray[np.float64],
    grip_h: float,
    yaw_v: float,
    u: NDArray[np.float64],
) -> Stance:
    """The stance whose tool tip ``tip_v (3,)`` (vehicle frame) meets the grasp point ``grip (2,)``
    (world) at ``grip_h`` above the seabed with the vehicle heading ``yaw_v``."""
    r = rot_z(yaw_v)[:2, :2]
    xy = grip - r @ tip_v[:2]
    centre_h = grip_h - float(tip_v[2])
    length, width, height = VEHICLE_SIZE
    slew = xy + r @ _SLEW_AXIS[:2]
    arm_h = grip_h if grasp != "top" else centre_h + float(_SLEW_AXIS[2]) - 0.35 * math.sin(0.2)
    return Stance(
        grasp,
        xy,
        yaw_v,
        centre_h - height / 2,
        u,
        _corridor(slew, grip),
        arm_h,
        footprint(xy, yaw_v, length + 2 * HULL_MARGIN, width + 2 * HULL_MARGIN),
    )


def pick_stances(obj: SceneObject, grasp: str) -> list[Stance]:
    """Every stance of a pick-up of ``obj`` with ``grasp`` (the pick world's configurations)."""
    sx = float(obj.spec.size[0])
    n = 8 if obj.spec.shape == "cylinder" else 2
    centre = np.asarray(obj.xy, float)
    out = []
    for k in range(n):
        a = obj.yaw + 2 * math.pi * k / n
        u = np.array([math.cos(a), math.sin(a)])  # the jaw's horizontal approach onto the object
        elev, pitch = _GRASP_CONFIG[grasp]
        depth, grip_h = grasp_geometry(grasp, obj.spec.size)
        if grasp == "top":
            out.append(_stance(grasp, arm_tip(0.0, elev, pitch), centre, grip_h, a, u))
            continue
        grip = centre - u * (sx / 2 - depth)
        sides = (1.0, -1.0) if grasp == "lateral" else (0.0,)
        for side in sides:
            slew = side * LATERAL_SLEW
            st = _stance(grasp, arm_tip(slew, elev, pitch), grip, grip_h, a - slew, u)
            out.append(replace(st, side=side or 1.0))
    return out


def push_stances(obj: SceneObject, direction: NDArray[np.float64]) -> dict[str, list[Stance]]:
    """Every stance of a push of ``obj`` along ``direction (2,)`` per grasp; a push's hull is swept
    along the push (the vehicle follows it)."""
    d = np.asarray(direction, float)
    contact = np.asarray(obj.xy, float) + push_contact_offset(d, obj.yaw, obj.spec.size)[:2]
    a = math.atan2(d[1], d[0])
    out: dict[str, list[Stance]] = {"front": [], "lateral": []}
    length, width, _ = VEHICLE_SIZE
    travel = PUSH_PATH
    for side in (1.0, -1.0):
        for grasp, yaw_v in (("front", a), ("lateral", a - side * math.pi / 2)):
            tip = _PUSH_TIP[grasp] * np.array([1.0, side, 1.0])
            st = _stance(grasp, tip, contact, 0.045, yaw_v, d)
            # the front push's vehicle follows the object; the lateral one sweeps its arm only
            grow = travel if grasp == "front" else 0.0
            centre = st.xy + d * grow / 2
            swept = footprint(centre, yaw_v, length + grow + 2 * HULL_MARGIN, width + 2 * HULL_MARGIN)
            slew_xy = st.xy + rot_z(yaw_v)[:2, :2] @ _SLEW_AXIS[:2]
            corridor = _corridor(slew_xy, contact + d * travel)
            out[grasp].append(Stance(grasp, st.xy, yaw_v, st.clearance, d, corridor, st.arm_height, swept, side))
    return out


def _blockers(layout: SceneLayout) -> list[tuple[str, NDArray[np.float64], float]]:
    """Everything but the goal: (name, footprint (4, 2), height above the seabed)."""
    out = []
    for k, o in enumerate(layout.objects):
        if k != layout.goal:
            out.append((o.kind, footprint(o.xy, o.yaw, o.spec.size[0], o.spec.size[1]), float(o.spec.size[2])))
    for k, ob in enumerate(layout.obstacles):
        out.append((f"{ob.kind} {k}", footprint(ob.xy, ob.yaw, ob.spec.size[0], ob.spec.size[1]), ob.height))
    return out


def stance_blocked(st: Stance, blockers: list[tuple[str, NDArray[np.float64], float]]) -> str | None:
    """Why ``st`` is not free (the first reason), or None when it is."""
    for name, fp, h in blockers:
        if h > st.clearance and overlaps(st.hull, fp):
            return f"{name} ({h:.2f} m) under the vehicle (clearance {st.clearance:.2f} m)"
    for name, fp, h in blockers:
        if h > st.arm_height and overlaps(st.corridor, fp):
            return f"{name} in the arm's corridor"
    return None


def teacher_grasp(layout: SceneLayout) -> GraspDecision:
    """The teacher's rule over the true ``layout`` (see the module docstring).

    Returns the admissible grasps in the teacher's order of preference, the chosen
    grasp and stance, and per excluded grasp its reasons ("; "-joined, one per stance).
    """
    goal = layout.goal_object
    blockers = _blockers(layout)
    mission = layout.mission
    if mission.action == "push":
        if mission.direction is None:  # pragma: no cover - SceneMission refuses a push without one
            raise ValidationError("a push mission needs a direction")
        d = np.asarray(mission.direction, float)
        order = PREFERENCE["push"]
        stances = push_stances(goal, d)
        path = swept_footprint(goal, d, PUSH_PATH)
        in_path = [name for name, fp, _ in blockers if overlaps(path, fp)]
        if in_path:
            reason = f"{', '.join(in_path)} in the object's path"
            return GraspDecision((), None, None, {g: reason for g in order})
    else:
        order = PREFERENCE[goal.kind]
        stances = {g: pick_stances(goal, g) for g in order}
    admissible: list[str] = []
    excluded: dict[str, str] = {}
    free: dict[str, list[Stance]] = {}
    for g in order:
        reasons = []
        for st in stances[g]:
            why = stance_blocked(st, blockers)
            if why is None:
                free.setdefault(g, []).append(st)
            else:
                reasons.append(why)
        if g in free:
            admissible.append(g)
        else:
            excluded[g] = "; ".join(dict.fromkeys(reasons))
    if not admissible:
        return GraspDecision((), None, None, excluded)
    chosen = admissible[0]
    start = np.asarray(layout.start_pose[:2], float)
    stance = min(free[chosen], key=lambda s: float(np.linalg.norm(s.xy - start)))
    return GraspDecision(tuple(admissible), chosen, stance, excluded)
