"""The robot's view of an open scene built from its true layout, for training inputs only.

A scene demonstration records the goal's track alone; the decider's training
features need the other tracks too.  These mirror what the robot's detector
reports of each body (its centre and heading, its extent as height and longer
side), taken from the layout and mapped into the demonstration's navigation
frame by the rigid map of the vehicle's true start onto its first navigation
estimate.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from cogskills.data import Demonstration
from cogskills.tasks.scene import SceneView
from scenarios._scene_layout import PUSH_PATH, SceneLayout, draw_layout, overlaps, swept_footprint
from scenarios._scene_rule import _blockers, pick_stances, push_stances, stance_blocked
from scenarios.expert_scene import SceneExpert
from scenarios.pick_scene import PickScene, _base_height


def _map(p: NDArray[np.float64], t: NDArray[np.float64], n: NDArray[np.float64], dyaw: float) -> NDArray[np.float64]:
    c, s = math.cos(dyaw), math.sin(dyaw)
    d = p[:3] - t
    return np.array([n[0] + c * d[0] - s * d[1], n[1] + s * d[0] + c * d[1], n[2] + d[2], p[3] + dyaw])


def layout_view(layout: SceneLayout, nav_start: NDArray[np.float64] | None = None) -> SceneView:
    """The robot's view of ``layout`` at the vehicle's start; ``nav_start (4,)`` is the
    navigation estimate of the start pose (the true one when None)."""
    start = np.asarray(layout.start_pose, float)
    nav = start if nav_start is None else np.asarray(nav_start, float)
    t, n, dyaw = start[:3], nav[:3], float(nav[3] - start[3])

    def pose(xy: tuple[float, float], z: float, yaw: float) -> NDArray[np.float64]:
        return _map(np.array([xy[0], xy[1], z, yaw]), t, n, dyaw)

    others = []
    for k, o in enumerate(layout.objects):
        sx, sy, sz = o.spec.size
        p = pose(o.xy, layout.seabed_z + _base_height(o.spec), o.yaw)
        if k == layout.goal:
            goal, goal_ext = p, np.array([sz, max(sx, sy)])
        else:
            others.append((p, np.array([sz, max(sx, sy)])))
    for ob in layout.obstacles:
        sx, sy, sz = ob.spec.size
        others.append((pose(ob.xy, layout.seabed_z + sz / 2, ob.yaw), np.array([sz, max(sx, sy)])))
    d = layout.mission.direction
    direction = None
    if d is not None:
        c, s = math.cos(dyaw), math.sin(dyaw)
        direction = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
    return SceneView(goal, goal_ext, tuple(others), nav.copy(), direction)


def demo_view(demo: Demonstration) -> SceneView:
    """The robot's view of a ``record_scene`` demonstration's scene, its navigation frame."""
    layout = draw_layout(int(demo.meta["seed"]), objects=int(demo.meta["objects"]), action=demo.action)
    return layout_view(layout, np.asarray(demo.features["vehicle"], float)[0])


def teach_grasp(scene: PickScene, grasp: str, seed: int) -> Demonstration | None:
    """The teacher's demonstration of ``grasp`` in ``scene`` (as reset), flown to its free stance
    nearest the start (the rule's stance choice); None when no stance of ``grasp`` is free.

    The teacher shows each grasp it can make, not only its preferred one: the approach of every
    grasp is learned from these; the decision's labels stay the rule's choice."""
    lay = scene.layout
    goal, blockers = lay.goal_object, _blockers(lay)
    if lay.mission.action == "push":
        d = np.asarray(lay.mission.direction, float)
        if any(overlaps(swept_footprint(goal, d, PUSH_PATH), fp) for _, fp, _ in blockers):
            return None
        cands = push_stances(goal, d)[grasp]
    else:
        cands = pick_stances(goal, grasp)
    free = [st for st in cands if stance_blocked(st, blockers) is None]
    if not free:
        return None
    start = np.asarray(lay.start_pose[:2], float)
    stance = min(free, key=lambda st: float(np.linalg.norm(st.xy - start)))
    rule = scene.teacher_decision()
    decision = replace(rule, chosen=grasp, stance=stance)
    expert = SceneExpert(scene, np.random.default_rng([seed, 17]), decision)
    ok = expert.run()
    return expert.demonstration(ok, seed)
