"""The pick/push world: a seabed with a box, a stone and a vessel (Santos et al. §II, §V).

The vehicle is held at a fixed pose above the seabed (the papers' set-up: the
pilot only moves the arm); one of three objects is the target, placed in the
arm's workspace at a seeded position and heading, the other two lie aside as
distractors (static scenery).  The target is a rigid body with its own mass
and volume: each physics step it receives the buoyancy force ``rho V g``
upwards, so it weighs its *apparent* weight :math:`(m - \\rho V) g` in water,
and water damping slows it.

Success checks
--------------
* pick-up: the object's lowest point is lifted at least ``lift_height`` above
  the seabed **and** it touches both jaw fingers (it is held, not balanced);
* push: the object's centre moved at least ``push_distance`` (0.2 m) along the
  asked horizontal direction.

Scenarios ``pick`` and ``push`` are registered with :func:`scenarios.register`.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb
from numpy.typing import NDArray

from cogskills.geometry import rot_z, yaw_of
from cogskills.labels import ACTIONS, GRASPS
from cogskills.validation import ValidationError

from . import register
from ._base import Scenario
from ._bullet import BulletClient, snapshot
from ._pick_world import (
    GRAVITY,
    LIFT_HEIGHT,
    OBJECT_SPECS,
    PICK_OBJECTS,
    WATER_DENSITY,
    ObjectSpec,
    PickWorld,
    _check_object,
)
from .iauv import IAUV
from .sensors import LaserScanner, SensorNoise

logger = logging.getLogger(__name__)

__all__ = [
    "CONTACT_HEIGHT",
    "PUSH_CLEARANCE",
    "GRAVITY",
    "OBJECT_SPECS",
    "PICK_OBJECTS",
    "PUSH_DISTANCE",
    "LIFT_HEIGHT",
    "WATER_DENSITY",
    "ObjectScanner",
    "ObjectSpec",
    "PickTask",
    "PickWorld",
    "arm_tip",
    "grasp_geometry",
    "push_contact_offset",
]

#: minimum displacement along the asked direction for a push, m
PUSH_DISTANCE = 0.20
#: height of the jaw tip above the seabed when it pushes, m
CONTACT_HEIGHT = 0.045
#: gap between the closed jaw's tip and the face it pushes when the push starts, m
PUSH_CLEARANCE = 0.02
#: arm controller rate of the pick task, Hz (the expert commands at this rate)
CONTROL_RATE = 20.0
#: friction coefficient of the jaw's finger pads
FINGER_FRICTION = 1.2


# --------------------------------------------------------------------------
# the task: an IAUV with the jaw held above the world
# --------------------------------------------------------------------------

#: arm geometry of scenarios._urdf (slew axis in the vehicle frame, link lengths), m
_SLEW_AXIS = np.array([0.80, 0.0, -0.30])
_L0, _L1, _L2 = 0.10, 0.35, 0.46  # slew link, upper arm, elbow-to-tip
#: nominal arm configuration at the grasp, per grasp: (elevation, tool pitch) rad;
#: the elbow (pitch - elevation) stays inside its limits [-1.8, 1.3]
_GRASP_CONFIG = {"top": (-0.2, -math.pi / 2), "front": (-0.25, -0.45), "lateral": (-0.25, -0.45)}
#: slew angle of a lateral grasp (the object lies to one side of the arm), rad
LATERAL_SLEW = 0.85
#: half-width of the seeded seabed depth (world z of the seabed), m: the vehicle's depth says
#: nothing about the object or the grasp
SEABED_DEPTH_SPREAD = 0.5
#: half-widths of the seeded change of the arm configuration at the grasp (slew, elevation), rad,
#: which would vary the vehicle's standoff and height over the object per seed.  Zero: with
#: 0.03 / 0.05 rad already (1-2 cm) the raw laser scans of box and stone no longer separate by
#: nearest centroid (the object features F are absolute ranges); a range-invariant object
#: feature has to come first
SLEW_SPREAD = 0.0
ELEVATION_SPREAD = 0.0
#: half-widths of the seeded change of the push contact (forward, vertical; vehicle frame), m
#: (zero for the same reason)
PUSH_TIP_SPREAD = np.array([0.0, 0.0])
#: push: tool tip at the contact (vehicle frame; y is mirrored to the seeded side), m.
#: A forward push runs along a chord 0.4 m off the arm's axis (a radial one would
#: only have the 0.25 m between the folded elbow and full reach), a sideways one
#: sweeps the slew.
_PUSH_TIP = {"front": np.array([1.28, 0.40, -0.50]), "lateral": np.array([1.50, 0.0, -0.60])}


def push_contact_offset(
    direction: Sequence[float] | NDArray[np.float64], yaw: float, size: Sequence[float], base: float | None = None
) -> NDArray[np.float64]:
    r"""Where a push meets an object, from its centre (3,), world axes.

    On the line through the centre along the horizontal push ``direction (2,)``,
    :data:`PUSH_CLEARANCE` before the face it pushes, :data:`CONTACT_HEIGHT` above
    the base of an object of ``size (3,)`` (its box) turned by ``yaw``:

    .. math::

        c = -\left(|n_x'| \tfrac{s_x}{2} + |n_y'| \tfrac{s_y}{2} + e\right) n
            + (h - b)\, \hat z,
        \qquad n' = R_z(\mathrm{yaw})^\top n,

    with :math:`e` the clearance, :math:`h` the contact height and :math:`b`
    the centre's height above the object's base (``base``; :math:`s_z / 2` by default).
    """
    d = np.asarray(direction, float)
    n = np.array([d[0], d[1], 0.0])  # not np.r_: this runs at every tick of a push
    sx, sy, sz = (float(v) for v in size)
    local = rot_z(yaw).T @ n
    extent = abs(float(local[0])) * sx / 2 + abs(float(local[1])) * sy / 2
    out: NDArray[np.float64] = -n * (extent + PUSH_CLEARANCE)
    out[2] = CONTACT_HEIGHT - (sz / 2 if base is None else float(base))
    return out


def grasp_geometry(grasp: str, size: Sequence[float]) -> tuple[float, float]:
    """How deep the jaw takes an object of ``size (3,)`` (its box) with a pick-up ``grasp``.

    Returns
    -------
    depth : float
        ``top``: below the object's top; ``front``/``lateral``: inside the face the
        jaw meets, m.
    grip_height : float
        Height of the grasp point above the object's base, m.
    """
    sx, _, sz = (float(v) for v in size)
    if grasp == "top":
        depth = min(0.03, 0.4 * sz)
        return depth, sz - depth
    return min(0.045, 0.35 * sx), max(0.04, min(sz / 2, 0.10))


def arm_tip(slew: float, elevation: float, pitch: float) -> NDArray[np.float64]:
    """Tool-tip position (3,) in the vehicle frame for an arm configuration.

    The ARM5E-like arm has no wrist pitch: the tool pitch is
    ``elevation + elbow``, and the tip lies on the roll axis, so

    .. math::

        r = L_0 + L_1 \\cos e + L_2 \\cos \\phi, \\qquad
        z = z_s + L_1 \\sin e + L_2 \\sin \\phi

    in the arm plane turned by the slew angle.
    """
    r = _L0 + _L1 * math.cos(elevation) + _L2 * math.cos(pitch)
    z = _L1 * math.sin(elevation) + _L2 * math.sin(pitch)
    tip: NDArray[np.float64] = _SLEW_AXIS + np.array([r * math.cos(slew), r * math.sin(slew), z])
    return tip


class ObjectScanner(LaserScanner):
    """Two crossed fans of rays aimed at the workspace: the object features F.

    A horizontal fan sweeps across the object and a vertical fan along its
    height; their ranges differ with the object's width, length and height
    (box: flat and long, stone: low and rounded, vessel: tall and narrow).

    Parameters
    ----------
    client : BulletClient
    body : int
        The vehicle body that carries the scanner.
    aim : array-like, shape (3,)
        Point the fans cross at, in the vehicle frame, m.
    n_beams : int
        Total number of rays (even, >= 16), half per fan.
    spread : tuple of float
        Half apertures of the horizontal and the vertical fan, rad.
    """

    def __init__(
        self,
        client: BulletClient,
        body: int,
        aim: Sequence[float] | NDArray[np.float64],
        *,
        mount: Sequence[float] = (0.78, 0.0, -0.42),
        n_beams: int = 32,
        spread: tuple[float, float] = (0.12, 0.25),
        max_range: float = 3.0,
    ) -> None:
        if n_beams < 16 or n_beams % 2:
            raise ValidationError(f"Expected an even n_beams >= 16, got {n_beams}")
        super().__init__(client, body, mount=mount, n_beams=n_beams, max_range=max_range)
        d = np.asarray(aim, float) - self.mount
        d /= np.linalg.norm(d)
        side = np.cross([0.0, 0.0, 1.0], d)
        side /= np.linalg.norm(side)
        up = np.cross(d, side)
        a = np.linspace(-spread[0], spread[0], n_beams // 2)
        fan_h = np.cos(a)[:, None] * d + np.sin(a)[:, None] * side
        a = np.linspace(-spread[1], spread[1], n_beams // 2)
        fan_v = np.cos(a)[:, None] * d + np.sin(a)[:, None] * up
        self.dirs = np.vstack([fan_h, fan_v])


def _check_action(action: str, grasp: str) -> None:
    ACTIONS.check(action)
    if action not in ("pick-up", "push"):
        raise ValidationError(f"action {action!r} is not a pick-world action; expected pick-up or push")
    if action == "push" and grasp not in _PUSH_TIP:
        raise ValidationError(
            f"a push is made with grasp 'front' (push forward) or 'lateral' (push sideways), got grasp {grasp!r}"
        )


class PickTask(Scenario):
    """One pick-up or push attempt: the held I-AUV with the jaw, the seabed and its objects.

    The vehicle is held at a pose fixed with respect to the target (Santos
    et al. §II): the world is laid out so that the arm reaches the object in
    the asked grasp configuration (see :func:`arm_tip`; the seeded changes
    :data:`SLEW_SPREAD`, :data:`ELEVATION_SPREAD`, :data:`PUSH_TIP_SPREAD` of
    that configuration are zero for now).  The seabed's depth is seeded
    (±0.5 m), so the vehicle's depth gives neither the object nor the grasp away.  Object position (±3 cm) and heading are seeded; for lateral grasps
    and pushes the side (port or starboard) is seeded too.

    The robot's detector is given the object itself (its centre and heading,
    :meth:`IAUV.set_target` with no offset): where to grasp it is for the
    robot to know from what it learned.  :attr:`grasp_point` and
    :meth:`grasp_point_world` are the world's design, known to the scripted
    teacher only.

    Parameters
    ----------
    seed : int
        Seed of the layout and of every sensor's noise.
    object : {"box", "stone", "vessel"}
    grasp : {"top", "lateral", "front"}
        Pick-up: the jaw's approach. Push: ``front`` pushes away from the
        vehicle, ``lateral`` sideways.
    action : {"pick-up", "push"}
    gui : bool
        Open the PyBullet GUI when a display exists.
    noise : SensorNoise, optional
        Sensor noise; by default the I-AUV's own figures (its detector
        included: the pick world makes the robot's camera no better).

    Attributes
    ----------
    robot : scenarios.iauv.IAUV
        Implements :class:`cogskills.execution.Robot`.
    world : PickWorld
    grasp_point : ndarray, shape (3,)
        Offset of the grasp point from the target's centre, in its frame (the teacher's).
    seabed_z : float
        World height of the seabed, m (seeded).
    arm_config : tuple of float or None
        Slew, elevation, tool pitch (rad) at the grasp of a pick-up; None for a push.
    approach : ndarray, shape (3,)
        Unit direction (world) in which the jaw moves onto the grasp point.
    push_direction : ndarray, shape (2,) or None
        Horizontal unit direction of a push (world).
    side : float
        +1 port, -1 starboard (lateral grasps and pushes).
    """

    #: seconds an attempt may last
    time_limit: float = 60.0
    robot: IAUV
    arm_config: tuple[float, float, float] | None
    push_direction: NDArray[np.float64] | None
    grasp_point: NDArray[np.float64]
    approach: NDArray[np.float64]

    def __init__(
        self,
        seed: int,
        *,
        object: str = "box",
        grasp: str = "top",
        action: str = "pick-up",
        gui: bool = False,
        noise: SensorNoise | None = None,
    ) -> None:
        spec = _check_object(object)
        GRASPS.check(grasp)
        _check_action(action, grasp)
        self.seed = int(seed)
        self.object, self.grasp, self.action = object, grasp, action
        self.name = "pick" if action == "pick-up" else "push"
        rng = np.random.default_rng([self.seed, 5])
        self.side = 1.0 if rng.uniform() < 0.5 else -1.0
        # the layout's own stream: seabed depth, the vehicle's standoff and height over the object
        lay = np.random.default_rng([self.seed, 11])
        self.seabed_z = float(lay.uniform(-SEABED_DEPTH_SPREAD, SEABED_DEPTH_SPREAD))
        d_slew, d_elev = (float(v) for v in lay.uniform(-1.0, 1.0, 2) * (SLEW_SPREAD, ELEVATION_SPREAD))
        d_push = lay.uniform(-1.0, 1.0, 2) * PUSH_TIP_SPREAD
        if action == "pick-up":
            obj_xy, yaw, seabed_z = self._lay_out_pick_up(spec, rng, d_slew, d_elev)
        else:
            obj_xy, yaw, seabed_z = self._lay_out_push(spec, rng, d_push)
        # world frame: the seabed at its seeded depth; the vehicle hovers above it
        self.vehicle_z = self.seabed_z - seabed_z
        self.client = self._make_client(gui)
        try:
            self._build(spec, obj_xy, yaw, seabed_z, rng, noise)
        except Exception:
            self.client.close()
            raise
        self.lift_start = self.world.lowest_point()

    # ---------------------------------------------------------------- layout
    def _lay_out_pick_up(
        self, spec: ObjectSpec, rng: np.random.Generator, d_slew: float, d_elev: float
    ) -> tuple[NDArray[np.float64], float, float]:
        """Arm configuration, grasp point and approach of a pick-up.

        Returns the target's nominal position ``(2,)`` and heading (drawn from
        ``rng``) and the seabed's height in the vehicle frame, m.
        """
        sx, sy, sz = spec.size
        elev, pitch = _GRASP_CONFIG[self.grasp]
        elev += d_elev
        slew = (self.side * LATERAL_SLEW if self.grasp == "lateral" else 0.0) + d_slew
        self.arm_config = (slew, elev, pitch)
        tip = arm_tip(slew, elev, pitch)
        depth, grip_h = grasp_geometry(self.grasp, spec.size)
        if self.grasp == "top":
            offset_z = sz / 2 - depth
            self.grasp_point = np.array([0.0, 0.0, offset_z])
            self.approach = np.array([0.0, 0.0, -1.0])
            obj_xy = tip[:2]
            yaw = float(rng.uniform(-0.4, 0.4))
        else:
            heading = np.array([math.cos(slew), math.sin(slew), 0.0])
            # the object's x axis points along the approach; the grasp point sits
            # ``depth`` inside the face turned to the arm (on -x)
            self.grasp_point = np.array([-(sx / 2 - depth), 0.0, grip_h - sz / 2])
            self.approach = heading
            obj_xy = tip[:2] + heading[:2] * (sx / 2 - depth)
            yaw = slew + float(rng.uniform(-0.12, 0.12))
        self.push_direction = None
        return obj_xy, yaw, tip[2] - grip_h

    def _lay_out_push(
        self, spec: ObjectSpec, rng: np.random.Generator, d_push: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], float, float]:
        """Push direction and approach of a push; the same returns as :meth:`_lay_out_pick_up`."""
        sx, sy, sz = spec.size
        contact_h = CONTACT_HEIGHT
        tip = _PUSH_TIP[self.grasp] * np.array([1.0, self.side, 1.0]) + np.array([d_push[0], 0.0, d_push[1]])
        self.arm_config = None
        if self.grasp == "front":
            self.push_direction = np.array([1.0, 0.0])
            obj_xy = tip[:2] + np.array([0.03 + sx / 2, 0.0])
            yaw = float(rng.uniform(-0.3, 0.3))
        else:
            self.push_direction = np.array([0.0, self.side])
            obj_xy = tip[:2] + np.array([0.0, self.side * (0.04 + sy / 2)])
            yaw = float(rng.uniform(-0.3, 0.3))
        # where the closed jaw meets the face opposite the push, in the object's frame as
        # laid out (set once the object is placed; grasp_point_at follows the pushed line)
        self.grasp_point = np.zeros(3)
        self.approach = np.r_[self.push_direction, 0.0]
        return obj_xy, yaw, tip[2] - contact_h

    def _build(
        self,
        spec: ObjectSpec,
        obj_xy: NDArray[np.float64],
        yaw: float,
        seabed_z: float,
        rng: np.random.Generator,
        noise: SensorNoise | None,
    ) -> None:
        """The held I-AUV with the jaw and its scanner, the objects on the seabed, the hooks."""
        # navigation starts at the true pose here (no prior error): the scripted pick teacher
        # steers the tip on the sensed pose toward true targets, and a prior offset made it miss
        # (its success fell below 95 % in 10 of 15 cells on development seeds 1000-1019, 2000-2019)
        noise = (
            noise if noise is not None else SensorNoise().replace(nav_prior_position_std=0.0, nav_prior_heading_std=0.0)
        )
        self.robot = IAUV(
            self.client,
            tool="jaw",
            hold_vehicle=True,
            start_pose=(0.0, 0.0, self.vehicle_z, 0.0),
            seed=self.seed,
            noise=noise,
            control_rate=CONTROL_RATE,
        )
        aim = np.array([obj_xy[0], obj_xy[1], seabed_z + 0.03])
        self.robot.laser = ObjectScanner(self.client, self.robot.body, aim)
        self.world = self._make_world(obj_xy, rng, yaw)
        # the centre's height above the object's lowest point (a stone's mesh is not centred)
        self._base_height = float(self.world.position()[2] - self.seabed_z - self.world.lowest_point())
        if self.push_direction is not None:
            off = push_contact_offset(self.push_direction, yaw, spec.size, self._base_height)
            self.grasp_point = rot_z(yaw).T @ off
        self.closing_axis: NDArray[np.float64] | None = None
        self._jaw_was_closed = False
        self.robot.add_force_hook(lambda _robot: self.world.apply_hydrostatics())
        self.robot.add_control_hook(self._after_control)
        # the detector sees the object itself; where to grasp it is the robot's to know
        self.robot.set_target(self.world.target_id, -1, (0.0, 0.0, 0.0))
        self.finger_links = tuple(self.robot.arm.jaw_joints)
        # the tool: the links the F/T sensor carries (the tool body, the fingers, the tip)
        self._tool_links = (self.robot.arm.ft_joint, *self.finger_links, self.robot.arm.tip_link)
        # rubber pads on the jaw fingers (Bullet multiplies the two frictions)
        for link in self.finger_links:
            self.client.changeDynamics(self.robot.body, link, lateralFriction=FINGER_FRICTION)
        self.start_observation = self.robot.sense()

    def _make_client(self, gui: bool) -> Any:
        """The simulation this world lives in: PyBullet (another engine's world overrides this)."""
        return BulletClient(gui=gui)

    def _make_world(self, obj_xy: NDArray[np.float64], rng: np.random.Generator, yaw: float) -> PickWorld:
        """The seabed and the objects on :attr:`client` (another engine's world overrides this)."""
        return PickWorld(self.client.id, self.object, obj_xy, self.seabed_z, rng, yaw=yaw, yaw_jitter=0.0)

    def grasp_point_world(self) -> NDArray[np.float64]:
        """The true grasp point (3,), world frame: :meth:`grasp_point_at` the object's true pose.

        Privileged (the scripted teacher's knowledge); the robot is never given it.
        """
        pos, orn = self.client.getBasePositionAndOrientation(self.world.target_id)
        rot = np.asarray(pb.getMatrixFromQuaternion(orn), float).reshape(3, 3)
        return self.grasp_point_at(np.asarray(pos, float), rot)

    def grasp_point_at(self, centre: NDArray[np.float64], rot: NDArray[np.float64]) -> NDArray[np.float64]:
        """The grasp point (3,), world frame, of the object at ``centre (3,)`` turned by ``rot (3, 3)``.

        A pick-up's is :attr:`grasp_point` in the object's frame.  A push's is the
        contact the teacher meets the object at, whatever its heading: on the line
        through the centre along :attr:`push_direction`, :data:`PUSH_CLEARANCE`
        before the face it pushes (the object's support half-width along that line
        plus the clearance), :data:`CONTACT_HEIGHT` above the object's base.  Its
        distance to the tip labels the phases, so the manipulation starts where the
        push does for any heading (the offset in the object's frame lay up to 4 cm
        off the pushed line of a turned box, and the whole push was labelled reach).
        """
        centre = np.asarray(centre, float)
        rot = np.asarray(rot, float)
        if self.push_direction is None:
            out: NDArray[np.float64] = centre + rot @ self.grasp_point
            return out
        return centre + push_contact_offset(self.push_direction, yaw_of(rot), self.world.spec.size, self._base_height)

    def _after_control(self, robot: IAUV) -> None:
        # note the jaw's approach each time it closes (a re-grasp overrides a first try)
        closed = robot.arm.jaw_closed
        if closed and not self._jaw_was_closed:
            _, rot = robot.arm.tip_pose()
            self.closing_axis = rot[:, 0].copy()
        self._jaw_was_closed = closed

    def reset(self, seed: int | None = None) -> Any:
        """Objects back to their resting poses, the robot to its start; the first observation.

        The layout stays the one of the task's seed; ``seed`` re-seeds the sensors.
        """
        self.robot.reset(seed)  # first: its tare steps the physics
        self.world.reset()
        self.closing_axis = None
        self._jaw_was_closed = False
        return self.robot.sense()

    # --------------------------------------------------------------- success
    def achieved_grasp(self) -> str | None:
        """The grasp the jaw made, from its approach axis when it last closed (None: never).

        ``top`` when the tool axis points down (its z component below
        -0.8); otherwise ``front`` when its heading is within 0.4 rad of the
        vehicle's forward axis and ``lateral`` beyond 0.5 rad; ``None`` in between.
        """
        if self.closing_axis is None:
            return None
        ax = self.closing_axis
        if ax[2] < -0.8:
            return "top"
        yaw = float(self.robot.true_pose()[5])
        az = abs(math.remainder(math.atan2(ax[1], ax[0]) - yaw, 2 * math.pi))
        if az < 0.4:
            return "front"
        if az > 0.5:
            return "lateral"
        return None

    def tool_touches(self) -> bool:
        """True when the target touches the tool (its body, a jaw finger or the tip).

        Privileged (the simulator's contacts): the scripted teacher labels the
        manipulation from it; the robot feels a contact only through its F/T sensor.
        """
        return any(self.world.touching(self.robot.body, link) for link in self._tool_links)

    def held(self) -> bool:
        """True when the target touches both jaw fingers."""
        return self.world.held(self.robot.body, self.finger_links)

    def lifted(self) -> float:
        """Lift of the target's lowest point above the seabed, m."""
        return self.world.lowest_point()

    def pushed(self) -> float:
        """Displacement of the target along the push direction, m (0 for a pick-up)."""
        if self.push_direction is None:
            return 0.0
        return self.world.displacement_along(self.push_direction)

    def succeeded(self) -> bool:
        """Pick-up: made with the asked grasp, lifted >= LIFT_HEIGHT and held in the jaw;
        push: moved >= PUSH_DISTANCE along the asked direction."""
        if self.action == "push":
            return self.pushed() >= PUSH_DISTANCE
        return self.achieved_grasp() == self.grasp and self.world.lifted(LIFT_HEIGHT) and self.held()

    def status(self) -> dict[str, Any]:
        """Progress of the attempt (JSON-able): success, lift, push, grasp made, held."""
        return {
            "success": self.succeeded(),
            "action": self.action,
            "lift": float(self.lifted()),
            "pushed": float(self.pushed()),
            "achieved_grasp": self.achieved_grasp(),
            "held": bool(self.held()),
        }

    def snapshot(self, path: str | os.PathLike[str], **camera: Any) -> Path:
        """Headless PNG of the scene (TinyRenderer), camera on the target by default."""
        camera.setdefault("target", tuple(self.world.position()))
        camera.setdefault("distance", 2.2)
        camera.setdefault("yaw", 50.0)
        camera.setdefault("pitch", -25.0)
        return snapshot(self.client, path, **camera)

    def close(self) -> None:
        """Release the simulation."""
        self.robot.close()
        self.client.close()


@register("pick")
def make_pick(seed: int, *, object: str = "box", grasp: str = "top", gui: bool = False, **options: Any) -> PickTask:
    """Scenario ``pick``: pick ``object`` up with ``grasp`` (see :class:`PickTask`)."""
    return PickTask(seed, object=object, grasp=grasp, action="pick-up", gui=gui, **options)


@register("push")
def make_push(seed: int, *, object: str = "box", grasp: str = "front", gui: bool = False, **options: Any) -> PickTask:
    """Scenario ``push``: push ``object`` 0.2 m forward (``front``) or sideways (``lateral``)."""
    return PickTask(seed, object=object, grasp=grasp, action="push", gui=gui, **options)
