r"""The scripted teacher of the open pick scenes: fly to the grasp's stance, keep station, pick or push.

In an open scene (:mod:`scenarios.pick_scene`) the vehicle starts 1.5-3 m from
the goal and is not held.  The teacher knows the true scene: its grasp rule
(``scenarios._scene_rule.teacher_grasp``) names the grasp and the stance
the vehicle hovers at for it.  One attempt is

1. **approach of the vehicle**: the vehicle climbs (or stays) to a transit
   height, its hull :data:`TRANSIT_MARGIN` above the tallest body of the
   scene, flies bow first above the stance, turns to the stance's heading and
   comes down onto it, the arm in its descent pose
   (:meth:`SceneExpert.descent_pose`, over the arm's corridor the rule keeps
   clear) from the transit height on.  The vehicle is driven on its thrusters by the valve teacher's pose controller
   (``scenarios._pilot.PoseController``) on its own navigation estimate;
   the way-points, which the teacher places in the true world, are handed to
   it in the navigation frame;
2. **station keeping** at the stance (in the scene's current, if any), and
   from there the fixed-pose pick teacher's arm motion
   (:class:`scenarios.expert_pick.PickExpert`: pre-grasp, reach, close, lift;
   or the push), unchanged.

The arm teacher steers the sensed tip toward points it knows from the truth.
Here the navigation estimate is off the truth (its prior error and its drift),
so every true point the arm teacher reads (the goal's pose, the grasp point,
the true tip) is handed to it in the robot's navigation frame, by the rigid
map from the true vehicle pose to its estimate at that tick: the relative
geometry a pilot sees on the camera, and a distance-preserving map, so the
phase labels stay the true tip-to-grasp-point distances.

Recorded demonstration
----------------------
The fixed-pose pick demonstration's format and labels
(:meth:`scenarios.expert_pick.PickExpert.demonstration`): ``action``,
``object`` (the mission's kind), ``grasp`` (the rule's choice), per-sample
phases from the true tip-to-grasp-point distance and the tool's contact
(the vehicle's flight is the start of the approach: the tip is far), state
``(slew, elevation, elbow, roll, ee_x, ee_y, ee_z)`` with the tip in the
navigation frame (it moves with the vehicle), and the robot-side features
``theta``, ``laser``, ``distance``, ``target``, ``extent``, ``jaw``, ``load``,
``current`` (the robot's reported estimate, zeros when it reports none) plus
``vehicle`` (n, 4), the navigation estimate ``(x, y, z, yaw)``.  The
detections of an open scene carry no identity: the teacher tells which one is
the goal (the nearest to the goal's true centre, within
:data:`ASSOCIATION_RADIUS`), and ``distance``, ``target`` and ``extent`` are
fused from those alone.  ``object_pose`` is the goal's true pose in the
navigation frame, its heading the grasp's frame (x along a side grasp's
approach, as the pick world lays an object out).  ``meta`` holds the scene's outcome (``success``,
``failure``, ``wrong_object``, ``obstacle_contact``, ``lift``, ``pushed``),
the seed, the object count, the current level, the stance and ``flight_end``, the
first sample after the vehicle's flight (None when it never arrived).

A scene whose rule admits no grasp is skipped (:func:`teach_scene` returns None).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cogskills.data import Demonstration
from cogskills.execution import Observation
from cogskills.geometry import rot_z, wrap_angle, yaw_of
from cogskills.validation import ValidationError

from ._pilot import PoseController, joint_velocity_toward
from ._scene_layout import VEHICLE_SIZE
from ._scene_rule import GraspDecision, Stance
from .arm import READY_POSE
from .expert_pick import TICK, PickExpert, check_recording
from .pick import LATERAL_SLEW, grasp_geometry, push_contact_offset
from .pick_scene import PickScene, scene_scenario
from .sensors import SensorNoise

logger = logging.getLogger(__name__)

__all__ = [
    "ASSOCIATION_RADIUS",
    "TOP_DESCENT_POSE",
    "TRANSIT_MARGIN",
    "SceneExpert",
    "record_scene",
    "teach_scene",
]

#: the hull's bottom flies this far above the tallest body of the scene during the transit, m
TRANSIT_MARGIN = 0.3
#: a detection within this horizontal distance of the goal's true centre is the goal's, m
#: (objects stand at least 0.9 m apart, obstacles 0.12 m off their footprints)
ASSOCIATION_RADIUS = 0.3
#: the arm's configuration for a top grasp's descent (slew, elevation, elbow, roll), rad: the
#: grasp's own with the elevation mirrored, the jaw pointing down 0.14 m over the grasp point.
#: The start configuration (READY_POSE) reaches 0.4 m beyond a top grasp's point, where a wall
#: behind the object stood in the jaw's way while the vehicle came down
TOP_DESCENT_POSE = (0.0, 0.2, -math.pi / 2 - 0.2, 0.0)
#: the vehicle passes a transit way-point within this distance, m
_PASS = 0.15
#: ... and is turned to its heading within this angle, rad; a flight shorter than this goes at
#: the stance's heading throughout, m
_TURNED, _SHORT_HOP = 0.15, 0.5
#: it has arrived at the stance within these errors (m, rad), and settles there this long, s
_ARRIVED, _ALIGNED = 0.03, 0.03
#: a vehicle that cannot settle goes on after this long, s, if within this distance of the stance, m
_PATIENCE, _CLOSE = 60.0, 0.08
#: the flight's seeded speed scale and settle time, s (a pilot's pace)
_SPEED_RANGE, _SETTLE_RANGE = (0.8, 1.1), (0.8, 1.5)


class _NavFrame:
    """The rigid map of the true world into the robot's navigation frame at one instant.

    From the true vehicle pose and its navigation estimate (both (6,)): a point ``p`` maps to
    ``n + R_z(dyaw) (p - t)`` (``t``, ``n`` the true and estimated positions, ``dyaw`` the
    heading error; roll and pitch are the vehicle's own and left as they are).  Privileged: the
    teacher's.
    """

    def __init__(self) -> None:
        self.t = np.zeros(3)
        self.n = np.zeros(3)
        self.dyaw = 0.0
        self.r = np.eye(3)

    def update(self, nav: NDArray[np.float64], true: NDArray[np.float64]) -> None:
        self.t, self.n = np.asarray(true[:3], float), np.asarray(nav[:3], float)
        self.dyaw = float(wrap_angle(float(nav[5]) - float(true[5])))
        self.r = rot_z(self.dyaw)

    def point(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self.n + self.r @ (np.asarray(p, float) - self.t)
        return out

    def vector(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self.r @ np.asarray(v, float)
        return out

    def pose4(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """A true ``(x, y, z, yaw)`` in the navigation frame."""
        out: NDArray[np.float64] = np.append(self.point(p[:3]), float(p[3]) + self.dyaw)
        return out


class _ArmView:
    """The arm's true tip, as the arm teacher reads it: in the navigation frame."""

    def __init__(self, robot: Any, frame: _NavFrame) -> None:
        self._arm, self._frame = robot.arm, frame

    def tip_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        p, r = self._arm.tip_pose()
        return self._frame.point(p), self._frame.r @ r


class _StationRobot:
    """The I-AUV as the teacher drives it in an open scene.

    Every observation is handed on with the goal's detection alone (the teacher's
    association) and refreshes the navigation map; while :attr:`hold` is set (a true
    ``(x, y, z, yaw)``) each :meth:`advance` first commands the vehicle's station keeping there.
    """

    def __init__(self, scene: PickScene, frame: _NavFrame) -> None:
        self._scene, self._robot, self._frame = scene, scene.robot, frame
        self.arm = _ArmView(scene.robot, frame)
        self.pose_ctl = PoseController()
        self.hold: NDArray[np.float64] | None = None
        self.last: Observation | None = None

    def _view(self, obs: Observation) -> Observation:
        self._frame.update(obs.vehicle_pose, self._robot.true_pose())
        goal = self._frame.point(self._scene.goal_pose_true()[0])
        near = [(float(np.hypot(*(np.asarray(d.pose[:2]) - goal[:2]))), k) for k, d in enumerate(obs.detections)]
        near = [(dist, k) for dist, k in near if dist <= ASSOCIATION_RADIUS]
        dets = (obs.detections[min(near)[1]],) if near else ()
        self.last = replace(obs, detections=dets)
        return self.last

    def sense(self) -> Observation:
        return self._view(self._robot.sense())

    def advance(self, duration: float) -> Observation:
        if self.hold is not None and self.last is not None:
            self._robot.command_vehicle(self.pose_ctl(self.last.vehicle_pose, self._frame.pose4(self.hold)))
        return self._view(self._robot.advance(duration))

    def command_vehicle(self, velocity: NDArray[np.float64]) -> None:
        self._robot.command_vehicle(velocity)

    def command_arm(self, velocity: NDArray[np.float64]) -> None:
        self._robot.command_arm(velocity)

    def command_end_effector(self, velocity: NDArray[np.float64]) -> None:
        self._robot.command_end_effector(velocity)

    def command_gripper(self, closed: bool) -> None:
        self._robot.command_gripper(closed)


class _GoalView:
    """The goal object as the arm teacher reads it (:class:`scenarios.pick.PickWorld`'s calls).

    Its heading is the grasp's frame: the body's turned by ``yaw_offset`` so that its x axis
    points along a side grasp's approach, as the pick world lays an object out (the jaw's roll
    servo closes across that frame's y axis; a vessel approached from one of its eight
    headings is round, its body axes say nothing of the grasp).
    """

    def __init__(self, scene: PickScene, frame: _NavFrame, yaw_offset: float = 0.0) -> None:
        self._scene, self._frame, self.yaw_offset = scene, frame, float(yaw_offset)

    @property
    def seabed_z(self) -> float:
        return float(self._scene.layout.seabed_z + self._frame.n[2] - self._frame.t[2])

    def pose(self) -> tuple[NDArray[np.float64], float]:
        pos, yaw = self._scene.goal_pose_true()
        return self._frame.point(pos), float(wrap_angle(yaw + self.yaw_offset + self._frame.dyaw))

    def position(self) -> NDArray[np.float64]:
        return self.pose()[0]

    def top_height(self) -> float:
        _, hi = self._scene.client.getAABB(self._scene.goal_id)
        return float(hi[2] - self._scene.layout.seabed_z)


class _StanceTask:
    """An open scene at the stance of the chosen grasp, with the calls
    :class:`~scenarios.expert_pick.PickExpert` makes of a :class:`~scenarios.pick.PickTask`."""

    def __init__(self, scene: PickScene, stance: Stance, robot: _StationRobot, frame: _NavFrame) -> None:
        self.scene, self.stance, self.robot, self._frame = scene, stance, robot, frame
        self.action, self.grasp, self.object = scene.action, stance.grasp, scene.mission.object
        self.side = float(stance.side)
        self.vehicle_z = float(scene.layout.seabed_z + stance.clearance + VEHICLE_SIZE[2] / 2)
        goal = scene.layout.goal_object
        self.size = goal.spec.size
        pos, yaw = scene.goal_pose_true()
        offset = 0.0 if self.action == "push" else math.atan2(stance.approach[1], stance.approach[0]) - yaw
        self.world = _GoalView(scene, frame, float(wrap_angle(offset)))
        self._base = float(pos[2] - scene.layout.seabed_z - scene.lifted())  # centre above the lowest point
        if self.action == "push":
            self._approach = np.r_[stance.approach, 0.0]
            self.grasp_point = np.zeros(3)
        else:
            self._approach = np.array([0.0, 0.0, -1.0]) if stance.grasp == "top" else np.r_[stance.approach, 0.0]
            depth, grip_h = grasp_geometry(stance.grasp, self.size)
            sx, _, sz = self.size
            if stance.grasp == "top":
                self.grasp_point = np.array([0.0, 0.0, sz / 2 - depth])
            else:  # inside the face the jaw meets, in the object's frame (as the pick world lays it out)
                along = rot_z(yaw).T @ self._approach
                self.grasp_point = np.r_[-along[:2] * (sx / 2 - depth), grip_h - sz / 2]
        self._tool_links = (scene.robot.arm.ft_joint, *scene.finger_links, scene.robot.arm.tip_link)

    @property
    def approach(self) -> NDArray[np.float64]:
        """The jaw's direction onto the grasp point (3,), navigation frame."""
        return self._frame.vector(self._approach)

    @property
    def push_direction(self) -> NDArray[np.float64] | None:
        """A push's horizontal direction (2,), navigation frame (None: a pick-up)."""
        return self._frame.vector(self._approach)[:2] if self.action == "push" else None

    def grasp_point_at(self, centre: NDArray[np.float64], rot: NDArray[np.float64]) -> NDArray[np.float64]:
        """The grasp point (3,) of the goal at ``centre (3,)`` turned by ``rot (3, 3)`` (one frame)."""
        centre = np.asarray(centre, float)
        if self.action != "push":
            out: NDArray[np.float64] = centre + np.asarray(rot, float) @ self.grasp_point
            return out
        d = self.push_direction
        if d is None:  # pragma: no cover - a push has a direction
            raise ValidationError("a push needs a direction")
        return centre + push_contact_offset(d, yaw_of(np.asarray(rot, float)), self.size, self._base)

    def grasp_point_world(self) -> NDArray[np.float64]:
        """The true grasp point (3,), in the navigation frame (privileged)."""
        pos, orn = self.scene.client.getBasePositionAndOrientation(self.scene.goal_id)
        rot = np.asarray(self.scene.client.getMatrixFromQuaternion(orn), float).reshape(3, 3)
        return self.grasp_point_at(self._frame.point(np.asarray(pos, float)), self._frame.r @ rot)

    def tool_touches(self) -> bool:
        """True when the goal touches the tool (privileged: the simulator's contacts)."""
        c = self.scene.client
        return any(c.getContactPoints(self.scene.goal_id, self.scene.robot.body, -1, link) for link in self._tool_links)

    def lifted(self) -> float:
        return self.scene.lifted()

    def pushed(self) -> float:
        return self.scene.pushed()

    def achieved_grasp(self) -> str | None:
        return None  # an open scene accepts any grasp

    def succeeded(self) -> bool:
        return self.scene.succeeded()


class SceneExpert(PickExpert):
    """The scripted teacher of one open scene (see the module docstring).

    Parameters
    ----------
    scene : PickScene
        The scene to act in, as reset (the vehicle at its start).
    rng : numpy.random.Generator
        Source of the human-like variability (the arm teacher's style, then the flight's pace).
    decision : GraspDecision, optional
        The grasp and stance to take; the scene's :meth:`~PickScene.teacher_decision` by default.

    Raises
    ------
    ValidationError
        When the decision has no stance (the rule admits no grasp: skip the scene).
    """

    def __init__(self, scene: PickScene, rng: np.random.Generator, decision: GraspDecision | None = None) -> None:
        decision = scene.teacher_decision() if decision is None else decision
        if decision.chosen is None or decision.stance is None:
            raise ValidationError(
                f"the teacher's rule admits no grasp in this scene ({dict(decision.excluded)}); skip it"
            )
        self.scene, self.decision, self.stance = scene, decision, decision.stance
        self.frame = _NavFrame()
        self.station = _StationRobot(scene, self.frame)
        self.vehicle_samples: list[NDArray[np.float64]] = []
        self.arrived: bool | None = None
        self.flight_end: int | None = None  # first sample after the flight (the arm's part starts)
        # a stand-in with the calls PickExpert makes of a PickTask
        super().__init__(_StanceTask(scene, decision.stance, self.station, self.frame), rng)  # type: ignore[arg-type]
        self.flight_speed = float(rng.uniform(*_SPEED_RANGE))
        self.flight_settle = float(rng.uniform(*_SETTLE_RANGE))

    def _record(self, obs: Observation) -> None:
        super()._record(obs)
        p = np.asarray(obs.vehicle_pose, float)
        self.vehicle_samples.append(np.array([p[0], p[1], p[2], p[5]]))

    def waypoints(self) -> list[NDArray[np.float64]]:
        """The flight's true way-points ``(x, y, z, yaw)``: up to the transit height over the start,
        turned along the way (the vehicle surges, its fast axis), over the stance, turned to the
        stance's heading, down onto it."""
        lay, st = self.scene.layout, self.stance
        half = VEHICLE_SIZE[2] / 2
        tallest = max([float(o.spec.size[2]) for o in lay.objects] + [float(ob.height) for ob in lay.obstacles])
        z_stance = lay.seabed_z + st.clearance + half
        z_transit = max(float(lay.start_pose[2]), lay.seabed_z + tallest + TRANSIT_MARGIN + half)
        x0, y0 = lay.start_pose[:2]
        way = np.asarray(st.xy, float) - (x0, y0)
        along = math.atan2(way[1], way[0]) if float(np.linalg.norm(way)) > _SHORT_HOP else st.yaw
        return [
            np.array([x0, y0, z_transit, along]),
            np.array([st.xy[0], st.xy[1], z_transit, along]),
            np.array([st.xy[0], st.xy[1], z_transit, st.yaw]),
            np.array([st.xy[0], st.xy[1], z_stance, st.yaw]),
        ]

    def descent_pose(self) -> NDArray[np.float64]:
        """The arm's joints (4,) while the vehicle comes down onto the stance: over the arm's
        corridor, which the rule keeps clear.  A top grasp's :data:`TOP_DESCENT_POSE`; a lateral
        pick-up's start configuration slewed to its side; the start configuration otherwise
        (its tip short of a front grasp's point, as in the fixed-pose world)."""
        if self.scene.action == "pick-up" and self.stance.grasp == "top":
            return np.array(TOP_DESCENT_POSE)
        q = np.array(READY_POSE, float)
        if self.scene.action == "pick-up" and self.stance.grasp == "lateral":
            q[0] = self.stance.side * LATERAL_SLEW
        return q

    def fly_to_stance(self) -> bool:
        """Fly the vehicle to the stance, the arm held; then keep station there.

        Returns True when the vehicle settled within the tolerances, False when it went on
        close by after ``_PATIENCE`` s (or gave up farther off: the attempt then fails).
        """
        wps = self.waypoints()
        robot, k, settled, t0 = self.station, 0, 0.0, self.obs.time
        robot.hold = None
        arm = self.descent_pose()
        while True:
            wp = wps[k]
            true = self.scene.robot.true_pose()
            err = np.append(wp[:3] - true[:3], wrap_angle(float(wp[3]) - float(true[5])))
            if k < len(wps) - 1 and float(np.linalg.norm(err[:3])) < _PASS and abs(float(err[3])) < _TURNED:
                k += 1
                continue
            if k == len(wps) - 1:
                ok = float(np.linalg.norm(err[:3])) < _ARRIVED and abs(float(err[3])) < _ALIGNED
                settled = settled + TICK if ok else 0.0
                if settled >= self.flight_settle:
                    self.arrived = True
                    break
            if self.obs.time - t0 > _PATIENCE:
                self.arrived = False
                if k < len(wps) - 1 or float(np.linalg.norm(err[:3])) > _CLOSE:
                    robot.command_vehicle(np.zeros(4))
                    return False
                break
            robot.command_vehicle(robot.pose_ctl(self.obs.vehicle_pose, self.frame.pose4(wp), self.flight_speed))
            q = np.asarray(self.obs.joint_positions[:4], float)
            # the arm takes its descent pose once the vehicle flies at the transit height
            robot.command_arm(np.zeros(4) if k == 0 else joint_velocity_toward(q, arm))
            self.obs = robot.advance(TICK)
            self._record(self.obs)
        robot.hold = wps[-1]
        self.flight_end = len(self.vehicle_samples)
        return True

    def run(self) -> bool:
        """The whole attempt: the flight, then the pick-up or the push; the scene's success."""
        if self.fly_to_stance():
            if self.scene.action == "push":
                self.push()
            else:
                self.pick_up()
        return self.scene.succeeded()

    def demonstration(self, success: bool, seed: int, *, label_by: str = "truth") -> Demonstration:
        """The recorded attempt (see the module docstring); ``label_by`` as for the fixed-pose teacher."""
        base = super().demonstration(success, seed, label_by=label_by)
        scene, st = self.scene, self.stance
        feats = dict(base.features)
        feats["vehicle"] = np.vstack(self.vehicle_samples)
        cur = scene.robot.current_estimate
        if cur is not None:  # the robot's own estimate when it reports one (the fixed-pose zeros otherwise)
            feats["current"] = np.repeat(np.asarray(cur, float)[None, :], base.n_samples, axis=0)
        status = scene.status()
        meta = {
            "success": bool(success),
            "seed": int(seed),
            "regime_level": scene.current.level or "none",
            "objects": len(scene.layout.objects),
            "failure": status["failure"],
            "wrong_object": status["wrong_object"],
            "obstacle_contact": bool(status["obstacle_contact"]),
            "lift": float(status["lift"]),
            "pushed": float(status["pushed"]),
            "arrived": bool(self.arrived),
            "flight_end": self.flight_end,
            "admissible": list(self.decision.admissible),
            "stance": [float(st.xy[0]), float(st.xy[1]), float(self.task.vehicle_z), float(st.yaw)],
            "side": float(st.side),
            "direction": None if scene.mission.direction is None else [float(v) for v in scene.mission.direction],
        }
        return Demonstration(
            base.t,
            base.x,
            action=base.action,
            object=base.object,
            grasp=base.grasp,
            dof_names=base.dof_names,
            angular=base.angular,
            phase=base.phase,
            features=feats,
            source="expert_scene",
            meta=meta,
        )


def teach_scene(scene: PickScene, seed: int | None = None) -> Demonstration | None:
    """One teacher attempt in ``scene`` (as reset); None when its rule admits no grasp (skipped).

    ``seed`` seeds the teacher's variability (``[seed, 17]``; the scene's seed by default).
    """
    s = scene.seed if seed is None else int(seed)
    decision = scene.teacher_decision()
    if decision.chosen is None:
        logger.debug("seed %d: no admissible grasp, skipped (%s)", s, dict(decision.excluded))
        return None
    expert = SceneExpert(scene, np.random.default_rng([s, 17]), decision)
    ok = expert.run()
    return expert.demonstration(ok, s)


def record_scene(
    action: str,
    attempts: int,
    seed: int,
    *,
    objects: int | None = None,
    current: str = "none",
    current_direction: Sequence[float] | None = None,
    noise: SensorNoise | None = None,
    engine: str = "pybullet",
) -> list[Demonstration]:
    """Run the teacher in ``attempts`` open scenes, seeds ``seed`` to ``seed + attempts - 1``.

    Parameters
    ----------
    action : {"pick-up", "push"}
    attempts : int
        Number of scenes (>= 1).
    seed : int
    objects : int, optional
        Objects per scene (1-3; seeded when None).
    current : {"none", "moderate"}
    current_direction : sequence of 3 float, optional
    noise : SensorNoise, optional
    engine : {"pybullet", "mujoco"}
        The scenes' physics engine (:data:`scenarios.ENGINES`; ``"mujoco"`` needs the
        optional ``mujoco`` package): the same layouts, robot and rules on either.

    Returns
    -------
    demos : list of Demonstration
        One per scene whose rule admits a grasp (the others are skipped), failed
        attempts included with ``meta["success"]`` False.
    """
    from . import load

    check_recording(attempts, seed)
    name = scene_scenario(action)
    demos = []
    for i in range(int(attempts)):
        s = int(seed) + i
        options = {"objects": objects, "current": current, "current_direction": current_direction, "noise": noise}
        with load(name, seed=s, engine=engine, **options) as scene:
            demo = teach_scene(scene, s)
        if demo is not None:
            demos.append(demo)
    return demos
